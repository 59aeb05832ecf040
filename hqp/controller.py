r"""A stack of tasks and limits, solved every control step: :class:`Controller` and :func:`solve_tasks`.

A controller holds the stack — one entry per priority level, the tasks of a level
side by side — the limits under it, and the :class:`HierarchySolver` it keeps from
one step to the next. Each :meth:`Controller.solve`:

1. decides which tasks are in (each task's :class:`~hqp.tasks.Activation`, read
   against the motion the rest of the stack would give without the task's level:
   Eq. (6) over the levels below, then over those above as decided; on two levels,
   the lower level's own input, Eq. 5. The hysteresis state is kept here. A task
   that ``reads_below``, e.g. a team's pair rows, is given that motion and keeps
   its rows one by one), and drops the levels left empty;
2. asks every task in for its rows (:meth:`~hqp.tasks.Task.rows`) and sets them side
   by side, weighted by the tasks' ``weight``;
3. solves the hierarchy with the limits and bounds under every level.

``controller.active`` then names the tasks that were in, highest priority first.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import sparse

from . import threads
from .backends import Backend
from .errors import InputError, not_finite
from .level import Level
from .linalg import RCOND, pinv_solve, pinv_step, weighted_equality_rows
from .problem import Bounds, Hierarchy, _hard_rows, check_bounds
from .solution import LazyLevels, Solution, Status
from .solver import HierarchySolver
from .tasks.base import PointState, Rows, Task, _level
from .tasks.limits import Limit
from .tasks.team import TeamState, prepare_pair_search, robot_blocks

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
        activation_passes: how often a step may decide the rows of the tasks that read the
            motion below (a team's pairs, sensed points). ``1``, the paper's rule: a row is
            in while the motion of the levels below closes it. More: the step is solved
            again with every row that the motion just found also closes, until no row
            comes in (a crowd, where one pair's avoidance pushes a robot onto a third);
            a step still taking rows at the last pass says so (``solution.activation_unsettled``).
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
        activation_passes: int = 1,
        **options: Any,
    ) -> None:
        self.stack = _levels_of(stack)
        if isinstance(activation_passes, bool) or not isinstance(activation_passes, int) or activation_passes < 1:
            raise InputError(f"controller: activation_passes must be an integer >= 1, got {activation_passes!r}")
        self.activation_passes = activation_passes
        self._also: Array | None = None  # this step's motions that also decide the rows read below (passes > 1)
        self._reads_below = any(task.reads_below for tasks in self.stack for task in tasks)
        for limit in limits:
            if not isinstance(limit, Limit):
                raise InputError(f"controller: limits holds {type(limit).__name__}, not an hqp.tasks.Limit")
        self.limits = tuple(limits)
        self.lb, self.ub = _bound_vector(lb, "lb"), _bound_vector(ub, "ub")
        self.solver = HierarchySolver(method, solver, **options)
        self._bounds: dict[int, Bounds | None] = {}  # checked once per input size
        n = _input_size(self.lb, self.ub)
        if n is not None:  # what its first step would import and check, done now
            self.solver.prepare(n)  # a team's sparse back-ends
            prepare_pair_search([task for tasks in self.stack for task in tasks], n)
            self._bounds_for(n)  # bad bounds are told here, not at the first step
        # Eq. (6) straight on the rows (Controller._solve_nsb), while the solver is this nsb one: a solver
        # assigned later (Coordinator.use_solver, a recorder) is called as it is
        self._nsb_solver = self.solver if method == "nsb" else None
        # the level below's A^# b, made for an activation, is Eq. (6)'s first term only with pinv_solve's defaults
        self._reuse_below = self.solver.damping == 0.0 and self.solver.rcond == RCOND
        self._below: tuple[int, Array] | None = None  # the last velocity of a level below, by level
        self._composed: dict[int, tuple[Array | None, list[Rows | None]]] = {}  # per step: Eq. (6) below a level
        #: per step, each composition's step of Eq. (6) by its rows: id(A) -> (A, b, input, output)
        self._steps: dict[int, tuple[Array, Array, Array | None, Array]] = {}
        self._kept: list[Sequence[Task]] = []  # the tasks that were in at the last solve, per level
        self._was_active: dict[int, bool] = {}

    def set_bounds(self, lb: ArrayLike | None, ub: ArrayLike | None) -> None:
        """New bounds ``lb <= u <= ub`` from the next solve on (a robot held still: its bounds 0)."""
        lb, ub = _bound_vector(lb, "lb"), _bound_vector(ub, "ub")
        if _same(lb, self.lb) and _same(ub, self.ub):
            return  # the usual step: nothing changed, the checked bounds stay
        self.lb, self.ub = lb, ub
        self._bounds.clear()
        n = _input_size(lb, ub)
        if n is not None:
            self._bounds_for(n)  # told here, by the call that set them

    def reset(self) -> None:
        """Forget the activations' hysteresis and the back-ends' workspaces."""
        self._was_active.clear()
        self.solver.reset()

    def levels(self, point: PointState) -> list[Level]:
        """The hierarchy of this step: the tasks that are in, by level (step 1-2 of the module docstring)."""
        return [_level(tasks, point, rows=rows) for _, tasks, rows in self._active(point)]

    def _active(self, point: PointState) -> list[tuple[int, Sequence[Task], list[Rows]]]:
        """Per level kept, its index, its tasks that are in and their rows; records them for :attr:`active`.

        Each task's rows are asked for once: an activation that looks at the level
        below asks for that level's rows, which its own level then reuses.
        """
        out: list[tuple[int, Sequence[Task], list[Rows]]] = []
        kept_tasks: list[Sequence[Task]] = []
        was = self._was_active
        also = self._also
        self._below = None
        if self._composed:  # this step's compositions below, made on demand
            self._composed.clear()
            self._steps.clear()
        ahead: list[Rows | None] | None = None  # this level's rows, if the level above asked for them
        for k, tasks in enumerate(self.stack):
            known, ahead = ahead, None
            if len(tasks) == 1 and tasks[0].activation is None and not tasks[0].reads_below:  # one task, always in
                out.append((k, tasks, known if known is not None else [tasks[0].rows(point)]))  # type: ignore[arg-type]
                kept_tasks.append(tasks)
                continue
            kept: list[Task] = []
            kept_rows: list[Rows] = []
            below: Array | None = None
            for j, task in enumerate(tasks):
                if task.reads_below:  # rows kept one by one against the motion without them (a team's pairs)
                    if below is None:
                        below, ahead = self._motion_without(k, point, out)
                    r = task.rows_below(point, below if also is None else np.vstack((below, also)))
                    if r.count:
                        kept.append(task)
                        kept_rows.append(r)
                    continue
                act = task.activation
                if act is not None:
                    key = id(task)
                    if act.within is not None and not act.within_reach(task.signal_value(point), was.get(key, False)):
                        was[key] = False  # out of reach: σ alone decides, and no row is made
                        continue
                    sigma, row = task.signal(point)
                    on = True
                    if act.approaching:  # the rate only when the distance lets it matter
                        if below is None:
                            below, ahead = self._motion_without(k, point, out)
                        on = float(row.dot(below)) + task.drift(point) < 0.0  # .dot: cheaper than @ on 2-vectors
                    was[key] = on
                    if not on:
                        continue
                    r = task.rows_given(point, sigma, row)
                else:
                    r = known[j] if known is not None and known[j] is not None else task.rows(point)
                kept.append(task)
                kept_rows.append(r)
            if kept:
                out.append((k, kept, kept_rows))
                kept_tasks.append(kept)
        self._kept = kept_tasks
        return out

    @property
    def active(self) -> list[list[str]]:
        """The labels of the tasks that were in at the last solve, per level, highest priority first."""
        return [[task.label for task in tasks] for tasks in self._kept]

    @property
    def active_labels(self) -> list[str]:
        """:attr:`active` flattened: the labels of the tasks in at the last solve, highest priority first."""
        return [task.label for tasks in self._kept for task in tasks]

    @property
    def active_tasks(self) -> list[list[Task]]:
        """The tasks that were in at the last solve, per level, highest priority first."""
        return [list(tasks) for tasks in self._kept]

    def _motion_without(self, k: int, point: PointState, above: list) -> tuple[Array, list[Rows] | None]:
        r"""The input the stack gives without level ``k``, and level ``k + 1``'s rows.

        Eq. (6) over every other level: those below with every task in
        (:meth:`_velocity_below`), then those above ``k`` as they were decided this step.
        For an activation on the top level it is the velocity of the levels below; an
        obstacle row under another level's row sees the motion that row lets through.
        """
        v, ahead = self._velocity_below(k, point)
        if not above:  # the top level: the levels below are all there is
            return v, ahead
        for _, _, rows in reversed(above):  # from level k - 1 up to the top, as Eq. (6) composes
            A = rows[0].A if len(rows) == 1 else np.concatenate([r.A for r in rows])
            if A.shape[0]:
                b = rows[0].b if len(rows) == 1 else np.concatenate([r.b for r in rows])
                v = pinv_step(A, b, v)
        return v, ahead

    def _velocity_below(self, k: int, point: PointState) -> tuple[Array, list[Rows | None] | None]:
        r"""The input the levels below ``k`` give together, and level ``k + 1``'s rows of always-on tasks.

        Eq. (6) from the lowest level up, :math:`v_{k+1} + N_{k+1}(v_{k+2} + \dots)`, each
        level's tasks judged against the motion of the levels under it (a task's
        activation, a team task's per-row rule; the hysteresis as it stands). For the
        usual two levels it is the lower level's own input, Eq. (5); zero under the last.
        """
        last = len(self.stack) - 1
        if k >= last:
            return np.zeros(point.n), None
        lowest = self.stack[last]
        if k + 1 == last and len(lowest) == 1 and lowest[0].activation is None and not lowest[0].reads_below:
            rows = [lowest[0].rows(point)]  # the usual case: one task below, always in (its own velocity, Eq. 5)
            A, b = rows[0].A, rows[0].b
            if not A.shape[0]:
                return np.zeros(point.n), rows  # type: ignore[return-value]
            v = pinv_solve(A, b)
            self._below = (last, v)  # the last level's own input: Eq. (6)'s first term when it is the lowest in
            return v, rows  # type: ignore[return-value]
        v, rows = self._composed_below(k, point)
        # level k + 1's rows are reused by its own level only where no rule decides them
        ahead = [r if t.activation is None and not t.reads_below else None for t, r in zip(self.stack[k + 1], rows)]
        return (np.zeros(point.n) if v is None else v), ahead

    def _composed_below(self, k: int, point: PointState) -> tuple[Array | None, list[Rows | None]]:
        """Eq. (6) over the levels below ``k`` (``None``: zero) and level ``k + 1``'s rows, once per step each.

        Level ``k + 1`` is composed on the motion below it, so every level's composition
        is made once in a step however many levels above ask (a team's stack has several
        rules, and its levels' pseudo-inverses are SVDs of hundreds of rows).
        """
        done = self._composed.get(k)
        if done is not None:
            return done
        if k >= len(self.stack) - 1:
            done = (None, [])
        else:
            v, _ = self._composed_below(k + 1, point)
            rows = [self._rows_under(task, point, v) for task in self.stack[k + 1]]
            parts = [r for r in rows if r is not None]
            if parts:
                A = parts[0].A if len(parts) == 1 else np.concatenate([r.A for r in parts])
                if A.shape[0]:
                    b = parts[0].b if len(parts) == 1 else np.concatenate([r.b for r in parts])
                    before, v = v, (pinv_solve(A, b) if v is None else pinv_step(A, b, v))
                    self._steps[id(A)] = (A, b, before, v)
            done = (v, rows)
        self._composed[k] = done
        return done

    def _rows_under(self, task: Task, point: PointState, motion: Array | None) -> Rows | None:
        """``task``'s rows in the motion of the levels under it (``None``: zero), ``None`` when it is out."""
        if task.reads_below:
            return task.rows_below(point, np.zeros(point.n) if motion is None else motion)
        act = task.activation
        if act is None:
            return task.rows(point)
        sigma, row = task.signal(point)
        if not act.within_reach(sigma, self._was_active.get(id(task), False)):
            return None
        if act.approaching and (0.0 if motion is None else float(row.dot(motion))) + task.drift(point) >= 0.0:
            return None
        return task.rows_given(point, sigma, row)

    def hard_rows(self, point: PointState) -> tuple[Array | None, Array | None]:
        """The limits' rows stacked, ``(None, None)`` without limits."""
        if not self.limits:
            return None, None
        parts = [limit.constraint(point) for limit in self.limits]
        if len(parts) == 1:
            return parts[0]
        return np.vstack([G for G, _ in parts]), np.concatenate([h for _, h in parts])

    def _bounds_for(self, n: int) -> Bounds | None:
        """``lb <= u <= ub`` checked once per input size (:func:`~hqp.problem.check_bounds` raises the message)."""
        if n not in self._bounds:
            self._bounds[n] = check_bounds(self.lb, self.ub, n)
        return self._bounds[n]

    def solve(self, point: PointState) -> Solution:
        """The input ``u`` of this step (``solution.u``) and what every level achieved.

        With no task in (every one inactive), ``u = 0`` by a solution of no level.
        """
        if point.n >= threads.LIMIT_FROM:  # a team's step: BLAS threads limited (hqp.threads)
            with threads.limit(point.n, self.solver.blas_threads):
                return self._solve(point)
        return self._solve(point)

    def _solve(self, point: PointState) -> Solution:
        t0 = time.perf_counter()
        active = self._active(point)
        solution = self._solve_active(active, point, t0)
        if self.activation_passes == 1 or not self._reads_below:
            return solution
        motions, passes = [], 1
        while True:  # the rows the solved motion also closes, until none comes in
            before, kept = _rows_read_below(active), self._kept
            motions.append(solution.u)
            self._also = np.vstack(motions)
            try:
                active = self._active(point)
            finally:
                self._also = None
            if _rows_read_below(active) == before:  # the same rows: the solution stands
                return solution
            if passes == self.activation_passes:
                self._kept = kept  # the tasks of the solution returned
                return dataclasses.replace(solution, activation_unsettled=True)
            solution = self._solve_active(active, point, t0)
            passes += 1

    def _solve_active(
        self, active: list[tuple[int, Sequence[Task], list[Rows]]], point: PointState, t0: float
    ) -> Solution:
        """The hierarchy of the tasks in, solved (step 3 of the module docstring)."""
        if not active:
            return _idle(point.n, self.solver)
        if self.solver is self._nsb_solver and not self.limits:
            return self._solve_nsb(active, point, t0)
        levels = [_level(tasks, point, rows=rows) for _, tasks, rows in active]
        n = point.n
        G, h = self.hard_rows(point)
        if G is not None:
            G, h = _hard_rows(G, h, n)
        hierarchy = Hierarchy(tuple(levels), n, self._bounds_for(n), G, h, input_groups(point))
        return self.solver.solve_hierarchy(hierarchy, t0=t0)

    def _solve_nsb(self, active, point: PointState, t0: float) -> Solution:
        r"""Eq. (6) straight on the tasks' rows: :math:`u \leftarrow u + A_k^\#(b_k - A_k u)` from the lowest level up.

        The same arithmetic as ``method="nsb"`` on levels (:func:`hqp.methods.closed_form.solve_nsb`),
        without making and checking the levels first: the rows are checked by one test of
        the result (a NaN or an infinity in any row reaches ``u``); only then are the levels
        made, with their checks, to name the culprit.
        """
        solver = self.solver
        damping, rcond = solver.damping, solver.rcond
        u: Array | None = None  # None: zero, nothing composed yet
        below = self._below if self._reuse_below else None
        steps = self._steps if self._reuse_below else {}
        for k, tasks, rows in reversed(active):
            first = rows[0]
            w = tasks[0].weight
            if len(rows) == 1 and not first.G.shape[0] and type(w) in _SCALARS and w == 1:
                if u is None and below is not None and below[0] == k and len(self.stack[k]) == 1:
                    u = below[1]  # computed for the activation above: the same A^# b
                    continue
                A, b = first.A, first.b
            else:  # several tasks, weights or inequality rows: as a level (the checks, the messages)
                level = _level(tasks, point, rows=rows)
                if level.p:
                    raise InputError(
                        f"level {level.name!r} has {level.p} inequality rows; method 'nsb' takes equality rows "
                        "only: use method='hqp'"
                    )
                A, b = weighted_equality_rows(level)
            if A.shape[0]:
                step = steps.get(id(A))
                if step is not None and step[0] is A and step[1] is b and _same(step[2], u):
                    u = step[3]  # composed for an activation above: the same rows on the same input
                elif u is None:  # the lowest level: its own velocity, Eq. (5)
                    u = pinv_solve(A, b, damping=damping, rcond=rcond)
                else:
                    u = pinv_step(A, b, u, damping=damping, rcond=rcond)
        n = point.jacobian.shape[1]
        if u is None:
            u = np.zeros(n)
        elif not math.isfinite(sum(u.tolist())):  # a NaN or an infinity in a row reaches u (an overflow: re-checked)
            self.levels(point)  # raises the message naming the level with NaN or inf
            raise not_finite("nsb", "numpy")  # finite rows whose products overflowed
        levels = LazyLevels(lambda: [_level(tasks, point, rows=rows, check=False) for _, tasks, rows in active])
        bounds = self._bounds_for(n)
        scale = 1.0
        if bounds is not None:
            groups = input_groups(point)
            if groups is None:  # one robot: the paper's one scale (the hot path of a single robot's step)
                scale = solver.saturation_scale(u, bounds.lb, bounds.ub)
                u = u if scale == 1.0 else u * scale
            else:  # each block of robots no row ties to another scaled alone
                rows = [r.A for _, _, level in active for r in level]
                u, scale = solver.saturated(u, bounds.lb, bounds.ub, rows, groups)
        return Solution._closed_form(u, "nsb", levels, [True] * len(active), time.perf_counter() - t0, scale)


def input_groups(point: Any) -> Array | None:
    """Each input's robot (a team's: the robot whose rows of :math:`J_p` move it), ``None`` for one robot."""
    if type(point) is PointState:
        return None
    positions = getattr(point, "positions", None)
    if positions is None or positions.shape[0] < 2:
        return None
    blocks = robot_blocks(point) if isinstance(point, TeamState) else None
    if blocks is not None:  # each robot's point moves with its own inputs: robot i owns its w inputs
        N, _, w = blocks.shape
        groups = np.repeat(np.arange(N), w)
        still = ~(blocks != 0).any(axis=1).reshape(-1)
    else:
        J = point.jacobian
        moved = np.abs(J) > 0
        owner = np.repeat(np.arange(positions.shape[0]), 2)
        first = np.argmax(moved, axis=0)  # each input's first row that it moves
        groups = owner[first]
        still = ~moved.any(axis=0)  # an input that moves no point: a robot of its own (nothing couples it)
    if still.any():
        groups = groups.copy()
        groups[still] = positions.shape[0] + np.arange(int(still.sum()))
    return groups


def _bound_vector(value: ArrayLike | None, what: str) -> Array | None:
    """``value`` as a float array (``None`` stays ``None``); an :class:`InputError` naming ``what`` if not numeric."""
    if value is None:
        return None
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"controller: {what} must be a numeric vector, got {type(value).__name__}") from None


def _input_size(lb: Array | None, ub: Array | None) -> int | None:
    """The number of inputs the bounds give; ``None`` for none, or a scalar's (the same bound on every input)."""
    sizes = [b.size for b in (lb, ub) if b is not None and b.size > 1]
    return sizes[0] if sizes else None


def _same(a: Array | None, b: Array | None) -> bool:
    """Both absent (``None``), or the same array, or arrays of equal entries."""
    if a is None or b is None:
        return a is b
    return a is b or bool(np.array_equal(a, b))


def _rows_read_below(active: list[tuple[int, Sequence[Task], list[Rows]]]) -> tuple[bytes, ...]:
    """The rows of the tasks that read the motion below, as bytes (the same rows give the same bytes)."""
    return tuple(_bytes(r.A) + _bytes(r.G) for _, tasks, rows in active for t, r in zip(tasks, rows) if t.reads_below)


def _bytes(M: Any) -> bytes:
    """A matrix's entries as bytes; a CSR matrix's arrays (a large team's pair rows)."""
    if sparse.issparse(M):
        return M.indptr.tobytes() + M.indices.tobytes() + M.data.tobytes()
    return M.tobytes()


_SCALARS = (int, float)


def _idle(n: int, solver: HierarchySolver) -> Solution:
    """The solution when no task is in: stand still."""
    return Solution._closed_form(np.zeros(n), solver.method, (), [], 0.0, solver="none", status=Status.NO_TASK)


def solve_tasks(point: PointState, stack: Sequence[Sequence[Task] | Task], **options: Any) -> Solution:
    """One step of a :class:`Controller` made for it: tasks and limits in, ``solution.u`` out.

    ``options`` are the controller's (``method``, ``solver``, ``limits``, ``lb``, ``ub``, ...).

    Example::

        obstacle = ObstacleAvoidance(center=(0.20, -0.05), safe_distance=0.08, gain=10.0)
        goal = MoveToGoal(goal=(0.40, -0.03))
        u = hqp.solve_tasks(point, [obstacle, goal], method="nsb").u

    In a control loop make one :class:`Controller` instead: it keeps the back-end's
    workspace and the activations' hysteresis.
    """
    return Controller(stack, **options).solve(point)
