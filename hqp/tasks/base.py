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

Tasks know nothing of robots: a :class:`PointState` carries what a control point
provides (position, heading and their Jacobians with respect to ``u``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from ..level import Level
from ..linalg import pinv

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PointState:
    r"""The controlled point at one instant.

    Attributes:
        position: :math:`p` [m], shape ``(2,)``.
        jacobian: :math:`J_p` with :math:`\dot p = J_p u`, shape ``(2, n)``.
        heading: :math:`\theta` [rad].
        heading_jacobian: :math:`J_\theta` with :math:`\dot\theta = J_\theta u`, shape ``(n,)``.

    """

    position: Array
    jacobian: Array
    heading: float = 0.0
    heading_jacobian: Array | None = None

    @classmethod
    def of(cls, control_point: Any, state: ArrayLike) -> PointState:
        """From any control point with ``position``, ``jacobian``, ``heading_jacobian`` methods."""
        s = np.asarray(state, dtype=np.float64)
        return cls(
            position=control_point.position(s),
            jacobian=control_point.jacobian(s),
            heading=float(s[2]) if s.shape[0] > 2 else 0.0,
            heading_jacobian=control_point.heading_jacobian(s),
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

    def arrays(self) -> tuple[Array, Array, Array, Array]:
        """``(sigma, J, error, sigma_d_dot)`` as float arrays of matching shapes."""
        sigma = np.atleast_1d(np.asarray(self.sigma, dtype=np.float64))
        J = np.atleast_2d(np.asarray(self.jacobian, dtype=np.float64))
        m = sigma.shape[0]
        if J.shape[0] != m or J.shape[1] not in (2, 3):
            raise InputError(f"task value: jacobian has shape {J.shape}, expected ({m}, 2) or ({m}, 3)")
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


def _gain_matrix(gain: float | ArrayLike, m: int, name: str) -> Array:
    g = np.asarray(gain, dtype=np.float64)
    if g.ndim == 0:
        return np.full(m, float(g))
    if g.shape == (m,):
        return g
    raise InputError(f"task {name!r}: gain must be a number or {m} numbers, got shape {g.shape}")


@dataclass
class _Named(ABC):
    """What every task has: a gain and a name (keyword-only, so subclasses add fields freely)."""

    gain: float | ArrayLike = field(default=1.0, kw_only=True)
    name: str | None = field(default=None, kw_only=True)

    @abstractmethod
    def evaluate(self, point: PointState) -> TaskValue:
        """σ, its Jacobian with respect to the point's pose, σ_d and σ̇_d at ``point``."""

    @property
    def label(self) -> str:
        return self.name or type(self).__name__


@dataclass
class Task(_Named):
    r"""An equality task. Subclasses implement :meth:`evaluate` (σ and its Jacobian), nothing else.

    Args:
        gain: :math:`\Lambda` [1/s], a number or one per component of σ.
        name: label of the task's rows.

    """

    def rows(self, point: PointState) -> tuple[Array, Array]:
        """``(A, b)`` with ``A = J_σ J_s`` and ``b = σ̇_d + Λ (σ_d - σ)`` (Eq. 5)."""
        sigma, J, err, dot = self.evaluate(point).arrays()
        A = J @ point.pose_jacobian(J.shape[1])
        return A, dot + _gain_matrix(self.gain, sigma.shape[0], self.label) * err

    def level(self, point: PointState, *, weight: float = 1.0) -> Level:
        """The task alone, as one level of a hierarchy."""
        A, b = self.rows(point)
        return Level(A=A, b=b, weight=weight, name=self.label)

    def velocity(self, point: PointState, *, damping: float = 0.0) -> Array:
        r"""The task's own input, Eq. (5): :math:`v_i = (J_\sigma J_s)^\dagger(\dot\sigma_d + \Lambda\tilde\sigma)`."""
        A, b = self.rows(point)
        return pinv(A, damping=damping) @ b


@dataclass
class SetTask(_Named):
    r"""A set-based task :math:`\sigma_{\min} \le \sigma \le \sigma_{\max}`, as inequality rows.

    Subclasses implement :meth:`evaluate` (σ and its Jacobian; ``sigma_d`` unused)
    and set ``lower`` / ``upper`` (either may be ``None``).
    """

    @property
    @abstractmethod
    def lower(self) -> ArrayLike | None: ...

    @property
    @abstractmethod
    def upper(self) -> ArrayLike | None: ...

    def rows(self, point: PointState) -> tuple[Array, Array]:
        """``(G, h)`` of the module docstring."""
        sigma, J, _, _ = self.evaluate(point).arrays()
        Ju = J @ point.pose_jacobian(J.shape[1])
        lam = _gain_matrix(self.gain, sigma.shape[0], self.label)
        G, h = [], []
        if self.lower is not None:
            G.append(-Ju)
            h.append(lam * (sigma - np.asarray(self.lower, dtype=np.float64)))
        if self.upper is not None:
            G.append(Ju)
            h.append(lam * (np.asarray(self.upper, dtype=np.float64) - sigma))
        if not G:
            return np.zeros((0, point.n)), np.zeros(0)
        return np.vstack(G), np.concatenate(h)

    def level(self, point: PointState, *, weight: float = 1.0) -> Level:
        """The task alone, as one level of a hierarchy."""
        G, h = self.rows(point)
        return Level(G=G, h=h, weight=weight, name=self.label)


def stack(point: PointState, levels: Sequence[Sequence[Task | SetTask] | Task | SetTask]) -> list[Level]:
    """A hierarchy from tasks: one entry per priority level, tasks of one level side by side."""
    out = []
    for k, entry in enumerate(levels):
        tasks = [entry] if isinstance(entry, (Task, SetTask)) else list(entry)
        if not tasks:
            raise InputError(f"stack: level {k} has no task")
        A, b, G, h = [], [], [], []
        for task in tasks:
            if isinstance(task, SetTask):
                g, hh = task.rows(point)
                G.append(g)
                h.append(hh)
            elif isinstance(task, Task):
                a, bb = task.rows(point)
                A.append(a)
                b.append(bb)
            else:
                raise InputError(f"stack: level {k} holds {type(task).__name__}, not a task")
        name = " + ".join(t.label for t in tasks)
        out.append(
            Level(
                A=np.vstack(A) if A else None,
                b=np.concatenate(b) if b else None,
                G=np.vstack(G) if G else None,
                h=np.concatenate(h) if h else None,
                name=name,
            )
        )
    return out
