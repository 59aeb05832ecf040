r"""The differential drive: a unicycle whose inputs are its wheel speeds.

Wheel speeds :math:`(\omega_R, \omega_L)` [rad/s], wheel radius :math:`r` [m] and
wheelbase :math:`b` [m] (distance between the wheels) give

.. math::

    v = \frac{r}{2}(\omega_R + \omega_L), \qquad \omega = \frac{r}{b}(\omega_R - \omega_L),
    \qquad
    \begin{bmatrix}\omega_R\\ \omega_L\end{bmatrix}
    = \frac1r\begin{bmatrix}1 & b/2\\ 1 & -b/2\end{bmatrix}
      \begin{bmatrix}v\\ \omega\end{bmatrix}.

What reaches the wheels, in order: the commanded speeds are **quantised** to the
encoder's step (rounded to the nearest multiple), **saturated** at the wheel limit,
then followed by the motor, either at once or through a **first-order lag**
:math:`\tau\dot\omega_w = \omega_{w,\mathrm{cmd}} - \omega_w`. Without lag the pose
is integrated exactly (an arc); with lag the wheel speeds decay exponentially
within the step, and the pose is integrated over ``substeps`` exact arcs at the
exact mean wheel speed of each sub-interval.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .unicycle import arc_step

Array = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class DifferentialDrive:
    """Two driven wheels on one axle.

    Args:
        wheel_radius: r [m].
        wheelbase: b, distance between the wheel contact points [m].
        wheel_speed_max: limit on each ``|omega_w|`` [rad/s], ``None`` for none.
        quantization: step of the commanded wheel speed [rad/s], ``None`` for none.
        motor_time_constant: tau of the first-order motor lag [s], ``None`` for none.
        substeps: sub-intervals of the pose integration when there is a lag.

    ``step(state, u, dt)`` takes ``state = (x, y, theta)``, or, with a motor lag,
    ``(x, y, theta, omega_R, omega_L)`` (the wheels' actual speeds), and returns a
    state of the same length.

    """

    wheel_radius: float
    wheelbase: float
    wheel_speed_max: float | None = None
    quantization: float | None = None
    motor_time_constant: float | None = None
    substeps: int = 8

    def __post_init__(self) -> None:
        for name in ("wheel_radius", "wheelbase"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"DifferentialDrive: {name} must be a positive length [m], got {value!r}")
        for name in ("wheel_speed_max", "quantization", "motor_time_constant"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value > 0):
                raise ValueError(f"DifferentialDrive: {name} must be a positive number [SI] or None, got {value!r}")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ValueError(f"DifferentialDrive: substeps must be an integer >= 1, got {self.substeps!r}")

    # -- kinematics ---------------------------------------------------------------
    @property
    def wheel_matrix(self) -> Array:
        """``T`` with ``(v, omega) = T (omega_R, omega_L)``."""
        r, b = self.wheel_radius, self.wheelbase
        return np.array([[r / 2, r / 2], [r / b, -r / b]])

    # Each takes a pair (the simulator's case, several times a step: scalar math) or a
    # (2, k) array of k pairs (numpy).
    def to_unicycle(self, wheels: ArrayLike) -> Array:
        """``(v, omega)`` [m/s, rad/s] of wheel speeds ``(omega_R, omega_L)`` [rad/s]."""
        r, b = self.wheel_radius, self.wheelbase
        if np.ndim(wheels) != 1:
            right, left = np.asarray(wheels, dtype=np.float64)
            return np.array([0.5 * r * (right + left), r * (right - left) / b])
        right, left = float(wheels[0]), float(wheels[1])
        return np.array([0.5 * r * (right + left), r * (right - left) / b])

    def to_wheels(self, u: ArrayLike) -> Array:
        """``(omega_R, omega_L)`` [rad/s] that give ``(v, omega)``."""
        r, half = self.wheel_radius, self.wheelbase / 2
        if np.ndim(u) != 1:
            v, omega = np.asarray(u, dtype=np.float64)
            return np.array([(v + half * omega) / r, (v - half * omega) / r])
        v, omega = float(u[0]), float(u[1])
        return np.array([(v + half * omega) / r, (v - half * omega) / r])

    # -- what reaches the wheels --------------------------------------------------
    def applied(self, wheels: ArrayLike) -> Array:
        """Commanded wheel speeds after quantisation then saturation [rad/s] (ties round to even)."""
        q, top = self.quantization, self.wheel_speed_max
        if np.ndim(wheels) != 1:
            w = np.asarray(wheels, dtype=np.float64)
            if q is not None:
                w = q * np.round(w / q)
            return w if top is None else np.clip(w, -top, top)
        right, left = float(wheels[0]), float(wheels[1])
        if q is not None:  # round() rounds half to even, as numpy does
            right, left = q * round(right / q), q * round(left / q)
        if top is not None:
            right, left = max(-top, min(top, right)), max(-top, min(top, left))
        return np.array([right, left])

    def step(self, state: ArrayLike, u: ArrayLike, dt: float) -> Array:
        """Next state after ``dt`` [s] with commanded wheel speeds ``u = (omega_R, omega_L)`` [rad/s]."""
        s = np.asarray(state, dtype=np.float64)
        cmd = self.applied(u)
        tau = self.motor_time_constant
        if tau is None:
            v, omega = self.to_unicycle(cmd)
            pose = arc_step(s, v, omega, dt)
            return pose if s.shape[0] == 3 else np.concatenate((pose, cmd))
        if s.shape[0] != 5:
            raise ValueError("DifferentialDrive with a motor lag needs state (x, y, theta, omega_R, omega_L)")
        pose, w = s[:3], s[3:]
        h = dt / self.substeps
        decay = np.exp(-h / tau)
        for _ in range(self.substeps):
            # exact mean of w(t) = cmd + (w0 - cmd) e^{-t/tau} over [0, h]
            mean = cmd + (w - cmd) * (tau / h) * (1.0 - decay)
            v, omega = self.to_unicycle(mean)
            pose = arc_step(pose, v, omega, h)
            w = cmd + (w - cmd) * decay
        return np.concatenate((pose, w))
