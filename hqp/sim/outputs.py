"""What ``hqp run`` writes: trajectory.csv, summary.json, figures in the paper's layout, a GIF on request."""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..mission.loader import fixed_goal, has_target, safe_distances
from ..mission.schema import MissionSpec
from .behaviours import Scene, target_of
from .runner import Trace


def _num(x: float) -> str:
    return f"{x:.12g}"


TRAJECTORY_COLUMNS = ("t", "x", "y", "theta", "v", "omega", "state", "active")


class StreamingCsv:
    """A CSV file written row by row as a run goes, flushed at least every ``flush_every`` s of wall time.

    UTF-8, through the csv module: a field with a comma, a quote or a line break (a task
    or a state named so) is quoted, so every row has the header's fields. A run that is
    stopped or killed leaves every row written until then; subclasses write their rows
    (:meth:`_row`) in ``__call__(trace)``, then call :meth:`_written_up_to`.
    """

    def __init__(self, path: Path, header: Sequence[str], *, flush_every: float = 1.0) -> None:
        self._file = path.open("w", encoding="utf-8", newline="")
        self._csv = csv.writer(self._file, lineterminator="\n")
        self._row = self._csv.writerow
        self._written = 0
        self._flush_every = flush_every
        self._last_flush = time.monotonic()
        self._row(header)

    def _written_up_to(self, rows: int) -> None:
        self._written = rows
        now = time.monotonic()
        if now - self._last_flush >= self._flush_every:
            self._file.flush()
            self._last_flush = now

    def close(self) -> None:
        self._file.close()


class TrajectoryWriter(StreamingCsv):
    """``trajectory.csv`` written as the run goes: a row per control step, SI units.

    Columns ``t,x,y,theta,v,omega,state,active`` (+ ``ball_x,ball_y``), numbers with 12
    significant digits. Called with the trace after each step (``Simulation.run(on_row=...)``),
    it writes the new rows (:class:`StreamingCsv`).
    """

    def __init__(self, path: Path, *, ball: bool, flush_every: float = 1.0) -> None:
        super().__init__(path, TRAJECTORY_COLUMNS + (("ball_x", "ball_y") if ball else ()), flush_every=flush_every)
        self._ball = ball

    def __call__(self, trace: Trace) -> None:
        row = self._row
        for i in range(self._written, len(trace.t)):
            x, y, th = trace.pose[i].tolist()  # Python floats format faster than numpy's
            v, w = trace.command[i].tolist()
            fields = [f"{trace.t[i]:.12g}", f"{x:.12g}", f"{y:.12g}", f"{th:.12g}", f"{v:.12g}", f"{w:.12g}"]
            fields += (trace.state[i], trace.active[i])
            if self._ball:
                bx, by = trace.ball[i].tolist()
                fields += (f"{bx:.12g}", f"{by:.12g}")
            row(fields)
        self._written_up_to(len(trace.t))


def write_trajectory(trace: Trace, path: Path) -> None:
    """The whole trace as ``trajectory.csv`` (see :class:`TrajectoryWriter`)."""
    writer = TrajectoryWriter(path, ball=bool(trace.ball))
    try:
        writer(trace)
    finally:
        writer.close()


def summarize(
    mission: MissionSpec, trace: Trace, method: str, solver: str | None, seed: int, stopped: str | None = None
) -> dict:
    """What happened; everything but ``timing`` is the same on every replay.

    ``stopped`` is ``None`` for a run that reached its duration, else why it stopped
    (``"interrupted"``, ``"failed at t=...: ..."``); the results then describe the
    steps that were run.
    """
    steps = len(trace.t)
    duration = mission.simulation.duration
    summary = {
        "mission": mission.name,
        "method": method,
        "solver": solver,
        "seed": seed,
        "dt": getattr(mission.simulation, "dt", trace.t[1] - trace.t[0] if len(trace.t) > 1 else None),
        "duration": duration,
        "steps": steps,
        "stopped": stopped,
        "result": _result_of(mission, trace) if steps else {},
        "solver_report": _solver_report(trace),
        "timing": {
            "mean_step_time": float(np.mean(trace.step_times)) if steps else None,
            **step_time_quantiles(trace.step_times),
            "wall_time": trace.wall_time,
            "realtime_factor": trace.t[-1] / trace.wall_time if steps and trace.wall_time > 0 else None,
        },
    }
    world = getattr(trace, "world_step_times", None)
    if world:  # an IR-SIM run: the world's own step beside the controller's
        summary["timing"]["mean_world_step_time"] = float(np.mean(world))
        summary["timing"]["controller_time_per_robot"] = float(np.mean(trace.step_times)) / len(trace.names)
    return summary


def step_time_quantiles(step_times) -> dict:
    """``step_time_p50``, ``step_time_p99``, ``step_time_max`` [s] of the controller's step (``None`` without steps)."""
    if not len(step_times):
        return {"step_time_p50": None, "step_time_p99": None, "step_time_max": None}
    p50, p99 = np.percentile(step_times, [50, 99])
    return {"step_time_p50": float(p50), "step_time_p99": float(p99), "step_time_max": float(np.max(step_times))}


def _solver_report(trace: Trace) -> dict:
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


def _result_of(mission: MissionSpec, trace) -> dict:
    """The run's results: the robot's (:func:`_results`) or the team's (``team_outputs.team_results``)."""
    if getattr(mission.simulation, "engine", "hqp") == "irsim":
        from .irsim_run import irsim_results

        return irsim_results(mission, trace)
    if mission.team is not None:
        from .team_outputs import team_results  # imports this module's drawing helpers

        result = team_results(mission, trace)
        if getattr(mission, "irsim", None) is not None:  # an IR-SIM world's: its own flags too
            result.update(arrived=len(trace.arrived), collisions=len(trace.collided))
            result["collided"] = dict(sorted(trace.collided.items()))
        return result
    return _results(mission, trace)


def _results(mission: MissionSpec, trace: Trace) -> dict:
    points = np.array(trace.point)
    final_state = trace.state[-1]
    result: dict = {"final_state": final_state}
    goal_tasks = [
        n for level in mission.supervisor.states[final_state].stack for n in level if has_target(mission.tasks[n])
    ]
    if goal_tasks:
        scene = Scene(ball=np.array(trace.ball[-1]) if trace.ball else None)
        target = target_of(mission, goal_tasks[0], scene)
        err = float(np.hypot(*(points[-1] - target)))
        result.update(goal_task=goal_tasks[0], final_error=err, goal_reached=err <= mission.outputs.goal_tolerance)
    clearance = {o.name: float(np.min(o.distances(points))) for o in mission.world.obstacles}
    if clearance:
        result["min_clearance"] = clearance
        safe = safe_distances(mission)
        # by how much the path went inside a safe distance a task keeps [m] (beyond 0.1 mm of round-off)
        result["inside_safe_distance"] = {
            name: safe[name] - c for name, c in clearance.items() if name in safe and c < safe[name] - 1e-4
        }
    if trace.ball:
        ball = np.array(trace.ball)
        result["min_clearance_ball"] = float(np.min(np.hypot(*(np.array(trace.pose)[:, :2] - ball).T)))
        result["kicks"] = len(trace.kicks)
        result["kick_times"] = [round(k, 6) for k in trace.kicks]
        result["ball_final"] = [float(b) for b in ball[-1]]
        result["scored"] = final_state == "hold_rest_position" and _ball_in_goal(mission, ball[-1])
    cmd = np.array(trace.command)
    result["max_v"] = float(np.max(np.abs(cmd[:, 0])))
    result["max_omega"] = float(np.max(np.abs(cmd[:, 1])))
    return result


def _ball_in_goal(mission: MissionSpec, ball: np.ndarray) -> bool:
    g = mission.world.goal
    f = mission.world.field
    return bool(ball[0] >= f.x_max - mission.world.ball.radius - 1e-9 and abs(ball[1] - g.center[1]) <= g.width / 2)


def write_summary(summary: dict, path: Path) -> None:
    """``summary.json``: strict JSON (:func:`strict_json`), keys sorted so that replays compare equal, written whole."""
    write_atomically(path, strict_json(summary))


def strict_json(data: dict) -> str:
    """``data`` as JSON that every parser reads: a NaN or an infinity becomes ``null``, its key path listed.

    JSON has no NaN or Infinity (Python's ``json`` writes them, JavaScript's parsers refuse
    them); a value that is not finite is written as ``null`` and its path (``"result.min_clearance"``)
    goes in the top-level list ``"non_finite"``, so that it is not mistaken for an absent value.
    """
    paths: list[str] = []

    def clean(value: object, path: str) -> object:
        if isinstance(value, float) and not math.isfinite(value):
            paths.append(path)
            return None
        if isinstance(value, dict):
            return {key: clean(item, f"{path}.{key}" if path else str(key)) for key, item in value.items()}
        if isinstance(value, (list, tuple)):
            return [clean(item, f"{path}[{i}]") for i, item in enumerate(value)]
        return value

    cleaned = clean(data, "")
    if paths:
        cleaned["non_finite"] = paths
    return json.dumps(cleaned, indent=2, sort_keys=True, allow_nan=False) + "\n"


def write_atomically(path: Path, text: str) -> None:
    """``text`` to ``path`` through a temporary file and a rename: the file is whole, or as it was before."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _circle(ax, center, radius, style, scale=100.0, label=None):
    a = np.linspace(0, 2 * np.pi, 200)
    x, y = scale * (center[0] + radius * np.cos(a)), scale * (center[1] + radius * np.sin(a))
    ax.plot(x, y, style, lw=0.8, label=label)


#: what a task's circle means, by its line style (the task types' ``circles``)
_CIRCLE_LABELS = {"k-": "safety distance", "k:": "detection distance"}


def _obstacles(ax, mission: MissionSpec) -> None:
    labelled: set[str] = set()  # each kind once in the legend

    def once(label: str) -> str | None:
        if label in labelled:
            return None
        labelled.add(label)
        return label

    for spec in mission.tasks.values():
        for center, radius, style in spec.circles(mission):
            ax.plot(100 * center[0], 100 * center[1], "kx", label=once("obstacle"))
            _circle(ax, center, radius, style, label=once(_CIRCLE_LABELS.get(style, "obstacle circle")))
    for o in mission.world.obstacles:  # polygons and polylines as themselves
        if o.is_shape:
            v = 100 * np.asarray(o.vertices, dtype=np.float64)
            if o.is_closed:
                ax.fill(v[:, 0], v[:, 1], color="0.8", ec="k", lw=0.8, label=once("obstacle"))
            else:
                ax.plot(v[:, 0], v[:, 1], "k-", lw=2.0, label=once("obstacle"))


def _world(ax, mission: MissionSpec) -> None:
    """The fixed goals, the field, the goal mouth and the rest position, labelled (cm)."""
    goal_label = "goal"
    for spec in mission.tasks.values():
        goal = fixed_goal(spec, mission)
        if goal is not None:
            ax.plot(100 * goal[0], 100 * goal[1], "g*", ms=10, label=goal_label)
            goal_label = None
    w = mission.world
    if w.field is not None:
        f = w.field
        ax.plot(
            100 * np.array([f.x_min, f.x_max, f.x_max, f.x_min, f.x_min]),
            100 * np.array([f.y_min, f.y_min, f.y_max, f.y_max, f.y_min]),
            "k-",
            lw=0.6,
            label="field",
        )
    if w.goal is not None:
        g = w.goal
        ax.plot(
            [100 * g.center[0]] * 2,
            [100 * (g.center[1] - g.width / 2), 100 * (g.center[1] + g.width / 2)],
            "g-",
            lw=4,
            label="goal mouth",
        )
    if w.rest is not None:
        ax.plot(100 * w.rest[0], 100 * w.rest[1], "ks", ms=5, mfc="none", label="rest position")


def figure(mission: MissionSpec, traces: dict[str, Trace], path: Path) -> None:
    """The paper's layout: paths (cm), linear and angular velocity over time.

    For missions with a ball, also the ball's path and the supervisor's timeline (Fig. 15).
    """
    import matplotlib.pyplot as plt

    fig = make_figure(mission, traces)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def make_figure(mission: MissionSpec, traces: dict[str, Trace]):
    """:func:`figure`'s matplotlib ``Figure``, not saved (the caller closes it)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with_ball = any(tr.ball for tr in traces.values())
    rows = 4 if with_ball else 3
    fig = plt.figure(figsize=(5.2 * len(traces) if len(traces) > 1 else 7, 2.6 * rows + 1))
    grid = fig.add_gridspec(rows, len(traces), height_ratios=[2.2] + [1] * (rows - 1))
    for j, (label, tr) in enumerate(traces.items()):
        ax = fig.add_subplot(grid[0, j])
        _obstacles(ax, mission)
        pts = np.array(tr.point)
        ax.plot(100 * pts[:, 0], 100 * pts[:, 1], "b-", lw=1.2, label="robot")
        if tr.ball:
            b = np.array(tr.ball)
            ax.plot(100 * b[:, 0], 100 * b[:, 1], "r--", lw=1, label="ball")
            ax.plot(100 * b[0, 0], 100 * b[0, 1], "ro", ms=4)
            ax.plot(100 * b[-1, 0], 100 * b[-1, 1], "ro", ms=6, mfc="none")
        _world(ax, mission)
        ax.set(title=f"{mission.name}: {label}", xlabel="x [cm]", ylabel="y [cm]", aspect="equal")
        ax.legend(fontsize=6, loc="best", framealpha=0.8)
        t = np.array(tr.t)
        cmd = np.array(tr.command)
        ax = fig.add_subplot(grid[1, j])
        ax.plot(t, 100 * cmd[:, 0])
        ax.set(ylabel="v [cm/s]")
        ax = fig.add_subplot(grid[2, j])
        ax.plot(t, np.degrees(cmd[:, 1]))
        ax.set(ylabel="ω [deg/s]", xlabel="" if with_ball else "t [s]")
        if with_ball:
            ax = fig.add_subplot(grid[3, j])
            names = list(mission.supervisor.states)
            idx = np.array([names.index(s) for s in tr.state])
            ax.step(t, idx, where="post")
            ax.set_yticks(range(len(names)), names, fontsize=7)
            ax.set(xlabel="t [s]", title="supervisor state")
    fig.tight_layout()
    return fig


#: a GIF has at most this many frames: a longer run is shown faster (the work and the file stay bounded)
MAX_FRAMES = 300


def frame_steps(steps: int, dt: float, fps: int) -> range:
    """The steps a GIF shows: ``fps`` frames per simulated second, at most :data:`MAX_FRAMES` of them."""
    stride = max(1, round(1.0 / (fps * dt)), -(-steps // MAX_FRAMES))
    return range(0, steps, stride)


def animation(mission: MissionSpec, trace: Trace, path: Path, fps: int = 5) -> None:
    """A GIF of the run (robot disc, its path, the ball), ``fps`` frames per simulated second (:func:`frame_steps`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    pts = np.array(trace.pose)
    frames = frame_steps(len(trace.t), mission.simulation.dt, fps)
    fig, ax = plt.subplots(figsize=(5, 4))
    _obstacles(ax, mission)
    _world(ax, mission)
    lo, hi = pts[:, :2].min(axis=0) - 0.1, pts[:, :2].max(axis=0) + 0.1
    f = mission.world.field
    if f is not None:  # the whole field in view
        lo, hi = np.minimum(lo, [f.x_min - 0.05, f.y_min - 0.05]), np.maximum(hi, [f.x_max + 0.05, f.y_max + 0.05])
    ax.set(
        xlim=(100 * lo[0], 100 * hi[0]),
        ylim=(100 * lo[1], 100 * hi[1]),
        aspect="equal",
        xlabel="x [cm]",
        ylabel="y [cm]",
    )
    (path_line,) = ax.plot([], [], "b-", lw=1, label="robot")
    (ball_line,) = ax.plot([], [], "r--", lw=0.8, label="ball")  # the ball's trail
    balls = np.array(trace.ball) if trace.ball else None
    body = plt.Circle((0, 0), 100 * mission.robot.radius, fc="none", ec="b")
    ax.add_patch(body)
    ball = plt.Circle((0, 0), 100 * (mission.world.ball.radius if mission.world.ball else 0.01), fc="r", ec="r")
    if trace.ball:
        ax.add_patch(ball)
    title = ax.set_title("")

    def draw(i):
        path_line.set_data(100 * pts[: i + 1, 0], 100 * pts[: i + 1, 1])
        body.center = (100 * pts[i, 0], 100 * pts[i, 1])
        if balls is not None:
            ball.center = (100 * balls[i, 0], 100 * balls[i, 1])
            ball_line.set_data(100 * balls[: i + 1, 0], 100 * balls[: i + 1, 1])
        title.set_text(f"t = {trace.t[i]:.1f} s   {trace.state[i]}")
        return path_line, ball_line, body, ball, title

    FuncAnimation(fig, draw, frames=frames, blit=False).save(path, writer=PillowWriter(fps=fps), dpi=70)
    plt.close(fig)
