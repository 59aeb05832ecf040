"""What ``hqp run`` writes for a one-robot mission: trajectory.csv, the results, the paper's figures, a GIF.

The run's :class:`~hqp.sim.trace.Trace` has its one robot at index 0 (a team of one).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..worlds import Sensed
from .drawing import agg, frame_steps, obstacles, save, world
from .files import StreamingCsv
from .trace import Trace

TRAJECTORY_COLUMNS = ("t", "x", "y", "theta", "v", "omega", "state", "active")


class TrajectoryWriter(StreamingCsv):
    """``trajectory.csv`` written as the run goes: a row per control step, SI units.

    Columns ``t,x,y,theta,v,omega,state,active`` (+ ``ball_x,ball_y``), numbers with 12
    significant digits. Called with the trace after each step (``Simulation.run(on_row=...)``),
    it writes the new rows (:class:`~hqp.sim.files.StreamingCsv`).
    """

    def __init__(self, path: Path, *, ball: bool, flush_every: float = 1.0) -> None:
        super().__init__(path, TRAJECTORY_COLUMNS + (("ball_x", "ball_y") if ball else ()), flush_every=flush_every)
        self._ball = ball

    def __call__(self, trace: Trace) -> None:
        row = self._row
        for i in range(self._written, len(trace.t)):
            x, y, th = trace.pose[i][0].tolist()  # Python floats format faster than numpy's
            v, w = trace.command[i][0].tolist()
            fields = [f"{trace.t[i]:.12g}", f"{x:.12g}", f"{y:.12g}", f"{th:.12g}", f"{v:.12g}", f"{w:.12g}"]
            fields += (trace.state[i], trace.active[i])
            if self._ball:
                bx, by = trace.ball[i].tolist()
                fields += (f"{bx:.12g}", f"{by:.12g}")
            row(fields)
        self._written_up_to(len(trace.t))


def trajectory_writer(mission, path: Path) -> TrajectoryWriter:
    """The mission's ``trajectory.csv`` writer (with the ball's columns when it has a ball)."""
    return TrajectoryWriter(path, ball=mission.world.ball is not None)


def write_trajectory(trace: Trace, path: Path) -> None:
    """The whole trace as ``trajectory.csv`` (see :class:`TrajectoryWriter`)."""
    writer = TrajectoryWriter(path, ball=bool(trace.ball))
    try:
        writer(trace)
    finally:
        writer.close()


def results(mission, trace: Trace) -> dict:
    """``summary.json``'s ``result``: the goal error, the clearances kept, the ball's story, the peak command."""
    robot = trace.robot(0)
    points = robot.point
    final_state = trace.state[-1]
    result: dict = {"final_state": final_state}
    stack = mission.supervisor.states[final_state].stack
    goal_tasks = [n for level in stack for n in level if mission.tasks[n].has_goal]
    if goal_tasks:
        end = Sensed(trace.t[-1], robot.pose[-1:], ball=robot.ball[-1] if trace.ball else None)
        err = mission.tasks[goal_tasks[0]].goal_error(mission, points[-1:], end)
        result.update(goal_task=goal_tasks[0], final_error=err, goal_reached=err <= mission.outputs.goal_tolerance)
    result.update(clearances(mission, points))
    if trace.ball:
        ball = robot.ball
        result["min_clearance_ball"] = float(np.min(np.hypot(*(robot.pose[:, :2] - ball).T)))
        result["kicks"] = len(trace.kicks)
        result["kick_times"] = [round(k, 6) for k in trace.kicks]
        result["ball_final"] = [float(b) for b in ball[-1]]
        result["scored"] = ball_in_goal(mission, ball[-1])  # the run ended with the ball in the goal
    cmd = robot.command
    result["max_v"] = float(np.max(np.abs(cmd[:, 0])))
    result["max_omega"] = float(np.max(np.abs(cmd[:, 1])))
    return result


def clearances(mission, points: np.ndarray) -> dict:
    """``min_clearance`` per listed obstacle of ``points`` (..., 2) [m], and ``inside_safe_distance``: by how much.

    A path inside a safe distance a task keeps by more than 0.1 mm (round-off) is listed.
    """
    if not mission.world.obstacles:
        return {}
    clearance = {o.name: float(np.min(o.distances(points))) for o in mission.world.obstacles}
    safe = mission.safe_distances()
    inside = {name: safe[name] - c for name, c in clearance.items() if name in safe and c < safe[name] - 1e-4}
    return {"min_clearance": clearance, "inside_safe_distance": inside}


def ball_in_goal(mission: object, ball: np.ndarray) -> bool:
    """Whether the ball at ``ball`` [m] is in the goal: at the ``x_max`` line or past it, within the mouth."""
    g = mission.world.goal
    f = mission.world.field
    return bool(ball[0] >= f.x_max - mission.world.ball.radius - 1e-9 and abs(ball[1] - g.center[1]) <= g.width / 2)


def figure(mission: object, traces: dict[str, Trace], path: Path) -> None:
    """The paper's layout: paths (cm), linear and angular velocity over time.

    For missions with a ball, also the ball's path and the supervisor's timeline (Fig. 15).
    """
    save(make_figure(mission, traces), path)


def make_figure(mission: object, traces: dict[str, Trace]):
    """:func:`figure`'s matplotlib ``Figure``, not saved (the caller closes it)."""
    plt = agg()
    with_ball = any(tr.ball for tr in traces.values())
    rows = 4 if with_ball else 3
    fig = plt.figure(figsize=(5.2 * len(traces) if len(traces) > 1 else 7, 2.6 * rows + 1))
    grid = fig.add_gridspec(rows, len(traces), height_ratios=[2.2] + [1] * (rows - 1))
    for j, (label, tr) in enumerate(traces.items()):
        ax = fig.add_subplot(grid[0, j])
        obstacles(ax, mission)
        robot = tr.robot(0)
        pts = robot.point
        ax.plot(100 * pts[:, 0], 100 * pts[:, 1], "b-", lw=1.2, label="robot")
        if tr.ball:
            b = np.array(tr.ball)
            ax.plot(100 * b[:, 0], 100 * b[:, 1], "r--", lw=1, label="ball")
            ax.plot(100 * b[0, 0], 100 * b[0, 1], "ro", ms=4)
            ax.plot(100 * b[-1, 0], 100 * b[-1, 1], "ro", ms=6, mfc="none")
        world(ax, mission)
        ax.set(title=f"{mission.name}: {label}", xlabel="x [cm]", ylabel="y [cm]", aspect="equal")
        ax.legend(fontsize=6, loc="best", framealpha=0.8)
        t, cmd = robot.t, robot.command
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


def animation(mission: object, trace: Trace, path: Path, fps: int = 5) -> None:
    """A GIF of the run (robot disc, its path, the ball), ``fps`` frames per simulated second (:func:`frame_steps`)."""
    plt = agg()
    from matplotlib.animation import FuncAnimation, PillowWriter

    pts = trace.robot(0).pose
    frames = frame_steps(len(trace.t), mission.simulation.dt, fps)
    fig, ax = plt.subplots(figsize=(5, 4))
    obstacles(ax, mission)
    world(ax, mission)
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
