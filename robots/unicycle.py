r"""The unicycle: state :math:`(x, y, \theta)` [m, m, rad], input :math:`(v, \omega)` [m/s, rad/s].

.. math::

    \dot x = v\cos\theta, \qquad \dot y = v\sin\theta, \qquad \dot\theta = \omega .

With the input held over a step :math:`\Delta t` the motion is an arc, integrated
exactly: with :math:`\delta = \omega\Delta t`,

.. math::

    x^+ = x + v\Delta t\,\operatorname{sinc}(\delta/2)\cos(\theta + \delta/2),\quad
    y^+ = y + v\Delta t\,\operatorname{sinc}(\delta/2)\sin(\theta + \delta/2),\quad
    \theta^+ = \theta + \delta,

where :math:`\operatorname{sinc}(a) = \sin(a)/a` — the chord of the arc. This form
has no :math:`v/\omega` and tends smoothly to the straight line as
:math:`\omega \to 0` (no branch, no cancellation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def arc_step(state: ArrayLike, v: float, omega: float, dt: float) -> Array:
    """Exact pose after ``dt`` [s] at constant ``v`` [m/s] and ``omega`` [rad/s]."""
    # scalar math: three numbers, every step of every robot
    x, y, theta = (state.tolist() if isinstance(state, np.ndarray) else [float(c) for c in state])[:3]
    half = 0.5 * float(omega) * dt
    sinc = math.sin(half) / half if abs(half) > 1e-8 else 1.0 - half * half / 6.0  # sin(h)/h, no 0/0
    chord = float(v) * dt * sinc
    mid = theta + half
    return np.array([x + chord * math.cos(mid), y + chord * math.sin(mid), theta + 2.0 * half])


def arc_steps(states: Array, v: Array, omega: Array, dt: float) -> Array:
    """:func:`arc_step` for N robots at once: poses ``(N, 3)`` after ``dt`` [s] at ``v``, ``omega`` ``(N,)``.

    The same operations in the same order, element by element (numpy's sine and cosine are
    the C library's where numpy does not vectorise them: then the same numbers).
    """
    theta = states[:, 2]
    half = 0.5 * omega * dt
    small = np.abs(half) <= 1e-8
    safe = np.where(small, 1.0, half)  # no 0/0 where the small-angle series is taken
    sinc = np.where(small, 1.0 - half * half / 6.0, np.sin(safe) / safe)
    chord = v * dt * sinc
    mid = theta + half
    out = np.empty((states.shape[0], 3))
    out[:, 0] = states[:, 0] + chord * np.cos(mid)
    out[:, 1] = states[:, 1] + chord * np.sin(mid)
    out[:, 2] = theta + 2.0 * half
    return out


def wrap_angle(angle: float) -> float:
    """Angle in ``[-pi, pi)`` [rad]."""
    return float((angle + np.pi) % (2.0 * np.pi) - np.pi)


@dataclass(frozen=True, kw_only=True)
class Unicycle:
    r"""A unicycle with optional saturation of its inputs.

    Args:
        v_max: linear speed limit [m/s], ``None`` for none; ``|v| <= v_max``.
        omega_max: angular speed limit [rad/s], ``None`` for none.

    """

    v_max: float | None = None
    omega_max: float | None = None

    def __post_init__(self) -> None:
        for name in ("v_max", "omega_max"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value > 0):
                raise ValueError(f"Unicycle: {name} must be a positive number [SI], got {value!r}")

    def saturate(self, u: ArrayLike) -> Array:
        """``(v, omega)`` clipped to the limits, each on its own."""
        v, omega = float(u[0]), float(u[1])
        if self.v_max is not None:
            v = max(-self.v_max, min(self.v_max, v))
        if self.omega_max is not None:
            omega = max(-self.omega_max, min(self.omega_max, omega))
        return np.array([v, omega])

    def step(self, state: ArrayLike, u: ArrayLike, dt: float) -> Array:
        """Next state ``(x, y, theta)`` after ``dt`` [s] with ``u = (v, omega)`` held (saturated first)."""
        v, omega = (u.tolist() if isinstance(u, np.ndarray) else [float(c) for c in u])[:2]
        if self.v_max is not None:
            v = max(-self.v_max, min(self.v_max, v))
        if self.omega_max is not None:
            omega = max(-self.omega_max, min(self.omega_max, omega))
        return arc_step(state, v, omega, dt)
