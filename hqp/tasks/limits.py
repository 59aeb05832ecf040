r"""Actuator limits: hard rows of the hierarchy, never traded against a task.

A limit is an object whose :meth:`Limit.rows` gives ``(G, h)`` with ``G u <= h`` at a
point; a :class:`hqp.Controller` puts them under every level. Box limits on ``u`` are
bounds instead (``lb``/``ub``, a control point's ``bounds()``): back-ends handle them
natively.

The wheel speeds of a differential drive driven through ``u = (v, ω)`` are rows:
:math:`\omega_{R,L} = (v \pm \tfrac b2\omega)/r`, so :math:`|\omega_{R,L}| \le \bar\omega` is

.. math::

    \frac1r\begin{bmatrix} 1 & b/2\\ -1 & -b/2\\ 1 & -b/2\\ -1 & b/2 \end{bmatrix}
    \begin{bmatrix} v\\ \omega\end{bmatrix} \le \bar\omega\,\mathbf 1 .
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from .base import PointState

Array = NDArray[np.float64]


class Limit(ABC):
    """Hard rows ``G u <= h`` at a point."""

    @abstractmethod
    def rows(self, point: PointState) -> tuple[Array, Array]:
        """``(G, h)`` [the units of ``u``]."""


@dataclass(frozen=True)
class WheelSpeedLimit(Limit):
    """Both wheel speeds within ``wheel_speed_max`` [rad/s] for ``u = (v, omega)`` [m/s, rad/s]."""

    wheel_radius: float
    wheelbase: float
    wheel_speed_max: float
    _rows: tuple[Array, Array] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        half = self.wheelbase / 2
        G = np.array([[1.0, half], [-1.0, -half], [1.0, -half], [-1.0, half]]) / self.wheel_radius
        object.__setattr__(self, "_rows", (G, np.full(4, float(self.wheel_speed_max))))

    def rows(self, point: PointState) -> tuple[Array, Array]:
        return self._rows


@dataclass(frozen=True)
class SpeedPolygon(Limit):
    """The regular polygon of ``sides`` sides inscribed in ``|u| <= v_max`` [m/s], for ``u`` in R²."""

    v_max: float
    sides: int = 16

    @cached_property
    def _rows(self) -> tuple[Array, Array]:
        angles = np.arange(self.sides) * (2 * np.pi / self.sides)
        G = np.column_stack((np.cos(angles), np.sin(angles)))
        return G, np.full(self.sides, self.v_max * np.cos(np.pi / self.sides))

    def rows(self, point: PointState) -> tuple[Array, Array]:
        return self._rows
