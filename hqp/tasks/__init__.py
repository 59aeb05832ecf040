"""The task library: robot-agnostic geometry on a control point (or a team's), turned into rows of a level.

Write a new task by subclassing :class:`Task` (or :class:`SetTask`) and giving
:meth:`Task.evaluate`: σ and its Jacobian; a new obstacle by a geometry
(:mod:`hqp.geometry`) for :class:`Avoidance` or :class:`Clearance`. Tasks carry their gain, their weight in
their level and when they are active (:class:`Activation`); limits (:class:`Limit`)
give the hard rows. See the tutorial in ``docs/``.
"""

from ..geometry import rectangle
from .activation import Activation
from .base import PointState, Rows, SetTask, Task, TaskValue, stack
from .field import StayInField
from .goal import MoveToGoal
from .heading import HeadingAlignment
from .kick import ExecuteKick, kick_velocity
from .limits import Constraint, Limit, SpeedPolygon, WheelSpeedLimit
from .obstacle import (
    Avoidance,
    Clearance,
    ObstacleAvoidance,
    ObstacleClearance,
    ShapeAvoidance,
    ShapeClearance,
    VelocityClearance,
)
from .team import (
    Barycenter,
    EachRobot,
    EdgeFormation,
    Formation,
    PointsAvoidance,
    PointsClearance,
    RobotAvoidance,
    RobotClearance,
    RobotPassing,
    Spread,
    TeamState,
    TeamTask,
    pattern,
)

__all__ = [
    "Activation",
    "Avoidance",
    "Barycenter",
    "Clearance",
    "Constraint",
    "EachRobot",
    "EdgeFormation",
    "ExecuteKick",
    "Formation",
    "HeadingAlignment",
    "Limit",
    "MoveToGoal",
    "ObstacleAvoidance",
    "ObstacleClearance",
    "PointState",
    "PointsAvoidance",
    "PointsClearance",
    "RobotAvoidance",
    "RobotClearance",
    "RobotPassing",
    "Rows",
    "SetTask",
    "ShapeAvoidance",
    "ShapeClearance",
    "SpeedPolygon",
    "Spread",
    "StayInField",
    "Task",
    "TaskValue",
    "TeamState",
    "TeamTask",
    "VelocityClearance",
    "WheelSpeedLimit",
    "kick_velocity",
    "pattern",
    "rectangle",
    "stack",
]
