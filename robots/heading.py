r"""The heading controller that turns a desired point velocity into unicycle inputs.

The paper's low level ("derived from the controller reported in [16]") is not
given; this is ours, a standard choice. For a desired velocity :math:`v_d` of the
axle midpoint and a heading :math:`\theta`, with :math:`e = \operatorname{wrap}(\angle v_d - \theta)`,

.. math::

    v = \|v_d\| \max(\cos e, 0), \qquad \omega = k_\theta\, e ,

then each input is saturated (``v_max``, ``omega_max``). The robot drives along
the projection of :math:`v_d` on its heading and turns toward it; it does not
drive backwards (``max(cos e, 0)``), so with :math:`|e| \ge \pi/2` it turns on
the spot. Below ``v_dead`` [m/s] the command is zero, so the robot does not spin
on the goal chasing a vanishing :math:`v_d`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class HeadingController:
    r"""``(v, omega)`` from a desired velocity ``v_d`` [m/s] and the heading [rad].

    Args:
        gain: :math:`k_\theta` [1/s].
        v_max: linear saturation [m/s] (``None``: none).
        omega_max: angular saturation [rad/s] (``None``: none).
        v_dead: desired speeds below this give a zero command [m/s].

    """

    gain: float = 5.0
    v_max: float | None = None
    omega_max: float | None = None
    v_dead: float = 1e-6

    def command(self, theta: float, v_d: ArrayLike) -> Array:
        # scalar math: two numbers in, two out, every control step
        x, y = v_d.tolist() if isinstance(v_d, np.ndarray) else (float(v_d[0]), float(v_d[1]))
        speed = math.hypot(x, y)
        if speed < self.v_dead:
            return np.zeros(2)
        e = (math.atan2(y, x) - float(theta) + math.pi) % (2.0 * math.pi) - math.pi
        c = math.cos(e)
        v = speed * (0.0 if c < 0.0 else c)  # max(cos e, 0) as max() gives it
        omega = self.gain * e
        top, turn = self.v_max, self.omega_max
        if top is not None and v > top:
            v = top
        if turn is not None:
            omega = omega if omega < turn else turn  # max(-turn, min(turn, omega)), NaN to the limit as min() does
            omega = omega if omega > -turn else -turn
        return np.array([v, omega])
