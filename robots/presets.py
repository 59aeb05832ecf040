"""The Khepera II of the paper, with each number marked as the paper's, derived, or assumed.

| quantity | value | source |
| --- | --- | --- |
| size | 0.08 m across | paper (Sect. 5: "approximately 8 cm") |
| speed quantisation | ≈ 0.8 cm/s, ≈ 9 deg/s | paper (Sect. 5) |
| wheel speed unit | 8.33 mm/s | derived: the Khepera II's unit, 1/12 mm per 10 ms, matches 0.8 cm/s |
| wheelbase | 0.053 m | derived: one unit of difference, 8.33 mm/s / 53 mm = 9.0 deg/s |
| wheel radius | 0.008 m | assumed (it only converts between rad/s and m/s of the wheel rim) |
| wheel rim speed limit | 1.0 m/s | assumed (the maker's order of magnitude) |
| saturation, case 5.1 | 0.05 m/s, 130 deg/s | paper |
| saturation, case 5.2 | 0.23 m/s, 100 deg/s | paper |
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .differential_drive import DifferentialDrive

#: wheel rim speed of one Khepera II speed unit [m/s] (derived)
SPEED_UNIT = 1e-3 / 12 / 0.01
WHEEL_RADIUS = 0.008  # [m], assumed
WHEELBASE = 0.053  # [m], derived
DIAMETER = 0.08  # [m], paper
RIM_SPEED_MAX = 1.0  # [m/s], assumed


@dataclass(frozen=True)
class Saturation:
    """Linear and angular speed limits of one case study [m/s], [rad/s] (the paper's)."""

    v_max: float
    omega_max: float


#: case study 5.1 (move-to-goal) and 5.2 (kick-to-goal)
SATURATION = {
    "move_to_goal": Saturation(0.05, math.radians(130.0)),
    "kick_to_goal": Saturation(0.23, math.radians(100.0)),
}


def khepera_ii(*, quantized: bool = True, motor_time_constant: float | None = None) -> DifferentialDrive:
    """The Khepera II as a differential drive; ``quantized`` applies the 8.33 mm/s speed unit."""
    return DifferentialDrive(
        wheel_radius=WHEEL_RADIUS,
        wheelbase=WHEELBASE,
        wheel_speed_max=RIM_SPEED_MAX / WHEEL_RADIUS,
        quantization=SPEED_UNIT / WHEEL_RADIUS if quantized else None,
        motor_time_constant=motor_time_constant,
    )
