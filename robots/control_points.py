r"""Control points: what the decision variable ``u`` of the hierarchy is, for each robot.

A control point gives the position :math:`p(q)` [m] of the point the tasks act on,
its Jacobian :math:`J_p(q)` with :math:`\dot p = J_p(q)\,u`, the heading Jacobian
:math:`J_\theta` with :math:`\dot\theta = J_\theta u` (for heading tasks), the input
limits as bounds and rows, and the robot input that realises ``u``.

* :class:`HolonomicPoint` — the paper's set-up: ``u = v_d`` [m/s], the desired
  velocity of the axle midpoint, :math:`J_p = I`. The unicycle cannot follow it
  sideways; a :class:`~robots.heading.HeadingController` turns it into
  :math:`(v, \omega)`, with saturation, after the hierarchy has spoken.
* :class:`OffsetPoint` — the point :math:`p = (x + \ell\cos\theta, y + \ell\sin\theta)`
  a distance :math:`\ell` ahead of the axle, ``u = (v, ω)``:

  .. math::

      J_p = \begin{bmatrix}\cos\theta & -\ell\sin\theta\\ \sin\theta & \ell\cos\theta\end{bmatrix},
      \qquad \det J_p = \ell ,

  invertible for :math:`\ell \ne 0`, so a task on :math:`p` is met exactly and the
  speed limits are bounds of the same QP (no clip after the priorities).
* :class:`BodyVelocityPoint` — the same point, ``u = (v, ℓω)``: the point's velocity
  in the robot's frame (along the heading, across it) [m/s]. Then
  :math:`J_p = [h\;\, h_\perp]` is a rotation, so :math:`\|u\|` is the point's speed
  and a minimum-norm or projected ``u`` (Eq. 6) is the plane's. In ``(v, ω)`` a turn
  costs :math:`\ell` times less than its effect on the point: projected on an
  obstacle row's null space, a goal head-on becomes almost a pure turn.
* :class:`OmniPoint` — an omnidirectional robot's centre, ``u = (f, l)`` [m/s], its
  velocity along the heading and across it (IR-SIM's ``omni`` command): :math:`J_p` is
  the rotation by :math:`\theta`, the heading is not driven (IR-SIM's ``omni_angular``
  takes a third command, ω = 0).
* :class:`WheelSpeeds` — the same offset point, ``u = (ω_R, ω_L)`` [rad/s] of a
  :class:`~robots.differential_drive.DifferentialDrive`: :math:`J_p T` with
  :math:`T` the wheel matrix; the wheel-speed limits are the bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .differential_drive import DifferentialDrive
from .heading import HeadingController

Array = NDArray[np.float64]


def _constant(values: list) -> Array:
    out = np.array(values, dtype=np.float64)
    out.setflags(write=False)  # shared between steps: nobody may change it
    return out


_FLOAT64 = np.dtype(np.float64)
_IDENTITY = _constant([[1.0, 0.0], [0.0, 1.0]])
_ZERO = _constant([0.0, 0.0])
_TURN = _constant([0.0, 1.0])


def _limit(value: float | None) -> float:
    return np.inf if value is None else float(value)


@dataclass(frozen=True, kw_only=True)
class HolonomicPoint:
    """``u = v_d`` [m/s]: the velocity asked of the axle midpoint (the paper's choice).

    Args:
        controller: turns ``v_d`` into ``(v, omega)`` for the unicycle.
        speed_max: bound on each component of ``v_d`` [m/s] in the hierarchy, ``None``
            for none (the paper saturates after the composition instead).

    """

    controller: HeadingController
    speed_max: float | None = None
    n: int = 2

    def position(self, state: ArrayLike) -> Array:
        if type(state) is np.ndarray and state.dtype is _FLOAT64:
            return state[:2].copy()  # a third cheaper than np.array of the slice
        return np.array(state[:2], dtype=np.float64)

    def jacobian(self, state: ArrayLike) -> Array:
        return _IDENTITY  # read-only, shared: the same every step

    def team(self, states: Array) -> tuple[Array, Array, Array]:
        """Every robot's point (N, 2) [m], Jacobian (N, 2, 2) and heading Jacobian (N, 2) at once, from (N, 3)."""
        N = states.shape[0]
        J = np.zeros((N, 2, 2))
        J[:, 0, 0] = J[:, 1, 1] = 1.0  # each robot's I (np.broadcast_to's copy cost more, every step)
        return self.positions(states), J, np.zeros((N, 2))

    def positions(self, states: Array) -> Array:
        """Every robot's point (N, 2) [m] from the poses (N, 3): :meth:`team`'s first part, without the Jacobians."""
        return states[:, :2].copy()

    def heading_jacobian(self, state: ArrayLike) -> Array:
        """The heading does not depend on ``v_d`` at this level: zero."""
        return _ZERO

    def bounds(self) -> tuple[Array, Array]:
        s = _limit(self.speed_max)
        return np.full(2, -s), np.full(2, s)

    def command(self, state: ArrayLike, u: ArrayLike) -> Array:
        """``(v, omega)`` for the unicycle, from the heading controller."""
        return self.controller.command(float(state[2]), u)


@dataclass(frozen=True, kw_only=True)
class OffsetPoint:
    r"""``u = (v, omega)``; the controlled point is ``offset`` [m] ahead of the axle.

    Args:
        offset: :math:`\ell` [m]; ``0`` is allowed but makes :math:`J_p` singular (the
            axle midpoint cannot move sideways): tasks then get a rank-1 Jacobian.
        v_max, omega_max: input limits [m/s], [rad/s] as bounds of the hierarchy.

    """

    offset: float
    v_max: float | None = None
    omega_max: float | None = None
    n: int = 2

    def position(self, state: ArrayLike) -> Array:
        x, y, theta = float(state[0]), float(state[1]), float(state[2])
        return np.array([x + self.offset * math.cos(theta), y + self.offset * math.sin(theta)])

    def jacobian(self, state: ArrayLike) -> Array:
        theta = float(state[2])
        c, s, ell = math.cos(theta), math.sin(theta), self.offset
        return np.array([[c, -ell * s], [s, ell * c]])

    def team(self, states: Array) -> tuple[Array, Array, Array]:
        """Every robot's point (N, 2) [m], Jacobian (N, 2, 2) and heading Jacobian (N, 2) at once, from (N, 3).

        The same numbers as :meth:`position`, :meth:`jacobian` and :meth:`heading_jacobian`
        robot by robot (numpy's cosine and sine against ``math``'s: the same where numpy calls
        the C library's).
        """
        theta = states[:, 2]
        c, s, ell = np.cos(theta), np.sin(theta), self.offset
        P = self._points(states, c, s)
        J = np.empty((states.shape[0], 2, 2))
        J[:, 0, 0], J[:, 0, 1], J[:, 1, 0], J[:, 1, 1] = c, -ell * s, s, ell * c
        turn = np.zeros((states.shape[0], 2))
        turn[:, 1] = 1.0  # each robot's (0, 1): omega turns the heading
        return P, J, turn

    def positions(self, states: Array) -> Array:
        """Every robot's point (N, 2) [m] from the poses (N, 3): :meth:`team`'s first part, without the Jacobians."""
        theta = states[:, 2]
        return self._points(states, np.cos(theta), np.sin(theta))

    def _points(self, states: Array, c: Array, s: Array) -> Array:
        P = np.empty((states.shape[0], 2))
        P[:, 0] = states[:, 0] + self.offset * c
        P[:, 1] = states[:, 1] + self.offset * s
        return P

    def heading_jacobian(self, state: ArrayLike) -> Array:
        return _TURN

    def bounds(self) -> tuple[Array, Array]:
        hi = np.array([_limit(self.v_max), _limit(self.omega_max)])
        return -hi, hi

    def command(self, state: ArrayLike, u: ArrayLike) -> Array:
        return np.asarray(u, dtype=np.float64)


@dataclass(frozen=True, kw_only=True)
class BodyVelocityPoint:
    r"""``u = (v, \ell\omega)`` [m/s]: the point ``offset`` [m] ahead, its velocity in the robot's frame.

    :math:`J_p = egin{bmatrix}\cos	heta & -\sin	heta\ \sin	heta & \cos	heta\end{bmatrix}`
    (module docstring); the command is :math:`(v, \omega) = (u_1, u_2/\ell)`.

    Args:
        offset: :math:`\ell > 0` [m].
        v_max, omega_max: input limits [m/s], [rad/s]; the bounds are ``v_max`` and
            :math:`\ell\,` ``omega_max``.

    """

    offset: float
    v_max: float | None = None
    omega_max: float | None = None
    n: int = 2

    def __post_init__(self) -> None:
        if not self.offset > 0:
            raise ValueError(f"BodyVelocityPoint: offset must be > 0 [m], got {self.offset!r}")

    def position(self, state: ArrayLike) -> Array:
        x, y, theta = float(state[0]), float(state[1]), float(state[2])
        return np.array([x + self.offset * math.cos(theta), y + self.offset * math.sin(theta)])

    def jacobian(self, state: ArrayLike) -> Array:
        theta = float(state[2])
        c, s = math.cos(theta), math.sin(theta)
        return np.array([[c, -s], [s, c]])

    def heading_jacobian(self, state: ArrayLike) -> Array:
        return np.array([0.0, 1.0 / self.offset])

    def bounds(self) -> tuple[Array, Array]:
        hi = np.array([_limit(self.v_max), self.offset * _limit(self.omega_max)])
        return -hi, hi

    def command(self, state: ArrayLike, u: ArrayLike) -> Array:
        """``(v, omega)`` [m/s, rad/s]."""
        return np.array([float(u[0]), float(u[1]) / self.offset])


@dataclass(frozen=True, kw_only=True)
class OmniPoint:
    r"""``u = (f, l)`` [m/s]: an omnidirectional robot's centre, its velocity in the robot's frame.

    :math:`J_p = \begin{bmatrix}\cos\theta & -\sin\theta\\ \sin\theta & \cos\theta\end{bmatrix}`;
    the command is ``(f, l)``, or ``(f, l, 0)`` with ``angular`` (a robot that also takes
    ω, which the point does not use).

    Args:
        forward_max, lateral_max: input limits [m/s] as bounds of the hierarchy.
        angular: whether the command carries a third component, ω = 0 [rad/s].

    """

    forward_max: float | None = None
    lateral_max: float | None = None
    angular: bool = False
    n: int = 2

    def position(self, state: ArrayLike) -> Array:
        return np.array([float(state[0]), float(state[1])])

    def jacobian(self, state: ArrayLike) -> Array:
        theta = float(state[2])
        c, s = math.cos(theta), math.sin(theta)
        return np.array([[c, -s], [s, c]])

    def heading_jacobian(self, state: ArrayLike) -> Array:
        """The heading is not driven: zero."""
        return _ZERO

    def bounds(self) -> tuple[Array, Array]:
        hi = np.array([_limit(self.forward_max), _limit(self.lateral_max)])
        return -hi, hi

    def command(self, state: ArrayLike, u: ArrayLike) -> Array:
        """``(f, l)`` [m/s], or ``(f, l, 0)`` with ``angular``."""
        f, lateral = float(u[0]), float(u[1])
        return np.array([f, lateral, 0.0]) if self.angular else np.array([f, lateral])


@dataclass(frozen=True, kw_only=True)
class WheelSpeeds:
    """``u = (omega_R, omega_L)`` [rad/s] of ``drive``; the controlled point is ``offset`` [m] ahead.

    The wheel-speed limit of the drive is the bound; quantisation and lag stay in
    the drive (they are what the wheels do to the command, not constraints on it).
    """

    drive: DifferentialDrive
    offset: float
    n: int = 2

    def __post_init__(self) -> None:
        # the point's geometry is the offset point's; built once, not at every control step
        object.__setattr__(self, "_point", OffsetPoint(offset=self.offset))
        object.__setattr__(self, "_wheels", self.drive.wheel_matrix)

    def position(self, state: ArrayLike) -> Array:
        return self._point.position(state)

    def jacobian(self, state: ArrayLike) -> Array:
        return self._point.jacobian(state) @ self._wheels

    def heading_jacobian(self, state: ArrayLike) -> Array:
        return self._wheels[1].copy()

    def bounds(self) -> tuple[Array, Array]:
        s = _limit(self.drive.wheel_speed_max)
        return np.full(2, -s), np.full(2, s)

    def command(self, state: ArrayLike, u: ArrayLike) -> Array:
        return np.asarray(u, dtype=np.float64)


def shared_point(control_points: list) -> object | None:
    """The control point every robot of a team has (one kind, equal parameters), when it has ``team``; else ``None``.

    Such a team's points and Jacobians are computed at once (``team(states)``, the points alone
    ``positions(states)``): the controller's and the kinematic world's per-robot loops are then one numpy pass.
    """
    first = control_points[0] if control_points else None
    if first is None or not hasattr(first, "team"):
        return None
    return first if all(type(cp) is type(first) and cp == first for cp in control_points) else None
