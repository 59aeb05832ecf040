"""The task library: robot-agnostic geometry on a control point, turned into rows of a level.

Write a new task by subclassing :class:`Task` (or :class:`SetTask`) and giving
:meth:`Task.evaluate`: σ and its Jacobian. See the tutorial in ``docs/``.
"""

from .base import PointState, SetTask, Task, TaskValue, stack
from .field import StayInField
from .goal import MoveToGoal
from .heading import HeadingAlignment
from .kick import ExecuteKick, kick_velocity
from .limits import speed_polygon_rows, wheel_speed_rows
from .obstacle import ObstacleAvoidance, ObstacleClearance

__all__ = [
    "ExecuteKick",
    "HeadingAlignment",
    "MoveToGoal",
    "ObstacleAvoidance",
    "ObstacleClearance",
    "PointState",
    "SetTask",
    "StayInField",
    "Task",
    "TaskValue",
    "kick_velocity",
    "speed_polygon_rows",
    "stack",
    "wheel_speed_rows",
]
