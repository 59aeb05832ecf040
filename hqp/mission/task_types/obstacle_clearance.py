"""``obstacle_clearance``: the obstacle as a set-based task (distance >= safe_distance), for hqp."""

from __future__ import annotations

from typing import Literal

from ...tasks import ObstacleClearance
from ..fields import Positive
from . import TaskType, obstacle_center, register
from .obstacle_avoidance import ObstacleReference, _obstacle_exists


@register
class ObstacleClearanceSpec(ObstacleReference, TaskType):
    """Set-based obstacle task (distance >= safe_distance), for method hqp."""

    set_based = True
    type: Literal["obstacle_clearance"]
    obstacle: str
    safe_distance: Positive
    gain: Positive

    def check(self, mission):
        return _obstacle_exists(self.obstacle, mission)

    def build(self, mission, *, name, gain):
        return ObstacleClearance(
            center=obstacle_center(mission, self.obstacle, None),
            safe_distance=self.safe_distance,
            gain=gain or self.gain,
            name=name,
        )
