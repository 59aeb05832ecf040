"""The picture of docs/architecture.md: the layers, and a mission file's way to a wheel command.

``python docs/architecture_figure.py`` writes docs/figures/architecture.png. Each box is a
module (or a package) of hqp; an arrow is data handed on, in the direction it flows.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

OUT = Path(__file__).parent / "figures" / "architecture.png"
H = 0.8  # box height

#: layers, top to bottom: (bottom, top, label, colour)
LAYERS = [
    (6.45, 9.05, "missions\nhqp.mission", "#eef7ea"),
    (3.25, 6.25, "simulation\nhqp.sim · hqp.worlds", "#fdf3e3"),
    (0.15, 3.05, "engine\nhqp (no files)", "#e8f0fb"),
]

#: boxes: key -> (x, y, width, label)
BOXES = {
    "file": (0.9, 8.05, 2.6, "mission.yaml"),
    "loader": (3.9, 8.05, 2.6, "loader · checks\npydantic schema"),
    "conditions": (6.9, 8.05, 2.6, "conditions\nholds(context)"),
    "types": (3.9, 6.65, 2.6, "task types registry\n(+ plug-ins)"),
    "world": (0.9, 5.05, 2.6, "World: kinematic,\nIR-SIM, plug-ins"),
    "control": (3.9, 5.05, 2.6, "MissionControl\nsupervisor · update"),
    "coord": (6.9, 5.05, 2.6, "Coordinator\nnsb … motor_schema"),
    "trace": (0.9, 3.55, 2.2, "Trace → outputs\nCSV · JSON · figures"),
    "robots": (0.9, 1.95, 2.6, "robots: control points\nu ↔ (v, ω) or wheels"),
    "tasks": (3.9, 1.95, 2.6, "tasks: Task[S] → Rows\nAvoidance, Clearance, …"),
    "solver": (6.9, 1.95, 2.6, "Controller\nHierarchySolver"),
    "geometry": (3.9, 0.45, 2.6, "geometry\nsigned_distance → σ, n̂"),
    "backends": (6.9, 0.45, 2.6, "methods · back-ends\ncascade, qpsolvers, DAQP"),
}

#: arrows: (from, to, what flows, sideways offset [data units] for a pair of opposite arrows)
ARROWS = [
    ("file", "loader", "text", 0.0),
    ("loader", "conditions", "when", 0.0),
    ("loader", "types", "TaskType", 0.0),
    ("types", "control", "build · update", 0.0),
    ("conditions", "control", "", 0.0),
    ("world", "control", "Sensed", 0.18),
    ("control", "world", "commands", -0.18),
    ("control", "coord", "state", 0.0),
    ("coord", "solver", "levels", -0.35),
    ("solver", "coord", "u", 0.35),
    ("control", "tasks", "Task objects", 0.0),
    ("geometry", "tasks", "", 0.0),
    ("tasks", "solver", "Rows", 0.0),
    ("solver", "backends", "QP", -0.35),
    ("backends", "solver", "x", 0.35),
    ("robots", "control", "control point", 0.0),
    ("world", "trace", "Row", 0.0),
]


def side(key: str, where: str) -> tuple[float, float]:
    x, y, w, _ = BOXES[key]
    return {"top": (x + w / 2, y + H), "bottom": (x + w / 2, y), "left": (x, y + H / 2), "right": (x + w, y + H / 2)}[
        where
    ]


def ends(a: str, b: str, offset: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """The facing sides of boxes ``a`` and ``b``, moved ``offset`` across the arrow."""
    ya, yb = BOXES[a][1], BOXES[b][1]
    if abs(ya - yb) < 0.5:  # side by side
        left_to_right = BOXES[a][0] < BOXES[b][0]
        (x0, y0), (x1, y1) = (
            (side(a, "right"), side(b, "left")) if left_to_right else (side(a, "left"), side(b, "right"))
        )
        return (x0, y0 + offset), (x1, y1 + offset)
    (x0, y0), (x1, y1) = (side(a, "top"), side(b, "bottom")) if ya < yb else (side(a, "bottom"), side(b, "top"))
    return (x0 + offset, y0), (x1 + offset, y1)


def main() -> None:
    fig, ax = plt.subplots(figsize=(10, 9.4))
    for bottom, top, label, colour in LAYERS:
        ax.add_patch(FancyBboxPatch((0.1, bottom), 9.55, top - bottom, boxstyle="round,pad=0.02", fc=colour, ec="0.75"))
        ax.text(0.45, (bottom + top) / 2, label, rotation=90, ha="center", va="center", fontsize=9, color="0.3")
    for x, y, w, label in BOXES.values():
        ax.add_patch(FancyBboxPatch((x, y), w, H, boxstyle="round,pad=0.03", fc="white", ec="0.2", lw=1.0))
        ax.text(x + w / 2, y + H / 2, label, ha="center", va="center", fontsize=8.5)
    for a, b, what, offset in ARROWS:
        start, end = ends(a, b, offset)
        arrow = FancyArrowPatch(start, end, arrowstyle="-|>", mutation_scale=11, lw=1.0, color="0.15")
        ax.add_patch(arrow)
        if what:
            mx, my = (start[0] + end[0]) / 2, (start[1] + end[1]) / 2
            horizontal = abs(start[1] - end[1]) < 1e-9
            ax.text(
                mx + (0 if horizontal else 0.07),
                my + (0.05 if horizontal and offset >= 0 else (-0.05 if horizontal else 0)),
                what,
                fontsize=7.5,
                color="#1f4e99",
                ha="center" if horizontal else "left",
                va=("bottom" if offset >= 0 else "top") if horizontal else "center",
            )
    ax.text(
        5.2,
        9.35,
        "every control step: World.sense → MissionControl.step → World.send → Trace row → World.advance",
        ha="center",
        fontsize=8.5,
        color="0.3",
    )
    ax.set(xlim=(0, 9.8), ylim=(0, 9.6), aspect="equal")
    ax.axis("off")
    ax.set_title("hqp: the layers, and a mission file's way to a wheel command", fontsize=11, pad=2)
    fig.tight_layout()
    OUT.parent.mkdir(exist_ok=True)
    fig.savefig(OUT, dpi=110)
    plt.close(fig)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
