"""What ``hqp run`` writes for a team: trajectory.csv (a row per robot per step), the team's results, figures.

Distances are between control points (what the tasks keep apart), in metres; the
figures show centimetres as the paper does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..mission.task_types import TaskType
from ..worlds import Sensed
from .drawing import agg, frame_steps, obstacles, save, world
from .files import StreamingCsv
from .outputs import clearances
from .trace import Trace

Array = NDArray[np.float64]

TRAJECTORY_COLUMNS = ("t", "robot", "x", "y", "theta", "v", "omega", "state", "active")


class TrajectoryWriter(StreamingCsv):
    """``trajectory.csv`` as the run goes: columns ``t,robot,x,y,theta,v,omega,state,active``, SI units.

    One row per robot per control step (the robot by name; ``state`` and ``active``,
    the tasks with rows in the step's hierarchy, are the team's), written and flushed as
    the single-robot writer (:class:`hqp.sim.files.StreamingCsv`).
    """

    def __init__(self, path: Path, *, flush_every: float = 1.0) -> None:
        super().__init__(path, TRAJECTORY_COLUMNS, flush_every=flush_every)

    def __call__(self, trace: Trace) -> None:
        row = self._row
        for k in range(self._written, len(trace.t)):
            t, state, active = f"{trace.t[k]:.12g}", trace.state[k], trace.active[k]
            for name, (x, y, th), (v, w) in zip(trace.names, trace.pose[k].tolist(), trace.command[k].tolist()):
                row((t, name, f"{x:.12g}", f"{y:.12g}", f"{th:.12g}", f"{v:.12g}", f"{w:.12g}", state, active))
        self._written_up_to(len(trace.t))


def trajectory_writer(mission, path: Path) -> TrajectoryWriter:
    """The mission's ``trajectory.csv`` writer."""
    return TrajectoryWriter(path)


# -- the team's numbers -------------------------------------------------------------------------
def _first(mission, state: str, measures) -> str | None:
    """The highest-priority task of ``state`` for which ``measures(task type)`` holds, by name."""
    for level in mission.supervisor.states[state].stack:
        for name in level:
            if measures(mission.tasks[name]):
                return name
    return None


def _goal_task(mission, state: str) -> str | None:
    return _first(mission, state, lambda spec: spec.has_goal)


def _formation_task(mission, state: str) -> str | None:
    return _first(mission, state, lambda spec: type(spec).formation_error is not TaskType.formation_error)


def robot_distance(mission) -> float | None:
    """The distance the inter-robot tasks keep [m] (the largest), or ``None`` without one."""
    d = [k for k in (t.robot_distance() for t in mission.tasks.values()) if k is not None]
    return max(d) if d else None


def _at(t: float) -> Sensed:
    """What a goal's time reads at ``t`` [s] (a team mission senses no ball)."""
    return Sensed(t, np.zeros((0, 3)))


def series(mission: object, trace: Trace) -> dict[str, Array]:
    """The team's numbers per step [m].

    ``formation``: the state's formation RMS error (NaN without one); ``goal``: its
    barycenter or goal error; ``robots``: the closest two robots; ``obstacle_margin``:
    the least distance to an obstacle less its safe distance, over robots and obstacles.
    """
    points = np.array(trace.point)
    T = points.shape[0]
    form, goal = np.full(T, np.nan), np.full(T, np.nan)
    for k, (state, t) in enumerate(zip(trace.state, trace.t)):
        f = _formation_task(mission, state)
        if f is not None:
            form[k] = mission.tasks[f].formation_error(mission, points[k])
        g = _goal_task(mission, state)
        if g is not None:
            goal[k] = mission.tasks[g].goal_error(mission, points[k], _at(t))
    closest = np.array([closest_pair(p) for p in points]) if points.shape[1] > 1 else np.full(T, np.nan)
    safe = mission.safe_distances()
    margin = np.full(T, np.nan)
    for o in mission.world.obstacles:
        if o.name in safe:
            dist = o.distances(points).min(axis=1)
            margin = np.fmin(margin, dist - safe[o.name])
    return {"formation": form, "goal": goal, "robots": closest, "obstacle_margin": margin}


def closest_pair(points: np.ndarray) -> float:
    """The least distance between two of ``points`` ``(N, 2)`` [m]: each one's nearest other by a k-d tree (N log N)."""
    from scipy.spatial import cKDTree  # here, not at import: a run without a team never loads scipy.spatial

    return float(cKDTree(points).query(points, k=2)[0][:, 1].min())


def results(mission, trace: Trace) -> dict:
    """``summary.json``'s ``result`` for a team (module docstring), with the world's own flags where it judges."""
    points = np.array(trace.point)
    final_state, t_end = trace.state[-1], trace.t[-1]
    result: dict = {"final_state": final_state, "robots": len(trace.names)}
    g = _goal_task(mission, final_state)
    if g is not None:
        err = mission.tasks[g].goal_error(mission, points[-1], _at(t_end))
        result.update(goal_task=g, final_error=err, goal_reached=err <= mission.outputs.goal_tolerance)
    f = _formation_task(mission, final_state)
    if f is not None:
        result.update(formation_task=f, formation_error=mission.tasks[f].formation_error(mission, points[-1]))
    result.update(clearances(mission, points))
    if points.shape[1] > 1:  # one robot (an IR-SIM world's) has no closest pair
        closest = min(closest_pair(p) for p in points)
        result["min_robot_distance"] = closest
        d = robot_distance(mission)
        if d is not None:
            result["robot_safe_distance"] = d
            result["inside_robot_distance"] = d - closest if closest < d - 1e-4 else 0.0
    # the team's saturation (holonomic points): how often u was scaled to keep the fastest robot at v_max
    result["saturated_steps"] = len(trace.saturated)
    result["min_saturation_scale"] = min((s for _, s in trace.saturated), default=1.0)
    result["activation_unsettled_steps"] = len(trace.unsettled)
    if trace.judged:  # a world that flags arrivals and collisions (IR-SIM's): its own verdict too
        result.update(arrived=len(trace.arrived), collisions=len(trace.collided))
        result["collided"] = dict(sorted(trace.collided.items()))
    cmd = np.abs(np.array(trace.command))
    result["max_v"] = float(cmd[:, :, 0].max())
    result["max_omega"] = float(cmd[:, :, 1].max())
    return result


# -- figures ------------------------------------------------------------------------------------
def _snapshots(trace: Trace, count: int = 6) -> list[int]:
    """Step indices of ``count`` evenly spaced moments, the first and the last included."""
    return sorted({round(i) for i in np.linspace(0, len(trace.t) - 1, count)})


def _draw_team(ax, mission: object, points: Array, formation: bool, label: str | None) -> None:
    """One moment of the team (cm): its robots, joined in order (closed) when it keeps a formation."""
    if formation:
        ring = np.vstack((points, points[:1]))
        ax.plot(100 * ring[:, 0], 100 * ring[:, 1], "-", color="0.45", lw=0.7)
    ax.plot(100 * points[:, 0], 100 * points[:, 1], "o", color="0.25", ms=2.5, label=label)


def _paths(ax, mission: object, trace: Trace, title: str) -> None:
    plt = agg()
    points = np.array(trace.point)
    obstacles(ax, mission)
    colours = plt.get_cmap("viridis")(np.linspace(0, 0.9, points.shape[1]))
    many = points.shape[1] > 12
    for i in range(points.shape[1]):  # a colour per robot, from the first (dark) to the last
        ax.plot(100 * points[:, i, 0], 100 * points[:, i, 1], "-", color=colours[i], lw=0.5 if many else 1.0)
    moments = _snapshots(trace)
    who = "team" if points.shape[1] > 1 else "robot"
    label = f"{who} every {trace.t[moments[1]]:.0f} s" if len(moments) > 1 else who
    for k in moments:
        keeps = _formation_task(mission, trace.state[k]) is not None
        _draw_team(ax, mission, points[k], keeps, label)
        label = None
    if points.shape[1] > 1:  # one robot (an IR-SIM world's) is its own barycenter
        bary = points.mean(axis=1)
        ax.plot(100 * bary[:, 0], 100 * bary[:, 1], "k--", lw=0.8, label="barycenter")
    for name in trace.goals[0] if trace.goals else {}:
        path = np.array([g[name] for g in trace.goals])
        ax.plot(100 * path[:, 0], 100 * path[:, 1], "g:", lw=1.2, label=f"{name} goal (moving)")
    world(ax, mission)
    ax.set(title=title, xlabel="x [cm]", ylabel="y [cm]", aspect="equal")
    from matplotlib.transforms import ScaledTranslation

    below = ax.transAxes + ScaledTranslation(0, -0.42, ax.figure.dpi_scale_trans)  # under the x label [in]
    ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, 0.0), bbox_transform=below, ncol=4, frameon=False)


def make_figure(mission: object, traces: dict[str, Trace]):
    """Paths with the team every few seconds; formation and goal error; the distances kept (cm)."""
    plt = agg()

    cols = len(traces)
    every = np.concatenate([np.array(tr.point).reshape(-1, 2) for tr in traces.values()])
    span = np.ptp(every, axis=0) + 0.15
    width = 5.4 * cols if cols > 1 else 7.5
    paths = width / cols * 0.85 * float(np.clip(span[1] / span[0], 0.3, 1.2))  # the paths' panel height [in]
    fig = plt.figure(figsize=(width, paths + 5.5))
    grid = fig.add_gridspec(3, cols, height_ratios=[paths + 1.3, 2.0, 2.0])
    d_robot = robot_distance(mission)
    for j, (label, tr) in enumerate(traces.items()):
        _paths(fig.add_subplot(grid[0, j]), mission, tr, f"{mission.name}: {label}")
        s = series(mission, tr)
        t = np.array(tr.t)
        ax = fig.add_subplot(grid[1, j])
        if not np.all(np.isnan(s["formation"])):
            ax.plot(t, 100 * s["formation"], "C0", label="formation RMS error")
            ax.set_ylabel("formation [cm]", color="C0")
        if not np.all(np.isnan(s["goal"])):
            twin = ax.twinx() if not np.all(np.isnan(s["formation"])) else ax
            twin.plot(t, 100 * s["goal"], "C1", label="goal error")
            twin.set_ylabel("goal error [cm]", color="C1")
        ax = fig.add_subplot(grid[2, j])
        if not np.all(np.isnan(s["robots"])):  # one robot has no pair
            if d_robot is not None:
                ax.plot(t, 100 * (s["robots"] - d_robot), label=f"closest robots − {100 * d_robot:g} cm")
            else:
                ax.plot(t, 100 * s["robots"], label="closest robots")
        if not np.all(np.isnan(s["obstacle_margin"])):
            ax.plot(t, 100 * s["obstacle_margin"], label="closest obstacle − its safe distance")
        ax.axhline(0.0, color="k", lw=0.6, ls="--")
        ax.set(ylabel="margin [cm]", xlabel="t [s]")
        if ax.get_legend_handles_labels()[0]:  # one robot and no listed obstacle (a LiDAR's): nothing to say
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "no pair, no listed obstacle", transform=ax.transAxes, ha="center", color="0.5")
    fig.tight_layout()
    return fig


def figure(mission: object, traces: dict[str, Trace], path: Path) -> None:
    """:func:`make_figure`, saved."""
    save(make_figure(mission, traces), path)


def animation(mission: object, trace: Trace, path: Path, fps: int = 5) -> None:
    """A GIF of the team: every robot with its last seconds of path, the formation's ring, the obstacles."""
    plt = agg()
    from matplotlib.animation import FuncAnimation, PillowWriter

    points = np.array(trace.point)
    dt = trace.t[1] - trace.t[0] if len(trace.t) > 1 else 1.0  # the step (an IR-SIM world's is its own)
    tail = max(1, round(3.0 / dt))  # 3 s of trail
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    if getattr(mission, "tasks", None) is not None:  # an IR-SIM mission's obstacles are the world's, not the file's
        obstacles(ax, mission)
        world(ax, mission)
    lo, hi = points.reshape(-1, 2).min(axis=0) - 0.1, points.reshape(-1, 2).max(axis=0) + 0.1
    ax.set(xlim=(100 * lo[0], 100 * hi[0]), ylim=(100 * lo[1], 100 * hi[1]), aspect="equal")
    ax.set(xlabel="x [cm]", ylabel="y [cm]")
    trails = [ax.plot([], [], "b-", lw=0.6)[0] for _ in trace.names]
    (ring,) = ax.plot([], [], "-", color="0.45", lw=0.7)
    (dots,) = ax.plot([], [], "bo", ms=3)
    title = ax.set_title("")

    def draw(k):
        for i, line in enumerate(trails):
            seg = points[max(0, k - tail) : k + 1, i]
            line.set_data(100 * seg[:, 0], 100 * seg[:, 1])
        dots.set_data(100 * points[k, :, 0], 100 * points[k, :, 1])
        if getattr(mission, "supervisor", None) is not None and _formation_task(mission, trace.state[k]) is not None:
            loop = np.vstack((points[k], points[k, :1]))
            ring.set_data(100 * loop[:, 0], 100 * loop[:, 1])
        else:
            ring.set_data([], [])
        title.set_text(f"t = {trace.t[k]:.1f} s   {trace.state[k]}")
        return [*trails, ring, dots, title]

    FuncAnimation(fig, draw, frames=frame_steps(len(trace.t), dt, fps), blit=False).save(
        path, writer=PillowWriter(fps=fps), dpi=70
    )
    plt.close(fig)
