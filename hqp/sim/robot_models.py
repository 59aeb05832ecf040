r"""The robot models a mission can choose (``robot.model``), registered by name.

A model is what the simulator integrates: it takes the control point's command
(``(v, ω)`` for the holonomic and offset points, wheel speeds for the wheels point),
applies what the robot does to it — saturation, the wheel-speed unit, a motor lag —
and moves its state over a step. The state is the pose ``(x, y, θ)`` [m, m, rad],
plus the wheels' actual speeds [rad/s] when the motors lag.

* ``unicycle`` — exact arcs (:func:`robots.arc_step`) at the saturated ``(v, ω)``; with a
  preset and ``quantized``, ``(v, ω)`` is rounded to the preset's wheel-speed unit
  first (and stepped back a unit where rounding passed a saturation), the paper's
  Khepera II set-up.
* ``differential_drive`` — the preset's :class:`robots.DifferentialDrive` itself: wheel
  speeds quantised (``quantized``), saturated at the wheel limit, followed by the
  motors through a first-order lag (``robot.motor_time_constant``), the pose
  integrated by its ``step``.

Adding a model is a class here with ``register`` (its name is then valid in
``robot.model``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .. import robots

if TYPE_CHECKING:  # the schema reads this module's registry: no import of it at run time
    from ..mission.schema import RobotBase, RobotSpec

Array = NDArray[np.float64]

#: the robot models by name, as ``robot.model`` names them
ROBOT_MODELS: dict[str, type[RobotModel]] = {}


def register(name: str) -> Callable[[type[RobotModel]], type[RobotModel]]:
    """A class decorator adding a robot model under ``name`` (valid then in ``robot.model``)."""

    def add(cls: type[RobotModel]) -> type[RobotModel]:
        ROBOT_MODELS[name] = cls
        return cls

    return add


class RobotModel:
    """The interface the simulator integrates (module docstring)."""

    def __init__(self, spec: RobotSpec, control_point: object, drive: robots.DifferentialDrive | None) -> None:
        self.spec = spec
        self.wheels_command = isinstance(control_point, robots.WheelSpeeds)
        self.drive = drive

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
    """Exact arcs at the saturated (and, with a preset's quantisation, rounded) ``(v, ω)``."""

    def __init__(self, spec: RobotSpec, control_point: object, drive: robots.DifferentialDrive | None) -> None:
        super().__init__(spec, control_point, drive)
        self.unicycle = robots.Unicycle(v_max=spec.v_max, omega_max=spec.omega_max)
        self.quantized = drive is not None and spec.quantized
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
        v_max, w_max = self.spec.v_max, self.spec.omega_max
        v = max(-v_max, min(v_max, float(command[0])))
        w = max(-w_max, min(w_max, float(command[1])))
        if not self.quantized:
            return np.array([v, w])
        # the wheels' speed unit, in scalar math (every step): to wheels, round, saturate, back
        r, b, q = drive.wheel_radius, drive.wheelbase, drive.quantization
        top = drive.wheel_speed_max if drive.wheel_speed_max is not None else math.inf
        wheels = [q * round((v + 0.5 * b * w) / r / q), q * round((v - 0.5 * b * w) / r / q)]
        wheels = [max(-top, min(top, x)) for x in wheels]
        v, w = 0.5 * r * (wheels[0] + wheels[1]), r * (wheels[0] - wheels[1]) / b
        # rounding to the speed unit can step past a saturation: step the faster wheel back
        # one unit toward zero until (v, omega) is within the limits again
        while abs(v) > v_max * (1 + 1e-12) or abs(w) > w_max * (1 + 1e-12):
            i = 0 if abs(wheels[0]) >= abs(wheels[1]) else 1
            wheels[i] -= math.copysign(q, wheels[i])
            v, w = 0.5 * r * (wheels[0] + wheels[1]), r * (wheels[0] - wheels[1]) / b
        return np.array([v, w])

    def step(self, state: Array, command: Array, dt: float) -> Array:
        v, w = self.executed(state, command)
        return robots.arc_step(state, v, w, dt)


@register("differential_drive")
class DriveModel(RobotModel):
    """The preset's differential drive: wheel quantisation, wheel limit, motor lag, its own ``step``."""

    def __init__(self, spec: RobotSpec, control_point: object, drive: robots.DifferentialDrive | None) -> None:
        super().__init__(spec, control_point, drive)
        if spec.motor_time_constant is not None:
            drive = dataclasses.replace(drive, motor_time_constant=spec.motor_time_constant)
        self.drive = drive
        self.unicycle = robots.Unicycle(v_max=spec.v_max, omega_max=spec.omega_max)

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


def assemble(spec: RobotBase) -> tuple[object, RobotModel]:
    """A robot of ``spec``: its control point (what ``u`` is) and the model the simulator integrates."""
    drive = robots.khepera_ii(quantized=spec.quantized) if spec.preset else None
    if drive is not None and spec.wheel_speed_max is not None:
        drive = dataclasses.replace(drive, wheel_speed_max=spec.wheel_speed_max)
    cp = spec.control_point
    if cp.type == "holonomic":
        point: object = robots.HolonomicPoint(
            controller=robots.HeadingController(
                gain=cp.heading_gain, v_max=spec.v_max, omega_max=spec.omega_max, v_dead=cp.dead_speed
            )
        )
    elif cp.type == "offset":
        point = robots.OffsetPoint(offset=cp.offset, v_max=spec.v_max, omega_max=spec.omega_max)
    elif cp.type == "body_velocity":
        point = robots.BodyVelocityPoint(offset=cp.offset, v_max=spec.v_max, omega_max=spec.omega_max)
    else:
        point = robots.WheelSpeeds(drive=drive, offset=cp.offset)
    return point, ROBOT_MODELS[spec.model](spec, point, drive)
