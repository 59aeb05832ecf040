"""Robot models for :mod:`hqp`: the unicycle, the differential drive, their control points.

This package knows nothing of QPs or files: a model integrates its state, a
control point gives the position and Jacobian the tasks need and the robot input
that realises the hierarchy's ``u``.

>>> from hqp import robots
>>> robots.Unicycle().step([0.0, 0.0, 0.0], [1.0, 0.0], 0.5)
array([0.5, 0. , 0. ])
"""

from .control_points import BodyVelocityPoint, HolonomicPoint, OffsetPoint, OmniPoint, WheelSpeeds
from .differential_drive import DifferentialDrive
from .heading import HeadingController
from .presets import SATURATION, khepera_ii
from .unicycle import Unicycle, arc_step, wrap_angle

__all__ = [
    "SATURATION",
    "BodyVelocityPoint",
    "DifferentialDrive",
    "HeadingController",
    "HolonomicPoint",
    "OffsetPoint",
    "OmniPoint",
    "Unicycle",
    "WheelSpeeds",
    "arc_step",
    "khepera_ii",
    "wrap_angle",
]
