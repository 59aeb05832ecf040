r"""Composing the active behaviours into one input: the hierarchy's methods and the paper's literal schemes.

Activation (all schemes, paper Sect. 5.1 a): an ``obstacle_avoidance`` task is in
the stack only while the point is closer than its detection distance **and** the
velocity of the level just below it points toward the obstacle. Then:

* ``nsb``, ``strict``, ``hqp`` — the active levels go to :class:`hqp.HierarchySolver`;
* ``layered`` (literal subsumption) — the highest active behaviour that is not
  fulfilled wins, :math:`u = v_i`; a fulfilled behaviour outputs zero and does not
  subsume (obstacle avoidance is fulfilled outside the safe distance);
* ``motor_schema`` (literal) — :math:`u = \sum_i \alpha_i v_i / \sum_i \alpha_i` over
  the active behaviours;
* ``weighted`` — Eq. (9): each active behaviour as velocity rows :math:`u = v_i`
  weighted by :math:`\alpha_i` (the ``motor_schema`` scheme) or one-hot on the
  behaviour the layered rule selects (the ``layered`` scheme), solved as one
  weighted least squares by ``method="weighted"``.

Each behaviour's velocity is Eq. (5), :math:`v_i = (J_i)^\dagger(\dot\sigma_{i,d} + \Lambda_i\tilde\sigma_i)`,
with the level's tasks stacked.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..level import Level
from ..linalg import pinv
from ..methods.closed_form import saturate
from ..solution import Recovery
from ..solver import HierarchySolver
from ..tasks import ObstacleAvoidance, PointState, SetTask, Task, stack

Array = NDArray[np.float64]


@dataclass
class Decision:
    """The input, which tasks made it (highest priority first), and what recovery the solver needed."""

    u: Array
    active: list[str]
    recovered: tuple[Recovery, ...] = ()


def level_velocity(tasks: list[Task | SetTask], point: PointState) -> Array:
    """Eq. (5) for the stacked equality rows of one level."""
    rows = [t.rows(point) for t in tasks if isinstance(t, Task)]
    if not rows:
        return np.zeros(point.n)
    A = np.vstack([r[0] for r in rows])
    b = np.concatenate([r[1] for r in rows])
    return pinv(A) @ b


def _fulfilled(task: Task | SetTask, point: PointState, tolerance: float) -> bool:
    """Layered's rule: obstacle avoidance is fulfilled within ``tolerance`` [m] of its safe distance.

    Exactly at the safe distance its output tends to zero continuously, and a robot
    held there by a vanishing push would stop dead; the tolerance hands over to the
    lower behaviour a little before, which is what makes layered chatter around the
    circle toward the goal (the paper's Fig. 10) instead of stopping.
    """
    if isinstance(task, ObstacleAvoidance):
        return float(np.hypot(*(point.position - task.center))) >= task.safe_distance - tolerance
    return False


class Coordinator:
    """One coordination method, kept across steps (the QP workspaces live here)."""

    def __init__(
        self,
        method: str,
        solver: str | None,
        weights: dict[str, float],
        scheme: str,
        fulfilled_tolerance: float = 0.0,
        *,
        recover: bool = True,
    ) -> None:
        self.method = method
        self.fulfilled_tolerance = fulfilled_tolerance
        self.weights = weights
        self.scheme = scheme
        if method in ("nsb", "strict"):
            self.solver = HierarchySolver(method)
        elif method in ("hqp", "weighted"):
            self.solver = HierarchySolver(method, solver, recover=recover)
        else:
            self.solver = None

    def active_levels(self, levels: list[list[Task | SetTask]], point: PointState) -> list[list[Task | SetTask]]:
        """The stack with inactive obstacle tasks removed (empty levels dropped)."""
        out = []
        for k, level in enumerate(levels):
            below = levels[k + 1] if k + 1 < len(levels) else None
            keep = []
            lower_dir = None  # the point's velocity under the level below, computed once if needed
            for task in level:
                if isinstance(task, ObstacleAvoidance):
                    if lower_dir is None:
                        v_lower = level_velocity(below, point) if below else np.zeros(point.n)
                        lower_dir = point.jacobian @ v_lower
                    if not task.is_active(point, lower_dir):
                        continue
                keep.append(task)
            if keep:
                out.append(keep)
        return out

    def _layered_choice(self, levels: list[list[Task | SetTask]], point: PointState) -> int | None:
        for k, level in enumerate(levels):
            if not all(_fulfilled(t, point, self.fulfilled_tolerance) for t in level):
                return k
        return None

    def decide(self, levels: list[list[Task | SetTask]], point: PointState, lb: Array, ub: Array) -> Decision:
        """The input ``u`` for this step."""
        active = self.active_levels(levels, point)
        names = [t.label for level in active for t in level]
        if not active:
            return Decision(np.zeros(point.n), [])
        m = self.method
        if m in ("nsb", "strict", "hqp"):
            sol = self.solver.solve(stack(point, active), lb=lb, ub=ub)
            return Decision(sol.u, names, sol.recovered)
        recovered: tuple[Recovery, ...] = ()
        velocities = [level_velocity(level, point) for level in active]
        alphas = np.array([self.weights.get(level[0].label, 1.0) for level in active])
        if m == "layered" or (m == "weighted" and self.scheme == "layered"):
            k = self._layered_choice(active, point)
            if k is None:
                return Decision(np.zeros(point.n), [])
            alphas = np.zeros(len(active))
            alphas[k] = 1.0
            names = [t.label for t in active[k]]
        if m == "weighted":
            rows = [
                Level(A=np.eye(point.n), b=v, weight=a, name=lv[0].label)
                for v, a, lv in zip(velocities, alphas, active)
            ]
            sol = self.solver.solve(rows)
            u, recovered = sol.u, sol.recovered
        elif m == "layered":
            u = velocities[int(np.argmax(alphas))]
        else:  # motor schema
            total = alphas.sum()
            u = sum(a * v for a, v in zip(alphas, velocities)) / total if total > 0 else np.zeros(point.n)
        # the paper's saturation for the literal schemes: shrink u along itself into the bounds
        return Decision(u * saturate(u, lb, ub), names, recovered)
