"""A mission's robot entry made a robot: its control point (what ``u`` is) and the model a world integrates."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from .. import robots
from ..robots.models import ROBOT_MODELS, RobotModel

if TYPE_CHECKING:
    from .schema import RobotBase


def assemble(spec: RobotBase) -> tuple[object, RobotModel]:
    """A robot of ``spec``: its control point and its model (``spec.model``, :data:`hqp.robots.models.ROBOT_MODELS`)."""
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
    model = ROBOT_MODELS[spec.model](
        point,
        drive,
        v_max=spec.v_max,
        omega_max=spec.omega_max,
        quantized=spec.quantized,
        motor_time_constant=spec.motor_time_constant,
    )
    return point, model
