r"""The robot models a simulator integrates, registered by name (a mission's ``robot.model``).

A model takes the control point's command (``(v, ω)`` for the holonomic, offset and
body-velocity points, wheel speeds for the wheels point), applies what the robot does to
it — saturation, the wheel-speed unit, a motor lag — and moves its state over a step. The
state is the pose ``(x, y, θ)`` [m, m, rad], plus the wheels' actual speeds [rad/s] when the
motors lag.

* ``unicycle`` — exact arcs (:func:`arc_step`) at the saturated ``(v, ω)``; with a drive
  and ``quantized``, ``(v, ω)`` is rounded to the drive's wheel-speed unit first (and
  stepped back a unit where rounding passed a saturation), the paper's Khepera II set-up.
* ``differential_drive`` — the :class:`DifferentialDrive` itself: wheel speeds quantised,
  saturated at the wheel limit, followed by the motors through a first-order lag
  (``motor_time_constant``), the pose integrated by its ``step``.

Adding a model is a class with :func:`register` (its name is then valid in ``robot.model``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .control_points import WheelSpeeds
from .differential_drive import DifferentialDrive
from .unicycle import Unicycle, arc_step

Array = NDArray[np.float64]
_FLOAT64 = np.dtype(np.float64)

#: the robot models by name, as ``robot.model`` names them
ROBOT_MODELS: dict[str, type[RobotModel]] = {}


def register(name: str) -> Callable[[type[RobotModel]], type[RobotModel]]:
    """A class decorator adding a robot model under ``name``."""

    def add(cls: type[RobotModel]) -> type[RobotModel]:
        ROBOT_MODELS[name] = cls
        return cls

    return add


class RobotModel:
    """The interface a simulator integrates (module docstring).

    Args:
        control_point: what the commands are for (a :class:`WheelSpeeds` point sends wheel speeds).
        drive: the robot's wheels (``None``: none known).
        v_max, omega_max: the saturation of ``(v, ω)`` [m/s, rad/s].
        quantized: round to the drive's wheel-speed unit.
        motor_time_constant: the wheels' first-order lag [s] (``None``: none).

    """

    def __init__(
        self,
        control_point: object,
        drive: DifferentialDrive | None,
        *,
        v_max: float,
        omega_max: float,
        quantized: bool = False,
        motor_time_constant: float | None = None,
    ) -> None:
        self.wheels_command = isinstance(control_point, WheelSpeeds)
        self.drive = drive
        self.v_max, self.omega_max = v_max, omega_max
        self.quantized = quantized
        self.motor_time_constant = motor_time_constant

    def initial(self, pose: Array) -> Array:
        """The state at the start, from the initial pose."""
        return np.array(pose, dtype=np.float64)

    def pose(self, state: Array) -> Array:
        return state[:3]

    def executed(self, state: Array, command: Array) -> Array:
        """The ``(v, ω)`` the robot executes for ``command`` at ``state`` [m/s, rad/s]."""
        raise NotImplementedError

    def step(self, state: Array, command: Array, dt: float) -> Array:
        """The state after ``dt`` [s] with ``command`` held."""
        raise NotImplementedError


@register("unicycle")
class UnicycleModel(RobotModel):
    """Exact arcs at the saturated (and, with a drive's quantisation, rounded) ``(v, ω)``."""

    def __init__(self, control_point: object, drive: DifferentialDrive | None, **limits) -> None:
        super().__init__(control_point, drive, **limits)
        self.quantized = drive is not None and self.quantized
        self._last: tuple[Array | None, Array | None] = (None, None)  # the last command and what it gave

    def executed(self, state: Array, command: Array) -> Array:
        # what a command gives does not depend on the state: the simulator asks twice for each
        # command (the trace's row, then the step), and the command arrays are never changed
        last, vw = self._last
        if command is last:
            return vw
        vw = self._executed(command)
        self._last = (command, vw)
        return vw

    def _executed(self, command: Array) -> Array:
        drive = self.drive
        if self.wheels_command:
            return drive.to_unicycle(drive.applied(command))
        v_max, w_max = self.v_max, self.omega_max
        # a float64 array (every controller's) by tolist(): cheaper than indexing it and float() on each
        f64 = type(command) is np.ndarray and command.dtype is _FLOAT64
        v, w = command.tolist() if f64 else (float(command[0]), float(command[1]))
        # clip(x) as min() and max() give it (NaN to the upper limit), as conditionals: every step of every robot
        v = v if v < v_max else v_max
        v = v if v > -v_max else -v_max
        w = w if w < w_max else w_max
        w = w if w > -w_max else -w_max
        if not self.quantized:
            return np.array([v, w])
        # the wheels' speed unit, in scalar math (every step): to wheels, round, saturate, back
        r, b, q = drive.wheel_radius, drive.wheelbase, drive.quantization
        top = drive.wheel_speed_max if drive.wheel_speed_max is not None else math.inf
        left, right = q * round((v + 0.5 * b * w) / r / q), q * round((v - 0.5 * b * w) / r / q)
        left = -top if left < -top else (top if left > top else left)
        right = -top if right < -top else (top if right > top else right)
        v, w = 0.5 * r * (left + right), r * (left - right) / b
        # rounding to the speed unit can step past a saturation: step the faster wheel back
        # one unit toward zero until (v, omega) is within the limits again
        while abs(v) > v_max * (1 + 1e-12) or abs(w) > w_max * (1 + 1e-12):
            if abs(left) >= abs(right):
                left -= math.copysign(q, left)
            else:
                right -= math.copysign(q, right)
            v, w = 0.5 * r * (left + right), r * (left - right) / b
        return np.array([v, w])

    def step(self, state: Array, command: Array, dt: float) -> Array:
        v, w = self.executed(state, command).tolist()  # unpacking the array itself ends on an IndexError, every step
        return arc_step(state, v, w, dt)


@register("differential_drive")
class DriveModel(RobotModel):
    """The drive itself: wheel quantisation, wheel limit, motor lag, its own ``step``."""

    def __init__(self, control_point: object, drive: DifferentialDrive | None, **limits) -> None:
        super().__init__(control_point, drive, **limits)
        if self.motor_time_constant is not None:
            drive = dataclasses.replace(drive, motor_time_constant=self.motor_time_constant)
        self.drive = drive
        self.unicycle = Unicycle(v_max=self.v_max, omega_max=self.omega_max)

    def initial(self, pose: Array) -> Array:
        pose = np.array(pose, dtype=np.float64)
        return pose if self.drive.motor_time_constant is None else np.concatenate((pose, np.zeros(2)))

    def wheels(self, command: Array) -> Array:
        """The commanded wheel speeds [rad/s]: the command itself, or those of the saturated ``(v, ω)``."""
        return command if self.wheels_command else self.drive.to_wheels(self.unicycle.saturate(command))

    def executed(self, state: Array, command: Array) -> Array:
        if self.drive.motor_time_constant is not None:
            return self.drive.to_unicycle(state[3:])  # what the lagging wheels do now
        return self.drive.to_unicycle(self.drive.applied(self.wheels(command)))

    def step(self, state: Array, command: Array, dt: float) -> Array:
        return self.drive.step(state, self.wheels(command), dt)


def plain_unicycles(models: list) -> tuple[float, float] | None:
    """``(v_max, omega_max)`` when every model is a :class:`UnicycleModel` that only clips ``(v, ω)``.

    No wheel-speed commands, no quantisation, every robot with the same limits: a team a
    world may step at once (:func:`robots.unicycle.arc_steps`); ``None`` otherwise.
    """
    first = models[0] if models else None
    if not isinstance(first, UnicycleModel):
        return None
    limits = (first.v_max, first.omega_max)
    for m in models:
        if type(m) is not UnicycleModel or m.wheels_command or m.quantized or (m.v_max, m.omega_max) != limits:
            return None
    return limits
