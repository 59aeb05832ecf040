"""What ``hqp run`` writes for an IR-SIM mission's built-in hierarchy: a team's trajectory.csv and GIF, its results."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .drawing import agg, save
from .team_outputs import TrajectoryWriter, animation, trajectory_writer
from .trace import Trace

__all__ = ["TrajectoryWriter", "animation", "figure", "make_figure", "results", "trajectory_writer"]


def results(mission, trace: Trace) -> dict:
    """``summary.json``'s ``result``: arrivals and collisions by IR-SIM's flags, the closest bodies [m]."""
    centres = np.array(trace.pose)[:, :, :2]
    radii = np.array(trace.radii)
    N = len(trace.names)
    result: dict = {"final_state": trace.state[-1], "robots": N}
    result.update(arrived=len(trace.arrived), collisions=len(trace.collided))
    result["goal_reached"] = len(trace.arrived) == N
    result["all_arrived_at"] = max(trace.arrived.values()) if len(trace.arrived) == N else None
    result["collided"] = dict(sorted(trace.collided.items()))
    result["activation_unsettled_steps"] = len(trace.unsettled)  # nsb, strict: Controller(activation_passes=...)
    if N > 1:
        gap = np.inf
        for step in centres:
            d = np.linalg.norm(step[:, None] - step[None], axis=2) - (radii[:, None] + radii[None])
            np.fill_diagonal(d, np.inf)
            gap = min(gap, float(d.min()))
        result["min_body_gap"] = gap  # between two robots' bodies (negative: they overlapped)
    cmd = np.abs(np.array(trace.command))
    result["max_v"] = float(cmd[:, :, 0].max())
    result["max_omega"] = float(cmd[:, :, 1].max())
    return result


def _draw_world(ax, mission) -> None:
    """The world's obstacles as IR-SIM placed them at the start (grey; a moving one dashed), its grid maps' cells."""
    from matplotlib.patches import Circle as Disc
    from matplotlib.patches import Polygon as Shape

    from ..geometry import Circle
    from ..integrations.irsim import open_world
    from ..integrations.irsim_obstacles import Obstacles

    own = getattr(mission, "irsim", None) or mission
    env = open_world(own.simulation.world, own.simulation.seed)
    try:
        maps = any(str(getattr(o, "shape", "")) == "map" for o in env.obstacle_list)
        seen = Obstacles(env.obstacle_list, env.get_map() if maps else None)
    finally:
        env.end(0)
    for o in seen.seen:
        style = {"fc": "0.85", "ec": "0.4", "ls": "--" if o.moves else "-", "lw": 0.8}
        if isinstance(o.geometry, Circle):
            ax.add_patch(Disc(o.geometry.center, o.radius, **style))
        else:
            ax.add_patch(Shape(o.geometry.vertices, closed=o.geometry.closed, fill=o.geometry.closed, **style))
    if seen.map_points.shape[0]:
        ax.plot(*seen.map_points.T, ",", color="0.5")


def make_figure(mission, traces: dict[str, Trace]):
    """Every robot's path (m) over the world's obstacles and, for a team, the closest two bodies' gap over time."""
    plt = agg()
    team = any(len(tr.names) > 1 for tr in traces.values())
    fig, axes = plt.subplots(
        2 if team else 1, len(traces), figsize=(6 * len(traces), 8.5 if team else 5.5), squeeze=False
    )
    for j, (label, tr) in enumerate(traces.items()):
        centres = np.array(tr.pose)[:, :, :2]
        radii = np.array(tr.radii)
        ax = axes[0, j]
        _draw_world(ax, mission)
        for i, name in enumerate(tr.names):
            ax.plot(centres[:, i, 0], centres[:, i, 1], lw=0.8, color="C3" if name in tr.collided else None)
        ax.set(
            title=f"{mission.name}: {label}, {len(tr.arrived)}/{len(tr.names)} arrived, {len(tr.collided)} collided",
            xlabel="x [m]",
            ylabel="y [m]",
            aspect="equal",
        )
        if len(tr.names) > 1:
            gaps = []
            for step in centres:
                d = np.linalg.norm(step[:, None] - step[None], axis=2) - (radii[:, None] + radii[None])
                np.fill_diagonal(d, np.inf)
                gaps.append(d.min())
            ax = axes[1, j]
            ax.plot(tr.t, 100 * np.array(gaps), label="closest two bodies")
            ax.axhline(0.0, color="k", lw=0.6, ls="--")
            ax.set(xlabel="t [s]", ylabel="gap [cm]")
            ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def figure(mission, traces: dict[str, Trace], path: Path) -> None:
    """:func:`make_figure`, saved."""
    save(make_figure(mission, traces), path, dpi=90)
