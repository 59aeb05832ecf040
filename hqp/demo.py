r"""The engine on the paper's case study 5.1, in closed loop on the holonomic point.

The controlled point obeys :math:`\dot p = u` (the paper's set-up before its heading
controller, which arrives with the robot models), sampled every 50 ms and saturated
at 5 cm/s. Two stacks drive it from ``START`` to the goal past the obstacle:

* ``nsb``: the paper's Eq. (6), obstacle avoidance :math:`\sigma = \|p - p_o\|`,
  :math:`\sigma_d = d` over move-to-goal, with the paper's activation rule (closer
  than 10 cm and the move-to-goal velocity pointing at the obstacle); saturation
  scales the vector;
* ``hqp``: the same obstacle as a set-based task :math:`\sigma \ge d`, i.e. the row
  :math:`-\hat r^T u \le \lambda_1 (\sigma - d)`, always present and binding only
  near the circle, with the saturation as hard rows: a 16-gon inscribed in the
  5 cm/s circle (:math:`G_0 u \le h_0`), so the speed limit is a constraint of the
  hierarchy rather than a clip after it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import HierarchySolver, Level

START = np.array([0.0, 0.0])  # [m]; the paper does not give it
OBSTACLE = np.array([0.20, -0.05])  # [m]
GOAL = np.array([0.40, -0.03])  # [m]
SAFE, DETECT = 0.08, 0.10  # [m]
LAMBDA1, LAMBDA2 = 10.0, 1.0  # [1/s]
DT, VMAX = 0.05, 0.05  # [s], [m/s]


@dataclass
class Run:
    """A closed-loop run: times [s], positions [m], inputs [m/s], active obstacle task."""

    method: str
    t: np.ndarray
    p: np.ndarray
    u: np.ndarray
    active: np.ndarray

    @property
    def min_clearance(self) -> float:
        return float(np.min(np.linalg.norm(self.p - OBSTACLE, axis=1)))

    @property
    def final_error(self) -> float:
        return float(np.linalg.norm(self.p[-1] - GOAL))


_ANGLES = np.arange(16) * (2 * np.pi / 16)
#: speed limit as 16 hard rows: the inscribed 16-gon of the |u| <= VMAX circle
SPEED_G = np.column_stack((np.cos(_ANGLES), np.sin(_ANGLES)))
SPEED_H = np.full(16, VMAX * np.cos(np.pi / 16))


def _binding(level: Level, u: np.ndarray) -> bool:
    return bool(np.any(level.G @ u >= level.h - 1e-9))


def levels_at(p: np.ndarray, method: str) -> tuple[list[Level], bool]:
    """The stack at position ``p`` and whether the obstacle task is in it."""
    offset = p - OBSTACLE
    dist = float(np.linalg.norm(offset))
    rhat = offset / dist
    goal = Level(A=np.eye(2), b=LAMBDA2 * (GOAL - p), name="move_to_goal")
    if method == "hqp":
        return [Level(G=-rhat, h=[LAMBDA1 * (dist - SAFE)], name="obstacle_avoidance"), goal], True
    v2 = LAMBDA2 * (GOAL - p)
    if dist < DETECT and v2 @ rhat < 0:  # the paper's activation rule
        return [Level(A=rhat, b=[LAMBDA1 * (SAFE - dist)], name="obstacle_avoidance"), goal], True
    return [goal], False


def simulate(method: str, duration: float = 20.0) -> Run:
    """Integrate ``p' = u`` exactly over each 50 ms step (u is held constant)."""
    loop = HierarchySolver(method) if method != "hqp" else HierarchySolver("hqp", "daqp")
    steps = round(duration / DT)
    p = START.copy()
    ps, us, active = [p.copy()], [], []
    for _ in range(steps):
        levels, on = levels_at(p, method)
        if method == "hqp":
            sol = loop.solve(levels, G=SPEED_G, h=SPEED_H)
            u = sol.u
            on = _binding(levels[0], u)
        else:
            u = loop.solve(levels).u
            speed = float(np.linalg.norm(u))
            if speed > VMAX:  # the paper's saturation: scale the vector
                u = u * (VMAX / speed)
        p = p + DT * u
        ps.append(p.copy())
        us.append(u)
        active.append(on)
    return Run(method, np.arange(steps + 1) * DT, np.array(ps), np.array(us), np.array(active))


def plot(runs: list[Run], path: str) -> None:
    """Paths with the obstacle and its safety circle, and the speed over time (cm, as in the paper)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    circle = np.linspace(0, 2 * np.pi, 200)
    for radius, style in ((SAFE, "-"), (DETECT, ":")):
        ax.plot(
            100 * (OBSTACLE[0] + radius * np.cos(circle)),
            100 * (OBSTACLE[1] + radius * np.sin(circle)),
            "k" + style,
            lw=0.8,
        )
    ax.plot(*(100 * OBSTACLE), "kx")
    ax.plot(*(100 * GOAL), "g*", ms=12, label="goal")
    for run in runs:
        ax.plot(100 * run.p[:, 0], 100 * run.p[:, 1], label=run.method)
        ax2.plot(run.t[1:], 100 * np.linalg.norm(run.u, axis=1), label=run.method)
    ax.set(xlabel="x [cm]", ylabel="y [cm]", aspect="equal", title="path (safety circle 8 cm, detection 10 cm)")
    ax.legend(loc="upper left")
    ax2.set(xlabel="t [s]", ylabel="|u| [cm/s]", title="commanded speed")
    ax2.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
