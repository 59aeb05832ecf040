"""``obstacle_clearance``: the obstacle as a set-based task (distance >= safe_distance), for hqp."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from ...tasks import Activation, ObstacleClearance, ShapeClearance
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
    detection_distance: Positive | None = Field(
        None,
        description="its row only closer than this [m] (default: always); exact when gain * (detection_distance - "
        "safe_distance) >= the point's top speed: the row is slack when it appears",
    )

    def check(self, mission):
        out = _obstacle_exists(self.obstacle, mission)
        if self.detection_distance is not None and self.detection_distance <= self.safe_distance:
            out.append(
                (
                    ("detection_distance",),
                    f"expected detection_distance > safe_distance ({self.safe_distance}), found "
                    f"{self.detection_distance}",
                )
            )
        return out

    def build(self, mission, *, name, gain):
        within = self.detection_distance
        shape = self.shape(mission)
        if shape is not None:  # a polygon or a polyline: the distance to its edges
            return ShapeClearance(
                vertices=shape.vertices,
                closed=shape.is_closed,
                safe_distance=self.safe_distance,
                gain=gain or self.gain,
                name=name,
                activation=None if within is None else Activation(within=within),
            )
        return ObstacleClearance(
            center=obstacle_center(mission, self.obstacle, None),
            safe_distance=self.safe_distance,
            gain=gain or self.gain,
            name=name,
            activation=None if within is None else Activation(within=within),
        )
