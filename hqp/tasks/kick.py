r"""Execute-kick (paper, Sect. 5.2 c): run at the ball along the ball-to-target line.

With :math:`\hat r_g` the unit vector from the ball to the target (the kick
direction), :math:`\hat r_g^\perp` it rotated by +90°, :math:`\Delta\theta` the
angle from :math:`\hat r_g` to the vehicle-to-ball direction and :math:`d_g` the
distance of the point from the ball–target line,

.. math::

    v_c = \lambda_{c,1}\, d_g\, \operatorname{sign}(\Delta\theta)\, \hat r_g^\perp
        + \lambda_{c,2}\, e^{-\Delta\theta^2/\alpha}\, \hat r_g .

The first term pulls the point onto the line (the sign picks the side: a point
left of the line sees the ball to its right, :math:`\Delta\theta < 0`, and is pushed
right), the second drives along it, fast only when aligned. The task asks
:math:`\dot p = v_c`: :math:`\sigma = p`, :math:`J_\sigma = I`, :math:`\dot\sigma_d = v_c`
and no error feedback — a 2-dimensional task with an empty null space.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .base import PointState, Task, TaskValue

Array = NDArray[np.float64]


def kick_velocity(p: Array, ball: Array, target: Array, *, gain_line: float, gain_along: float, alpha: float) -> Array:
    """:math:`v_c` of the module docstring [m/s]."""
    rg = target - ball
    rg = rg / np.hypot(rg[0], rg[1])
    perp = np.array([-rg[1], rg[0]])
    to_ball = ball - p
    dtheta = float(np.arctan2(rg[0] * to_ball[1] - rg[1] * to_ball[0], rg @ to_ball))
    d_line = abs(float(perp @ (p - ball)))
    return gain_line * d_line * np.sign(dtheta) * perp + gain_along * np.exp(-(dtheta**2) / alpha) * rg


@dataclass
class ExecuteKick(Task):
    """The paper's execute-kick task; gains as in Sect. 5.2 (λ_c1 = 3, λ_c2 = 30, α = 0.8).

    ``gain`` scales :math:`v_c` as a whole (1: the paper's task; a supervisor state can
    kick softer or harder without changing λ_c1, λ_c2).
    """

    ball: ArrayLike = (0.0, 0.0)
    target: ArrayLike = (1.0, 0.0)
    gain_line: float = 3.0
    gain_along: float = 30.0
    alpha: float = 0.8

    positive_fields = ("gain_line", "gain_along", "alpha")

    def evaluate(self, point: PointState) -> TaskValue:
        v = kick_velocity(
            point.position,
            np.asarray(self.ball, float),
            np.asarray(self.target, float),
            gain_line=self.gain_line,
            gain_along=self.gain_along,
            alpha=self.alpha,
        )
        gain = self.gain if isinstance(self.gain, (int, float)) else np.asarray(self.gain, dtype=np.float64)
        return TaskValue(sigma=point.position, jacobian=np.eye(2), sigma_d_dot=gain * v)
