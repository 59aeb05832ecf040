"""``move_to_goal``: drive the controlled point to a point, the kick point behind the ball, or the rest position."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ...tasks import MoveToGoal
from ..fields import Positive, Vec2
from .base import TaskType, register


@register
class MoveToGoalSpec(TaskType):
    """Move the controlled point to a target: a point [m], 'kick_point' or 'rest'."""

    type: Literal["move_to_goal"]
    target: Vec2 | Literal["kick_point", "rest"] = Field(description="a point [m], 'kick_point' or 'rest'")
    gain: Positive = Field(description="Lambda [1/s]")
    kick_distance: Positive = Field(0.06, description="distance of the kick point behind the ball [m]")

    def check(self, mission):
        w = mission.world
        if self.target == "kick_point" and (w.ball is None or w.goal is None):
            return [(("target",), "target 'kick_point' needs world.ball and world.goal")]
        if self.target == "rest" and w.rest is None:
            return [(("target",), "target 'rest' needs world.rest")]
        return []

    def build(self, mission, *, name, gain):
        goal = (0.0, 0.0) if self.target == "kick_point" else self.goal_point(mission, None)
        return MoveToGoal(goal=goal, gain=gain or self.gain, name=name)

    @property
    def moves(self):
        return self.target == "kick_point"

    def update(self, task, mission, sensed, points):
        if self.target == "kick_point":  # moves with the ball
            task.goal = self.goal_point(mission, sensed)

    def goal_point(self, mission, sensed):
        """Where the task is heading now [m] (the kick point: behind the measured ball, at the start the file's)."""
        if self.target == "kick_point":
            ball = mission.world.ball.position if sensed is None or sensed.ball is None else sensed.ball
            return kick_point(mission, np.asarray(ball, dtype=np.float64), self.kick_distance)
        if self.target == "rest":
            return np.asarray(mission.world.rest, dtype=np.float64)
        return np.asarray(self.target, dtype=np.float64)

    def fixed_goal(self, mission):
        return None if self.target == "kick_point" else self.goal_point(mission, None)


def kick_point(mission, ball, distance: float):
    """The point ``distance`` [m] behind the ball on the goal-to-ball line."""
    goal = np.asarray(mission.world.goal.center)
    direction = goal - ball
    return ball - distance * direction / np.hypot(*direction)
