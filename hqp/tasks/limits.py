r"""Actuator limits as hard rows of the hierarchy (never traded against a task).

Box limits on ``u`` are ``lb``/``ub`` (a control point's ``bounds()``). The wheel
speeds of a differential drive driven through ``u = (v, ω)`` are rows:
:math:`\omega_{R,L} = (v \pm \tfrac b2\omega)/r`, so :math:`|\omega_{R,L}| \le \bar\omega` is

.. math::

    \frac1r\begin{bmatrix} 1 & b/2\\ -1 & -b/2\\ 1 & -b/2\\ -1 & b/2 \end{bmatrix}
    \begin{bmatrix} v\\ \omega\end{bmatrix} \le \bar\omega\,\mathbf 1 .
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def wheel_speed_rows(*, wheel_radius: float, wheelbase: float, wheel_speed_max: float) -> tuple[Array, Array]:
    """``(G, h)`` bounding both wheel speeds [rad/s] for ``u = (v, omega)`` [m/s, rad/s]."""
    half = wheelbase / 2
    G = np.array([[1.0, half], [-1.0, -half], [1.0, -half], [-1.0, half]]) / wheel_radius
    return G, np.full(4, float(wheel_speed_max))


def speed_polygon_rows(v_max: float, sides: int = 16) -> tuple[Array, Array]:
    """``(G, h)`` of the regular polygon inscribed in the circle ``|u| <= v_max`` [m/s], for ``u`` in R²."""
    angles = np.arange(sides) * (2 * np.pi / sides)
    return np.column_stack((np.cos(angles), np.sin(angles))), np.full(sides, v_max * np.cos(np.pi / sides))
