"""``execute_kick``: the paper's execute-kick task (Sect. 5.2 c), toward the goal's centre."""

from __future__ import annotations

from typing import Literal

from ...tasks import ExecuteKick
from ..fields import Positive
from .base import TaskType, register


@register
class ExecuteKickSpec(TaskType):
    """The paper's execute-kick task (gains lambda_c1, lambda_c2, alpha); a state's gain scales the kick."""

    type: Literal["execute_kick"]
    gain_line: Positive = 3.0
    gain_along: Positive = 30.0
    alpha: Positive = 0.8

    def check(self, mission):
        if mission.world.ball is None or mission.world.goal is None:
            return [((), "execute_kick needs world.ball and world.goal")]
        return []

    def build(self, mission, *, name, gain):
        return ExecuteKick(
            target=mission.world.goal.center,
            gain=gain or 1.0,
            gain_line=self.gain_line,
            gain_along=self.gain_along,
            alpha=self.alpha,
            name=name,
        )

    def update(self, task, mission, sensed, points):
        task.ball = sensed.ball
