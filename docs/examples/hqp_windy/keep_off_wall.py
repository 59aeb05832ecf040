"""``keep_off_wall``: a mission task type keeping the controlled point ``safe_distance`` off a wall (set-based)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from hqp.mission.fields import Positive, Vec2
from hqp.mission.task_types import TaskType, register
from hqp.tasks import Clearance

from .wall import Wall


@register
class KeepOffWallSpec(TaskType):
    """Stay at least safe_distance [m] on the free side of the wall through point, facing normal (for hqp)."""

    set_based = True
    type: Literal["keep_off_wall"]
    point: Vec2 = Field(description="a point of the wall [m]")
    normal: Vec2 = Field(description="toward the free side")
    safe_distance: Positive = Field(description="[m]")
    gain: Positive = Field(1.0, description="lambda [1/s]")

    def build(self, mission, *, name, gain):
        wall = Wall(self.point, self.normal)
        return Clearance(geometry=wall, safe_distance=self.safe_distance, gain=gain or self.gain, name=name)
