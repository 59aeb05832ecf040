"""What every mission's figures share: the obstacles, the fixed goals, the field, the frames of a GIF (in cm)."""

from __future__ import annotations

from typing import Any

import numpy as np


def circle(ax, center, radius, style, scale=100.0, label=None) -> None:
    """A circle of ``radius`` [m] about ``center`` [m], drawn in cm (``scale``)."""
    a = np.linspace(0, 2 * np.pi, 200)
    x, y = scale * (center[0] + radius * np.cos(a)), scale * (center[1] + radius * np.sin(a))
    ax.plot(x, y, style, lw=0.8, label=label)


#: what a task's circle means, by its line style (the task types' ``circles``)
CIRCLE_LABELS = {"k-": "safety distance", "k:": "detection distance"}


def obstacles(ax, mission: Any) -> None:
    """The tasks' safety circles about point obstacles, and polygons and polylines as themselves (cm)."""
    labelled: set[str] = set()  # each kind once in the legend

    def once(label: str) -> str | None:
        if label in labelled:
            return None
        labelled.add(label)
        return label

    for spec in mission.tasks.values():
        for center, radius, style in spec.circles(mission):
            ax.plot(100 * center[0], 100 * center[1], "kx", label=once("obstacle"))
            circle(ax, center, radius, style, label=once(CIRCLE_LABELS.get(style, "obstacle circle")))
    for o in mission.world.obstacles:  # polygons and polylines as themselves
        if o.is_shape:
            v = 100 * np.asarray(o.vertices, dtype=np.float64)
            if o.is_closed:
                ax.fill(v[:, 0], v[:, 1], color="0.8", ec="k", lw=0.8, label=once("obstacle"))
            else:
                ax.plot(v[:, 0], v[:, 1], "k-", lw=2.0, label=once("obstacle"))


def world(ax, mission: Any) -> None:
    """The fixed goals, the field, the goal mouth and the rest position, labelled (cm)."""
    goal_label = "goal"
    for spec in mission.tasks.values():
        goal = spec.fixed_goal(mission)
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


#: a GIF has at most this many frames: a longer run is shown faster (the work and the file stay bounded)
MAX_FRAMES = 300


def frame_steps(steps: int, dt: float, fps: int) -> range:
    """The steps a GIF shows: ``fps`` frames per simulated second, at most :data:`MAX_FRAMES` of them."""
    stride = max(1, round(1.0 / (fps * dt)), -(-steps // MAX_FRAMES))
    return range(0, steps, stride)


def agg() -> Any:
    """``matplotlib.pyplot`` on the Agg back-end (files, no window)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, path, dpi: int = 100) -> None:
    """Write ``fig`` to ``path`` and close it."""
    fig.savefig(path, dpi=dpi)
    agg().close(fig)
