"""What ``hqp run`` writes for an IR-SIM mission: a team's trajectory.csv and GIF, a figure of its own."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .irsim_run import IrsimTrace
from .team_outputs import TrajectoryWriter, animation

__all__ = ["TrajectoryWriter", "animation", "figure", "make_figure"]


def make_figure(mission, traces: dict[str, IrsimTrace]):
    """Every robot's path (m) and the closest two bodies' gap over time, per run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(traces), figsize=(6 * len(traces), 8.5), squeeze=False)
    for j, (label, tr) in enumerate(traces.items()):
        centres = np.array(tr.pose)[:, :, :2]
        radii = np.array(tr.radii)
        ax = axes[0, j]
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


def figure(mission, traces: dict[str, IrsimTrace], path: Path) -> None:
    """:func:`make_figure`, saved."""
    import matplotlib.pyplot as plt

    fig = make_figure(mission, traces)
    fig.savefig(path, dpi=90)
    plt.close(fig)
