"""``summary.json``: what a run did, its solver's report and its timing (the results are the mission kind's)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .trace import Trace


def summarize(
    mission: Any, trace: Trace, method: str, solver: str | None, seed: int, stopped: str | None = None
) -> dict:
    """What happened; everything but ``timing`` is the same on every replay.

    ``stopped`` is ``None`` for a run that reached its duration, else why it stopped
    (``"interrupted"``, ``"failed at t=...: ..."``); the results then describe the
    steps that were run. The ``result`` section is the mission kind's
    (:func:`hqp.sim.outputs_for`'s ``results``).
    """
    from ..worlds import engine_of
    from . import outputs_for

    steps = len(trace.t)
    summary = {
        "mission": mission.name,
        "engine": engine_of(mission),
        "method": method,
        "solver": solver,
        "seed": seed,
        "dt": getattr(mission.simulation, "dt", trace.t[1] - trace.t[0] if len(trace.t) > 1 else None),
        "duration": mission.simulation.duration,
        "steps": steps,
        "stopped": stopped,
        "result": (result := outputs_for(mission).results(mission, trace) if steps else {}),
        "safety": safety(result),
        "solver_report": solver_report(trace),
        "timing": {
            "mean_step_time": float(np.mean(trace.step_times)) if steps else None,
            **step_time_quantiles(trace.step_times),
            "wall_time": trace.wall_time,
            "warm_up_time": trace.warm_up_time,
            "realtime_factor": trace.t[-1] / trace.wall_time if steps and trace.wall_time > 0 else None,
        },
    }
    if trace.solving:  # a decentralised team: per state, robot by robot or all at once
        summary["solving"] = trace.solving
    if trace.world_report:  # what the world alone could tell (a physics world's slip and contacts)
        summary["world"] = trace.world_report
    if trace.world_step_times:  # a world that times its own step (IR-SIM's) beside the controller's
        summary["timing"]["mean_world_step_time"] = float(np.mean(trace.world_step_times))
        summary["timing"]["controller_time_per_robot"] = float(np.mean(trace.step_times)) / len(trace.names)
    return summary


def safety(result: dict) -> dict:
    """Whether the run kept its promises of safety: ``ok``, ``collided`` and each ``breach`` in words.

    A collision (the world's judgement: bodies touched) fails the run (``hqp run`` exits
    1); a safe distance entered is a breach said in the summary and the exit line: the
    controller promised the margin and did not keep it, by the amount given.
    """
    breaches = []
    if result.get("collisions"):
        breaches.append(f"{result['collisions']} of {result['robots']} robots collided (the world's flags)")
    for name, depth in result.get("inside_safe_distance", {}).items():
        breaches.append(f"{1000 * depth:.1f} mm inside the safe distance of {name}")
    if result.get("inside_robot_distance"):
        breaches.append(f"robots {1000 * result['inside_robot_distance']:.1f} mm inside their safe distance")
    return {"ok": not breaches, "collided": bool(result.get("collisions")), "breaches": breaches}


def step_time_quantiles(step_times) -> dict:
    """``step_time_p50``, ``step_time_p99``, ``step_time_max`` [s] of the controller's step (``None`` without steps)."""
    if not len(step_times):
        return {"step_time_p50": None, "step_time_p99": None, "step_time_max": None}
    p50, p99 = np.percentile(step_times, [50, 99])
    return {"step_time_p50": float(p50), "step_time_p99": float(p99), "step_time_max": float(np.max(step_times))}


def solver_report(trace: Trace) -> dict:
    """How often the first back-end missed (and recovery answered), and steps no back-end could solve."""

    def first(items: list[tuple[float, str]]) -> list[str]:
        return [f"t={t:.3f} s: {what}" for t, what in items[:3]]

    return {
        "recovered_qps": len(trace.recoveries),
        "steps_with_recovery": len({t for t, _ in trace.recoveries}),
        "recovery_examples": first(trace.recoveries),
        "failed_steps": len(trace.failures),
        "failure_examples": first(trace.failures),
    }
