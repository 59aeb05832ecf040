"""``obstacle_avoidance``: the paper's obstacle task (Sect. 5.1 a), active near the obstacle only."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from ...tasks import ObstacleAvoidance, ShapeAvoidance
from ..fields import Positive
from . import TaskType, obstacle_center, obstacle_spec, register


class ObstacleReference:
    """What the obstacle task types share: the obstacle they name (or the ball, which moves)."""

    def drawn_radii(self) -> list[tuple[float, str]]:
        """The circles a figure draws round the obstacle: ``(radius [m], line style)``."""
        return [(self.safe_distance, "k-")]  # type: ignore[attr-defined]

    @property
    def moves(self):
        return self.obstacle == "ball"  # type: ignore[attr-defined]

    def update(self, task, mission, ball):
        if self.obstacle == "ball":  # type: ignore[attr-defined]
            task.center = obstacle_center(mission, "ball", ball)

    def shape(self, mission):
        """The named obstacle when it is a polygon or a polyline, else ``None`` (a point, the ball)."""
        if self.obstacle == "ball":  # type: ignore[attr-defined]
            return None
        o = obstacle_spec(mission, self.obstacle)  # type: ignore[attr-defined]
        return o if o.is_shape else None

    def circles(self, mission):
        if self.obstacle == "ball" or self.shape(mission) is not None:  # type: ignore[attr-defined]
            return []  # a shape is drawn as itself (its world entry)
        center = obstacle_center(mission, self.obstacle, None)  # type: ignore[attr-defined]
        return [(center, radius, style) for radius, style in self.drawn_radii()]


@register
class ObstacleAvoidanceSpec(ObstacleReference, TaskType):
    """The paper's obstacle avoidance: keep safe_distance, active closer than detection_distance."""

    type: Literal["obstacle_avoidance"]
    obstacle: str = Field(description="an obstacle's name, or 'ball'")
    safe_distance: Positive = Field(description="d [m]")
    detection_distance: Positive = Field(description="activation distance [m]")
    gain: Positive = Field(description="lambda [1/s]")

    def check(self, mission):
        out = _obstacle_exists(self.obstacle, mission)
        if self.detection_distance < self.safe_distance:
            out.append(
                (
                    ("detection_distance",),
                    f"expected detection_distance >= safe_distance ({self.safe_distance}), "
                    f"found {self.detection_distance}",
                )
            )
        return out

    def build(self, mission, *, name, gain):
        shape = self.shape(mission)
        if shape is not None:  # a polygon or a polyline: the distance to its edges
            return ShapeAvoidance(
                vertices=shape.vertices,
                closed=shape.is_closed,
                safe_distance=self.safe_distance,
                detection_distance=self.detection_distance,
                gain=gain or self.gain,
                name=name,
            )
        return ObstacleAvoidance(
            center=obstacle_center(mission, self.obstacle, None),
            safe_distance=self.safe_distance,
            detection_distance=self.detection_distance,
            gain=gain or self.gain,
            name=name,
        )

    def drawn_radii(self) -> list[tuple[float, str]]:
        return [(self.safe_distance, "k-"), (self.detection_distance, "k:")]


def _obstacle_exists(obstacle: str, mission) -> list:
    """The cross-reference every obstacle task makes (shared with obstacle_clearance)."""
    from ..loader import near

    if obstacle == "ball":
        return [] if mission.world.ball is not None else [(("obstacle",), "obstacle 'ball' needs world.ball")]
    names = [o.name for o in mission.world.obstacles]
    if obstacle in names:
        return []
    return [(("obstacle",), f"no obstacle named {obstacle!r} in world.obstacles{near(obstacle, names)}")]
