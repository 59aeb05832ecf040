r"""Actuator limits: hard rows of the hierarchy, never traded against a task.

A limit is an object whose :meth:`Limit.constraint` gives a :class:`Constraint`
``(G, h)``, ``G u <= h``, at a point; a :class:`hqp.Controller` puts them under every level. Box limits on ``u`` are
bounds instead (``lb``/``ub``, a control point's ``bounds()``): back-ends handle them
natively.

The wheel speeds of a differential drive driven through ``u = (v, ω)`` are rows:
:math:`\omega_{R,L} = (v \pm \tfrac b2\omega)/r`, so :math:`|\omega_{R,L}| \le \bar\omega` is

.. math::

    \frac1r\begin{bmatrix} 1 & b/2\\ -1 & -b/2\\ 1 & -b/2\\ -1 & b/2 \end{bmatrix}
    \begin{bmatrix} v\\ \omega\end{bmatrix} \le \bar\omega\,\mathbf 1 .
"""

from __future__ import annotations

import warnings
from abc import ABC
from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from .base import PointState

Array = NDArray[np.float64]


class Constraint(NamedTuple):
    """Hard rows ``G u <= h`` [the units of ``u``] (a task's are :class:`~hqp.tasks.Rows`: ``A, b, G, h``)."""

    G: Array
    h: Array


class Limit(ABC):  # noqa: B024 (constraint() is the one to give; rows() the old name, read for a release)
    """Hard rows ``G u <= h`` at a point: a subclass gives :meth:`constraint`.

    ``rows``, the old name of :meth:`constraint`, still works for one release, with a
    deprecation warning: a subclass that gives ``rows`` is read through it.
    """

    def constraint(self, point: PointState) -> Constraint:
        """:class:`Constraint` ``(G, h)`` at ``point``."""
        if type(self).rows is Limit.rows:
            raise NotImplementedError(f"{type(self).__name__} gives no constraint(point)")
        warnings.warn(
            f"{type(self).__name__}.rows(point) is now constraint(point) -> Constraint(G, h)",
            DeprecationWarning,
            stacklevel=2,
        )
        return Constraint(*self.rows(point))

    def rows(self, point: PointState) -> Constraint:
        """Deprecated name of :meth:`constraint`."""
        warnings.warn("Limit.rows(point) is now Limit.constraint(point)", DeprecationWarning, stacklevel=2)
        return self.constraint(point)


@dataclass(frozen=True)
class WheelSpeedLimit(Limit):
    """Both wheel speeds within ``wheel_speed_max`` [rad/s] for ``u = (v, omega)`` [m/s, rad/s]."""

    wheel_radius: float
    wheelbase: float
    wheel_speed_max: float
    _rows: Constraint = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        half = self.wheelbase / 2
        G = np.array([[1.0, half], [-1.0, -half], [1.0, -half], [-1.0, half]]) / self.wheel_radius
        object.__setattr__(self, "_rows", Constraint(G, np.full(4, float(self.wheel_speed_max))))

    def constraint(self, point: PointState) -> Constraint:
        return self._rows


@dataclass(frozen=True)
class SpeedPolygon(Limit):
    """The regular polygon of ``sides`` sides inscribed in ``|u| <= v_max`` [m/s], for ``u`` in R²."""

    v_max: float
    sides: int = 16

    @cached_property
    def _rows(self) -> Constraint:
        angles = np.arange(self.sides) * (2 * np.pi / self.sides)
        G = np.column_stack((np.cos(angles), np.sin(angles)))
        return Constraint(G, np.full(self.sides, self.v_max * np.cos(np.pi / self.sides)))

    def constraint(self, point: PointState) -> Constraint:
        return self._rows
