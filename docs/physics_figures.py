"""The kinematic world against MuJoCo's, for docs/physics.md: ``python docs/physics_figures.py``.

Runs each MuJoCo mission and its kinematic twin (the same file with ``simulation.engine:
hqp``), then writes

* docs/figures/physics_paths.png — the two paths of each mission, overlaid;
* docs/figures/physics_move_to_goal.gif, physics_kick_to_goal.gif — the MuJoCo runs, rendered;
* docs/bench/physics.md — the comparison table and the kick's speed study (seeds 0-5 at the
  paper's gain_along and at the one the MuJoCo mission uses).

Needs the [mujoco] extra. Timings are this machine's, with one BLAS thread.
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hqp.mission import load_mission
from hqp.sim import simulation_for
from hqp.sim.drawing import obstacles, world
from hqp.sim.mujoco_animation import animation
from hqp.sim.outputs import ball_in_goal
from hqp.sim.summary import summarize

DOCS = Path(__file__).resolve().parent
MISSIONS = DOCS.parent / "missions"
KINDS = ("move_to_goal", "kick_to_goal", "formation")
SEEDS = range(6)


def on(engine: str) -> list[str]:
    """The overrides that run a MuJoCo mission in ``engine`` (the kinematic world takes no physics options)."""
    return ["simulation.engine=mujoco"] if engine == "mujoco" else ["simulation.engine=hqp", "simulation.options={}"]


def twins(kind: str, sets: list[str] | None = None):
    """``(spec, trace, summary)`` of the MuJoCo mission and of its kinematic twin."""
    out = []
    for engine in ("mujoco", "hqp"):
        spec = load_mission(MISSIONS / f"mujoco_{kind}.yaml", [*on(engine), *(sets or [])])
        sim = simulation_for(spec)
        trace = sim.run()
        out.append((spec, trace, summarize(spec, trace, sim.method, sim.solver_name, sim.seed)))
    return out


def row(kind: str, physics, kinematic) -> str:
    (_, tp, sp), (_, tk, sk) = physics, kinematic
    rp, rk = sp["result"], sk["result"]
    end = math.dist(tp.pose[-1][:, :2].mean(axis=0), tk.pose[-1][:, :2].mean(axis=0))
    gaps = list(rp.get("min_clearance", {}).values()), list(rk.get("min_clearance", {}).values())
    clearance = " / ".join(f"{100 * min(g):.2f}" for g in gaps) if all(gaps) else "-"
    done = "scored" if "scored" in rp else "reached"
    said = lambda r: "yes" if r.get("scored", r.get("goal_reached")) else "no"  # noqa: E731
    slip = max(s["max"] for s in sp["world"]["wheel_slip"].values())
    return (
        f"| {kind} | {done}: {said(rp)} / {said(rk)} | {clearance} "
        f"| {1000 * end:.1f} | {100 * slip:.1f} | {sp['world']['contacts']} ({sp['world']['collisions']}) "
        f"| {sp['timing']['realtime_factor']:.0f} / {sk['timing']['realtime_factor']:.0f} |"
    )


def paths_figure(runs: dict) -> None:
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    for ax, kind in zip(axes, KINDS):
        (spec, tp, _), (_, tk, _) = runs[kind]
        obstacles(ax, spec)
        world(ax, spec)
        for trace, color, label in ((tk, "tab:blue", "kinematic"), (tp, "tab:red", "MuJoCo")):
            poses = np.array(trace.pose)
            for i in range(poses.shape[1]):
                ax.plot(100 * poses[:, i, 0], 100 * poses[:, i, 1], color=color, lw=1, label=label if i == 0 else None)
            if trace.ball:
                ball = np.array(trace.ball)
                ax.plot(100 * ball[:, 0], 100 * ball[:, 1], ":", color=color, lw=1.2, label=f"ball, {label}")
        ax.set(title=kind, xlabel="x [cm]", ylabel="y [cm]", aspect="equal")
        ax.legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    fig.savefig(DOCS / "figures" / "physics_paths.png", dpi=90)
    plt.close(fig)


def kick_study() -> list[str]:
    lines = ["| gain_along [m/s] | world | scored (seeds 0-5) | kicks (mean) | time it went in [s] (mean) |"]
    lines.append("|---|---|---|---|---|")
    for gain in (0.30, 0.15):
        for engine in ("mujoco", "hqp"):
            scored, kicks, times = 0, [], []
            for seed in SEEDS:
                sets = [f"tasks.execute_kick.gain_along={gain}", f"simulation.seed={seed}", *on(engine)]
                spec = load_mission(MISSIONS / "mujoco_kick_to_goal.yaml", sets)
                trace = simulation_for(spec).run()
                goal_time = next((t for t, b in zip(trace.t, trace.ball) if ball_in_goal(spec, b)), None)
                scored += goal_time is not None
                kicks.append(len(trace.kicks))
                if goal_time is not None:
                    times.append(goal_time)
            name = "MuJoCo" if engine == "mujoco" else "kinematic"
            mean_time = f"{np.mean(times):.1f}" if times else "-"
            lines.append(f"| {gain:.2f} | {name} | {scored}/{len(SEEDS)} | {np.mean(kicks):.1f} | {mean_time} |")
    return lines


def main() -> int:
    runs = {kind: twins(kind) for kind in KINDS}
    table = [
        "| mission | goal: MuJoCo / kinematic | min clearance [cm]: MuJoCo / kinematic | ends apart [mm] "
        "| wheel slip, max [cm/s] | contacts (collisions) | real time ×: MuJoCo / kinematic |",
        "|---|---|---|---|---|---|---|",
        *(row(kind, *runs[kind]) for kind in KINDS),
    ]
    paths_figure(runs)
    for kind in ("move_to_goal", "kick_to_goal"):
        spec, trace, _ = runs[kind][0]
        animation(spec, trace, DOCS / "figures" / f"physics_{kind}.gif", fps=4)
    text = ["<!-- written by docs/physics_figures.py -->", "", *table, "", *kick_study(), ""]
    (DOCS / "bench" / "physics.md").write_text("\n".join(text))
    print("\n".join(text))
    return 0


if __name__ == "__main__":
    sys.exit(main())
