r"""Tasks: a task variable on the controlled point, turned into rows of a level (paper, Eq. 5).

A task is a function :math:`\sigma(s)` of the controlled point's pose
:math:`s = (x_p, y_p, \theta)`. Evaluated at a :class:`PointState` it gives
:math:`\sigma`, its Jacobian :math:`J_\sigma = \partial\sigma/\partial s` (2 columns
when it depends on the position only), the desired :math:`\sigma_d` and
:math:`\dot\sigma_d`. Through the control point, :math:`\dot s = J_s u`, so the task
asks

.. math::

    J_\sigma J_s\, u = \dot\sigma_d + \Lambda\, \tilde\sigma, \qquad \tilde\sigma = \sigma_d - \sigma ,

which is one block of equality rows. A **set-based** task asks
:math:`\sigma_{\min} \le \sigma \le \sigma_{\max}` instead, as inequality rows that
drive :math:`\sigma` back at rate :math:`\Lambda` and bind only near a bound:

.. math::

    -J_\sigma J_s u \le \Lambda(\sigma - \sigma_{\min}), \qquad J_\sigma J_s u \le \Lambda(\sigma_{\max} - \sigma).

Every task carries what the rows need: its gain :math:`\Lambda`, its ``weight``
against the other tasks of its level, and an optional :class:`~hqp.tasks.activation.Activation`
that says when it is in its stack (the obstacle task's detection distance). Both
kinds give their rows through the same :meth:`Task.rows`, so a stack is a plain
list of tasks per level.

Tasks know nothing of robots: a :class:`PointState` carries what a control point
provides (position, heading and their Jacobians with respect to ``u``).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Generic, NamedTuple, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import sparse

from ..errors import InputError
from ..level import Level
from ..linalg import pinv_solve
from .activation import Activation

Array = NDArray[np.float64]
_FLOAT64 = np.dtype(np.float64)


class PointState(NamedTuple):
    r"""The controlled point at one instant (a named tuple: one is made every control step).

    Its fields:

    - ``position``: :math:`p` [m], shape ``(2,)``;
    - ``jacobian``: :math:`J_p` with :math:`\dot p = J_p u`, shape ``(2, n)``;
    - ``heading``: :math:`\theta` [rad];
    - ``heading_jacobian``: :math:`J_\theta` with :math:`\dot\theta = J_\theta u`, shape ``(n,)``.

    """

    position: Array
    jacobian: Array
    heading: float = 0.0
    heading_jacobian: Array | None = None

    @classmethod
    def of(cls, control_point: Any, state: ArrayLike) -> PointState:
        """From any control point with ``position``, ``jacobian``, ``heading_jacobian`` methods."""
        # `is`: a tenth of a microsecond cheaper than ==; another float64 descriptor takes asarray (no copy)
        s = state if type(state) is np.ndarray and state.dtype is _FLOAT64 else np.asarray(state, np.float64)
        return cls(
            control_point.position(s),
            control_point.jacobian(s),
            float(s[2]) if len(s) > 2 else 0.0,
            control_point.heading_jacobian(s),
        )

    @property
    def n(self) -> int:
        return self.jacobian.shape[1]

    def pose_jacobian(self, columns: int) -> Array:
        """:math:`J_s`: the position rows, plus the heading row when ``columns == 3``."""
        if columns == 2:
            return self.jacobian
        hj = self.heading_jacobian if self.heading_jacobian is not None else np.zeros(self.n)
        return np.vstack((self.jacobian, hj))


@dataclass(frozen=True)
class TaskValue:
    r"""A task evaluated at a point: :math:`\sigma`, :math:`J_\sigma`, :math:`\sigma_d`, :math:`\dot\sigma_d`.

    ``jacobian`` has 2 columns (position) or 3 (position and heading). ``error``,
    when given, replaces :math:`\sigma_d - \sigma` (e.g. an angle wrapped to
    :math:`[-\pi, \pi)`).
    """

    sigma: ArrayLike
    jacobian: ArrayLike
    sigma_d: ArrayLike | None = None
    sigma_d_dot: ArrayLike | None = None
    error: ArrayLike | None = None

    def arrays(self, columns: int | None = None) -> tuple[Array, Array, Array, Array]:
        """``(sigma, J, error, sigma_d_dot)`` as float arrays of matching shapes.

        ``J`` has 2 or 3 columns, or ``columns`` when given (a team's ``2N``).
        """
        sigma = np.atleast_1d(np.asarray(self.sigma, dtype=np.float64))
        J = np.atleast_2d(np.asarray(self.jacobian, dtype=np.float64))
        m = sigma.shape[0]
        if J.shape[0] != m or (J.shape[1] not in (2, 3) if columns is None else J.shape[1] != columns):
            expected = "(m, 2) or (m, 3)" if columns is None else f"(m, {columns})"
            raise InputError(f"task value: jacobian has shape {J.shape}, expected {expected} with m = {m}")
        if self.error is not None:
            err = np.atleast_1d(np.asarray(self.error, dtype=np.float64))
        elif self.sigma_d is not None:
            err = np.atleast_1d(np.asarray(self.sigma_d, dtype=np.float64)) - sigma
        else:
            err = np.zeros(m)
        dot = np.zeros(m) if self.sigma_d_dot is None else np.atleast_1d(np.asarray(self.sigma_d_dot, float))
        if err.shape != (m,) or dot.shape != (m,):
            raise InputError(f"task value: sigma has {m} entries but sigma_d / sigma_d_dot do not match")
        return sigma, J, err, dot


class Rows(NamedTuple):
    """A task's rows in ``u``: equality rows ``A u = b`` and inequality rows ``G u <= h``.

    A task fills one pair (an equality task ``A, b``, a set-based one ``G, h``); the
    other has zero rows.
    """

    A: Array
    b: Array
    G: Array
    h: Array

    @property
    def count(self) -> int:
        return self.A.shape[0] + self.G.shape[0]


class PlanePoints:
    """Mixin for tasks whose fields named in ``plane_points`` are points of the plane [m].

    Every assignment — at construction and later, e.g. a goal moved each step — is
    checked (two numbers) and kept as a read-only float array (a copy: move a point by
    assigning it, not in place), and as Python floats in ``_xy[name]`` for the rows'
    scalar arithmetic.
    """

    plane_points: ClassVar[tuple[str, ...]] = ()

    def __setattr__(self, name: str, value: Any) -> None:
        if name in self.plane_points:
            p = np.array(value, dtype=np.float64)  # a copy, read-only: the floats below must stay its values
            if p.shape != (2,):
                raise InputError(f"task {type(self).__name__}: {name} must be 2 numbers [m], got shape {p.shape}")
            xy = self.__dict__.get("_xy")
            if xy is None:
                xy = self.__dict__["_xy"] = {}
            xy[name] = (float(p[0]), float(p[1]))
            p.setflags(write=False)
            value = p
        object.__setattr__(self, name, value)


def checked_number(task: Task, what: str, value: Any, *, positive: bool, per_row: bool = False) -> Any:
    """``value`` if it is a finite number > 0 (``positive``) or >= 0 (or, ``per_row``, a vector of them).

    A Python or numpy number comes back as a ``float``; a vector as a float array. Anything
    else raises :class:`~hqp.InputError` naming the task, the field, what was expected and
    what was found, as a mission file's schema does.
    """
    bound = "> 0" if positive else ">= 0"
    if isinstance(value, bool) or value is None:
        raise InputError(f"task {task.label!r}: {what}: expected a finite number {bound}, found {value!r}")
    if isinstance(value, (int, float, np.integer, np.floating)):
        number = float(value)
        if not (math.isfinite(number) and (number > 0 if positive else number >= 0)):
            raise InputError(f"task {task.label!r}: {what}: expected a finite number {bound}, found {number!r}")
        return number
    if not per_row:
        raise InputError(f"task {task.label!r}: {what}: expected a finite number {bound}, found {type(value).__name__}")
    try:
        arr = np.array(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(
            f"task {task.label!r}: {what}: expected a number {bound} or one per row, found {type(value).__name__}"
        ) from None
    ok = np.isfinite(arr) & ((arr > 0) if positive else (arr >= 0))
    if not arr.size or not ok.all():
        raise InputError(f"task {task.label!r}: {what}: expected finite numbers {bound}, found {arr.tolist()}")
    return arr


def _per_row(value: float | ArrayLike, m: int, what: str, name: str) -> Array:
    g = np.asarray(value, dtype=np.float64)
    if g.ndim == 0:
        return np.full(m, float(g))
    if g.shape == (m,):
        return g
    raise InputError(f"task {name!r}: {what} must be a number or {m} numbers, got shape {g.shape}")


#: the state a task reads: :class:`PointState` (one controlled point) or :class:`hqp.tasks.TeamState` (a team's)
S = TypeVar("S")


@dataclass
class Task(ABC, Generic[S]):
    r"""An equality task. Subclasses implement :meth:`evaluate` (σ and its Jacobian), nothing else.

    ``Task`` is generic over the state it reads, ``S``: a single point's tasks read a
    :class:`PointState` (``Task[PointState]``, the default), a team's a
    :class:`~hqp.tasks.TeamState` (:class:`~hqp.tasks.TeamTask`). A single robot is a
    team of one to the simulator, whose :class:`~hqp.tasks.EachRobot` hands each robot
    of a team its own point.

    Args:
        gain: :math:`\Lambda` [1/s], a number or one per component of σ.
        weight: the task's weight against the other tasks of its level (a number or
            one per row); ``1``: the level's tasks weigh alike.
        name: label of the task's rows.
        activation: when the task is in its stack (``None``: always). See
            :class:`~hqp.tasks.activation.Activation`.

    """

    #: ``"equality"`` (rows ``A u = b``) or ``"set"`` (rows ``G u <= h``)
    kind: ClassVar[str] = "equality"
    #: its rows depend on the input the level below asks (``rows_below(point, v_below)``,
    #: a per-row activation, e.g. a team's pairs); a :class:`~hqp.Controller` hands it over
    reads_below: ClassVar[bool] = False

    #: fields of the subclass that must be finite numbers > 0, and >= 0, checked when the task is made
    positive_fields: ClassVar[tuple[str, ...]] = ()
    non_negative_fields: ClassVar[tuple[str, ...]] = ()

    gain: float | ArrayLike = field(default=1.0, kw_only=True)
    weight: float | ArrayLike = field(default=1.0, kw_only=True)
    name: str | None = field(default=None, kw_only=True)
    activation: Activation | None = field(default=None, kw_only=True)

    def __post_init__(self) -> None:
        """What a mission file's schema checks, checked where the task is made (a subclass calls it first)."""
        if self.name is not None and not isinstance(self.name, str):
            raise InputError(f"task {type(self).__name__}: name: expected text, found {type(self.name).__name__}")
        self.gain = checked_number(self, "gain", self.gain, positive=True, per_row=True)
        self.weight = checked_number(self, "weight", self.weight, positive=False, per_row=True)
        if self.activation is not None and not isinstance(self.activation, Activation):
            raise InputError(
                f"task {self.label!r}: activation: expected an hqp.tasks.Activation or None, "
                f"found {type(self.activation).__name__}"
            )
        for name in self.positive_fields:
            setattr(self, name, checked_number(self, name, getattr(self, name), positive=True))
        for name in self.non_negative_fields:
            setattr(self, name, checked_number(self, name, getattr(self, name), positive=False))

    @abstractmethod
    def evaluate(self, point: S) -> TaskValue:
        """σ, its Jacobian with respect to the point's pose, σ_d and σ̇_d at ``point``."""

    @property
    def label(self) -> str:
        return self.name or type(self).__name__

    def rows(self, point: S) -> Rows:
        """``A = J_σ J_s``, ``b = σ̇_d + Λ (σ_d - σ)`` (Eq. 5), as :class:`Rows`."""
        sigma, J, err, dot = self.evaluate(point).arrays()
        A = J @ point.pose_jacobian(J.shape[1])
        b = dot + _per_row(self.gain, sigma.shape[0], "gain", self.label) * err
        return Rows(A, b, _no_rows(point.n), _NO_RHS)

    def signal(self, point: S) -> tuple[float, Array]:
        r"""What an :class:`~hqp.tasks.activation.Activation` reads: σ (a scalar) and :math:`J_\sigma J_s`.

        The rate of σ under an input ``v`` is ``row @ v``.
        """
        sigma, J, _, _ = self.evaluate(point).arrays()
        if sigma.shape[0] != 1:
            raise InputError(
                f"task {self.label!r}: an activation needs a scalar task variable, it has {sigma.shape[0]}"
            )
        return float(sigma[0]), J[0] @ point.pose_jacobian(J.shape[1])

    def signal_value(self, point: S) -> float:
        """σ of :meth:`signal` alone, what the distance half of an activation reads (a task may make it cheaper)."""
        return self.signal(point)[0]

    def drift(self, point: S) -> float:
        """The rate of σ at ``u = 0``: what the world alone does to it (a moving obstacle's); 0 by default.

        The approaching rule judges the rate ``row @ v_below + drift``: a robot still,
        or moving off slower than an obstacle comes at it, is closing all the same.
        """
        return 0.0

    def rows_given(self, point: S, sigma: float, row: Array) -> Rows:
        """:meth:`rows`, when :meth:`signal` was just asked at ``point`` (a task may reuse its answer)."""
        return self.rows(point)

    def row_weights(self, rows: Rows) -> Array | None:
        """The task's weight for each of its rows, ``None`` when it is 1."""
        w = self.weight
        if isinstance(w, (int, float)) and w == 1:
            return None
        return _per_row(w, rows.count, "weight", self.label)

    def fulfilled(self, point: S, tolerance: float) -> bool:
        """Whether the task asks nothing more within ``tolerance`` [its unit]: the layered scheme's rule.

        Only the avoidance tasks say so (outside their safe distance, :class:`~hqp.tasks.Avoidance`,
        a team's pairs); a behaviour that is never fulfilled keeps subsuming the levels below it.
        """
        return False

    def level(self, point: S, *, alpha: float = 1.0) -> Level:
        """The task alone, as one level of a hierarchy."""
        return _level([self], point, alpha=alpha)

    def velocity(self, point: S, *, damping: float = 0.0) -> Array:
        r"""The task's own input, Eq. (5): :math:`v_i = (J_\sigma J_s)^\dagger(\dot\sigma_d + \Lambda\tilde\sigma)`.

        Zero for a set-based task (it asks nothing while inside its set).
        """
        rows = self.rows(point)
        if not rows.A.shape[0]:
            return np.zeros(point.n)
        return pinv_solve(rows.A, rows.b, damping=damping)


@dataclass
class SetTask(Task[S]):
    r"""A set-based task :math:`\sigma_{\min} \le \sigma \le \sigma_{\max}`, as inequality rows.

    Subclasses implement :meth:`evaluate` (σ and its Jacobian; ``sigma_d`` unused)
    and set ``lower`` / ``upper`` (either may be ``None``).
    """

    kind: ClassVar[str] = "set"

    @property
    @abstractmethod
    def lower(self) -> ArrayLike | None: ...

    @property
    @abstractmethod
    def upper(self) -> ArrayLike | None: ...

    def rows(self, point: S) -> Rows:
        """``G, h`` of the module docstring, as :class:`Rows`."""
        sigma, J, _, _ = self.evaluate(point).arrays()
        Ju = J @ point.pose_jacobian(J.shape[1])
        lam = _per_row(self.gain, sigma.shape[0], "gain", self.label)
        G, h = [], []
        if self.lower is not None:
            G.append(-Ju)
            h.append(lam * (sigma - np.asarray(self.lower, dtype=np.float64)))
        if self.upper is not None:
            G.append(Ju)
            h.append(lam * (np.asarray(self.upper, dtype=np.float64) - sigma))
        no = _no_rows(point.n)
        if not G:
            return Rows(no, _NO_RHS, no, _NO_RHS)
        return Rows(no, _NO_RHS, np.vstack(G) if len(G) > 1 else G[0], np.concatenate(h) if len(h) > 1 else h[0])


_NO_RHS = np.zeros(0)
_NO_RHS.setflags(write=False)
_EMPTY: dict[int, Array] = {}


def _no_rows(n: int) -> Array:
    """A shared, read-only ``(0, n)`` array: what a task has of the other kind of row."""
    out = _EMPTY.get(n)
    if out is None:
        out = _EMPTY[n] = np.zeros((0, n))
        out.setflags(write=False)
    return out


def _level(
    tasks: Sequence[Task], point: PointState, *, alpha: float = 1.0, rows: list[Rows] | None = None, check: bool = True
) -> Level:
    """One level from its tasks' rows, side by side (equality rows first, as ``Level`` orders them)."""
    rows = rows if rows is not None else [t.rows(point) for t in tasks]
    n = point.n
    if len(rows) == 1:
        A, b, G, h = rows[0]
    else:
        A = _stacked([r.A for r in rows], n)
        b = np.concatenate([r.b for r in rows]) if A.shape[0] else _NO_RHS
        G = _stacked([r.G for r in rows], n)
        h = np.concatenate([r.h for r in rows]) if G.shape[0] else _NO_RHS
    weights = [t.row_weights(r) for t, r in zip(tasks, rows)]
    row_weights = None
    if any(w is not None for w in weights):
        ones = [np.ones(r.count) if w is None else w for w, r in zip(weights, rows)]
        # Level orders its weights equality rows first: each task's rows are of one kind
        row_weights = np.concatenate(
            [w for w, r in zip(ones, rows) if r.A.shape[0]] + [w for w, r in zip(ones, rows) if r.G.shape[0]]
        )
        if (row_weights < 0).any() or not np.isfinite(row_weights).all():
            raise InputError(f"stack: the weights of {' + '.join(t.label for t in tasks)} must be finite and >= 0")
    name = tasks[0].label if len(tasks) == 1 else " + ".join(t.label for t in tasks)
    return Level.from_arrays(A, b, G, h, alpha=alpha, row_weights=row_weights, name=name, check=check)


def _stacked(blocks: list[Any], n: int) -> Any:
    """Row blocks one above the other: an array, or a CSR matrix when a block is sparse (a large team's pairs)."""
    filled = [B for B in blocks if B.shape[0]]
    if not filled:
        return _no_rows(n)
    if not any(sparse.issparse(B) for B in filled):
        return np.concatenate(filled) if len(filled) > 1 else filled[0]
    return sparse.vstack([B if sparse.issparse(B) else sparse.csr_matrix(B) for B in filled], format="csr")


def stack(point: PointState, levels: Sequence[Sequence[Task] | Task]) -> list[Level]:
    """A hierarchy from tasks: one entry per priority level, tasks of one level side by side.

    Every task is in (activations are the :class:`~hqp.Controller`'s business).
    """
    out = []
    for k, entry in enumerate(levels):
        tasks = [entry] if isinstance(entry, Task) else list(entry)
        if not tasks:
            raise InputError(f"stack: level {k} has no task")
        for task in tasks:
            if not isinstance(task, Task):
                raise InputError(f"stack: level {k} holds {type(task).__name__}, not a task")
        out.append(_level(tasks, point))
    return out
