r"""Composing the active behaviours into one input: the hierarchy's methods and the paper's literal schemes.

Activation (all schemes, paper Sect. 5.1 a): an ``obstacle_avoidance`` task is in
the stack only while the point is closer than its detection distance **and** the
velocity of the levels below it points toward the obstacle (missions' stacks have
two levels: the lower level's own velocity; :mod:`hqp.tasks.activation`). Then:

* ``nsb``, ``strict``, ``hqp`` — the active levels go to :class:`hqp.HierarchySolver`;
* ``layered`` (literal subsumption) — the highest active behaviour that is not
  fulfilled wins, :math:`u = v_i`; a fulfilled behaviour outputs zero and does not
  subsume. Each task says when it is (:meth:`hqp.tasks.Task.fulfilled`): obstacle
  avoidance outside its safe distance less ``fulfilled_tolerance`` — exactly at the
  safe distance its output tends to zero continuously, and a robot held there by a
  vanishing push would stop dead; the tolerance hands over to the lower behaviour a
  little before, which is what makes layered chatter around the circle toward the goal
  (the paper's Fig. 10) instead of stopping — in a team each robot's obstacle, every
  pair of inter-robot avoidance, and a formation whose every robot is within the
  tolerance of its place; the other tasks never are;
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

from ..controller import Controller
from ..level import Level
from ..linalg import pinv_solve
from ..methods.closed_form import saturate
from ..solution import Recovery
from ..solver import HierarchySolver
from ..tasks import PointState, Task, TeamState

Array = NDArray[np.float64]


@dataclass
class Decision:
    """The input, which tasks made it (highest priority first), and what recovery the solver needed."""

    u: Array
    active: list[str]
    recovered: tuple[Recovery, ...] = ()
    #: the activation still took rows at the controller's last pass (Controller's activation_passes)
    unsettled: bool = False


def level_velocity(level: Level) -> Array:
    r"""Eq. (5) for the equality rows of one level: :math:`v = A^\dagger b`."""
    if not level.m:
        return np.zeros(level.n)
    return pinv_solve(level.A, level.b)


class Coordinator:
    """One coordination method over the supervisor's stacks, kept across steps.

    A :class:`~hqp.Controller` per supervisor state holds that state's stack (its
    tasks' activations and hysteresis, the back-end's workspaces).
    """

    def __init__(
        self,
        stacks: dict[str, list[list[Task]]],
        method: str,
        solver: str | None,
        weights: dict[str, float],
        scheme: str,
        fulfilled_tolerance: float = 0.0,
        *,
        lb: Array | None = None,
        ub: Array | None = None,
        recover: bool = True,
        activation_passes: int = 1,
    ) -> None:
        self.method = method
        self.fulfilled_tolerance = fulfilled_tolerance
        self.weights = weights
        self.scheme = scheme
        self.lb, self.ub = lb, ub
        if method in ("nsb", "strict"):
            make = {"method": method}
        elif method == "hqp":
            make = {"method": "hqp", "solver": solver, "recover": recover}
        else:  # the literal schemes and weighted: the controllers only pick the active levels
            make = {"method": "nsb"}
        if method in ("nsb", "strict", "hqp"):
            make["activation_passes"] = activation_passes
        self.controllers = {s: Controller(stack, lb=lb, ub=ub, **make) for s, stack in stacks.items()}
        self.solver = None
        if method == "weighted":
            self.solver = HierarchySolver("weighted", solver, recover=recover)
        elif method in ("nsb", "strict", "hqp"):
            self.solver = next(iter(self.controllers.values())).solver if self.controllers else None

    def use_solver(self, solver: HierarchySolver) -> None:
        """Solve every state's hierarchy with ``solver`` (e.g. one with a back-end of your own)."""
        for ctrl in self.controllers.values():
            ctrl.solver = solver
        self.solver = solver

    def _layered_choice(self, levels: list[list[Task]], point: PointState | TeamState) -> int | None:
        for k, level in enumerate(levels):
            if not all(t.fulfilled(point, self.fulfilled_tolerance) for t in level):
                return k
        return None

    def decide(self, state: str, point: PointState | TeamState) -> Decision:
        """The input ``u`` for this step, in supervisor state ``state``."""
        ctrl = self.controllers[state]
        m = self.method
        if m in ("nsb", "strict", "hqp"):
            sol = ctrl.solve(point)
            return Decision(sol.u, ctrl.active_labels, sol.recovered, sol.activation_unsettled)
        levels = ctrl.levels(point)
        if not levels:
            return Decision(np.zeros(point.n), [])
        active = ctrl.active_tasks
        names = [task.label for level in active for task in level]
        recovered: tuple[Recovery, ...] = ()
        velocities = [level_velocity(level) for level in levels]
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
                Level(A=np.eye(point.n), b=v, alpha=a, name=lv[0].label) for v, a, lv in zip(velocities, alphas, active)
            ]
            sol = self.solver.solve(rows)
            u, recovered = sol.u, sol.recovered
        elif m == "layered":
            u = velocities[int(np.argmax(alphas))]
        else:  # motor schema
            total = alphas.sum()
            u = sum(a * v for a, v in zip(alphas, velocities)) / total if total > 0 else np.zeros(point.n)
        # the paper's saturation for the literal schemes: shrink u along itself into the bounds
        return Decision(u * saturate(u, self.lb, self.ub), names, recovered)
