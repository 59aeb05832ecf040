r"""A stack of tasks and limits, solved every control step: :class:`Controller` and :func:`solve_tasks`.

A controller holds the stack — one entry per priority level, the tasks of a level
side by side — the limits under it, and the :class:`HierarchySolver` it keeps from
one step to the next. Each :meth:`Controller.solve`:

1. decides which tasks are in (each task's :class:`~hqp.tasks.Activation`, read
   against the input the level just below would ask on its own, Eq. 5; the
   hysteresis state is kept here), and drops the levels left empty;
2. asks every task in for its rows (:meth:`~hqp.tasks.Task.rows`) and sets them side
   by side, weighted by the tasks' ``weight``;
3. solves the hierarchy with the limits and bounds under every level.

``controller.active`` then names the tasks that were in, highest priority first.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .backends import Backend
from .errors import InputError
from .level import Level
from .linalg import pinv
from .solution import Solution
from .solver import HierarchySolver
from .tasks.base import PointState, Rows, Task, _level
from .tasks.limits import Limit

Array = NDArray[np.float64]


def _levels_of(stack: Sequence[Sequence[Task] | Task]) -> tuple[tuple[Task, ...], ...]:
    out = []
    for k, entry in enumerate(stack):
        tasks = (entry,) if isinstance(entry, Task) else tuple(entry)
        if not tasks:
            raise InputError(f"controller: level {k} has no task")
        for task in tasks:
            if not isinstance(task, Task):
                raise InputError(f"controller: level {k} holds {type(task).__name__}, not a task")
        out.append(tasks)
    if not out:
        raise InputError("controller: the stack is empty; give at least one task")
    return tuple(out)


class Controller:
    """Tasks by priority, limits under them, solved every step (module docstring).

    Args:
        stack: one entry per priority level, highest first: a task, or a list of tasks
            that share the level (weighted by their ``weight``).
        method: as :class:`HierarchySolver` (``"hqp"``, ``"nsb"``, ``"strict"``, ``"weighted"``).
        solver: the QP back-end for ``"hqp"`` and ``"weighted"``.
        limits: hard rows under every level (:class:`~hqp.tasks.Limit` objects).
        lb, ub: bounds on ``u`` under every level (e.g. a control point's ``bounds()``).
        **options: passed to :class:`HierarchySolver` (``accuracy``, ``damping``, ...).

    """

    def __init__(
        self,
        stack: Sequence[Sequence[Task] | Task],
        *,
        method: str = "hqp",
        solver: str | Backend | None = None,
        limits: Sequence[Limit] = (),
        lb: ArrayLike | None = None,
        ub: ArrayLike | None = None,
        **options: Any,
    ) -> None:
        self.stack = _levels_of(stack)
        for limit in limits:
            if not isinstance(limit, Limit):
                raise InputError(f"controller: limits holds {type(limit).__name__}, not an hqp.tasks.Limit")
        self.limits = tuple(limits)
        self.lb = None if lb is None else np.asarray(lb, dtype=np.float64)
        self.ub = None if ub is None else np.asarray(ub, dtype=np.float64)
        self.solver = HierarchySolver(method, solver, **options)
        #: the tasks that were in at the last solve, per level, highest first
        self.active: list[list[str]] = []
        self._was_active: dict[int, bool] = {}

    def reset(self) -> None:
        """Forget the activations' hysteresis and the back-ends' workspaces."""
        self._was_active.clear()
        self.solver.reset()

    def levels(self, point: PointState) -> list[Level]:
        """The hierarchy of this step: the tasks that are in, by level (step 1-2 of the module docstring)."""
        rows: dict[int, Rows] = {}

        def rows_of(task: Task) -> Rows:
            r = rows.get(id(task))
            if r is None:
                r = rows[id(task)] = task.rows(point)
            return r

        out: list[Level] = []
        self.active = []
        for k, tasks in enumerate(self.stack):
            kept = []
            below: Array | None = None
            for task in tasks:
                act = task.activation
                if act is not None:
                    sigma, row = task.signal(point)
                    rate = 0.0
                    if act.approaching:
                        if below is None:
                            below = self._velocity_below(k, point, rows_of)
                        rate = float(row @ below)
                    on = act.active(sigma, rate, self._was_active.get(id(task), False))
                    self._was_active[id(task)] = on
                    if not on:
                        continue
                kept.append(task)
            if kept:
                out.append(_level(kept, point, rows=[rows_of(t) for t in kept]))
                self.active.append([t.label for t in kept])
        return out

    def _velocity_below(self, k: int, point: PointState, rows_of) -> Array:
        """The input the level below asks on its own (Eq. 5 for its equality rows); zero under the last."""
        if k + 1 >= len(self.stack):
            return np.zeros(point.n)
        blocks = [rows_of(t) for t in self.stack[k + 1]]
        A = np.concatenate([r.A for r in blocks]) if len(blocks) > 1 else blocks[0].A
        if not A.shape[0]:
            return np.zeros(point.n)
        b = np.concatenate([r.b for r in blocks]) if len(blocks) > 1 else blocks[0].b
        return pinv(A) @ b

    def hard_rows(self, point: PointState) -> tuple[Array | None, Array | None]:
        """The limits' rows stacked, ``(None, None)`` without limits."""
        if not self.limits:
            return None, None
        parts = [limit.rows(point) for limit in self.limits]
        if len(parts) == 1:
            return parts[0]
        return np.vstack([G for G, _ in parts]), np.concatenate([h for _, h in parts])

    def solve(self, point: PointState) -> Solution:
        """The input ``u`` of this step (``solution.u``) and what every level achieved.

        With no task in (every one inactive), ``u = 0`` by a solution of no level.
        """
        levels = self.levels(point)
        if not levels:
            return _idle(point.n, self.solver)
        G, h = self.hard_rows(point)
        return self.solver.solve(levels, lb=self.lb, ub=self.ub, G=G, h=h)


def _idle(n: int, solver: HierarchySolver) -> Solution:
    """The solution when no task is in: stand still."""
    return Solution._of(
        u=np.zeros(n),
        method=solver.method,
        solver="none",
        status="no task active",
        inputs=(),
        optimised=[],
        build_time=0.0,
        solve_time=0.0,
        hold_tolerance=0.0,
        saturation_scale=1.0,
        iterations=0,
        recovered=(),
        level_solvers=(),
    )


def solve_tasks(
    point: PointState,
    stack: Sequence[Sequence[Task] | Task],
    *,
    method: str = "hqp",
    solver: str | Backend | None = None,
    limits: Sequence[Limit] = (),
    lb: ArrayLike | None = None,
    ub: ArrayLike | None = None,
    **options: Any,
) -> Solution:
    """One step of a :class:`Controller` made for it: tasks and limits in, ``solution.u`` out.

    Example::

        obstacle = ObstacleAvoidance(center=(0.20, -0.05), safe_distance=0.08, gain=10.0)
        goal = MoveToGoal(goal=(0.40, -0.03))
        u = hqp.solve_tasks(point, [obstacle, goal], method="nsb").u

    In a control loop make one :class:`Controller` instead: it keeps the back-end's
    workspace and the activations' hysteresis.
    """
    ctrl = Controller(stack, method=method, solver=solver, limits=limits, lb=lb, ub=ub, **options)
    return ctrl.solve(point)
