"""``obstacle_avoidance`` and ``obstacle_clearance``: one obstacle of the world (or the ball), two kinds of task.

The obstacle is named (``world.obstacles``, or ``ball``) and gives its geometry
(:meth:`hqp.mission.schema.ObstacleSpec.geometry`: a point, a polygon, a polyline);
the type says what the task does about it: the paper's avoidance (NSB, active near the
obstacle, :class:`hqp.tasks.Avoidance`) or a set-based clearance (for hqp,
:class:`hqp.tasks.Clearance`). Neither branches on the obstacle's shape.
"""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from ...geometry import Circle, Geometry
from ...tasks import Activation, Avoidance, Clearance
from ..fields import Name, Positive
from ..names import near
from .base import TaskType, register


class _ObstacleTask(TaskType):
    """What both obstacle task types share: the obstacle they name, its geometry, the ball that moves."""

    obstacle: Name = Field(description="an obstacle's name, or 'ball'")
    safe_distance: Positive = Field(description="d [m], from the obstacle (a point's centre, a shape's edges)")
    gain: Positive = Field(description="lambda [1/s]")

    #: the detection distance must be beyond the safe distance (``>``), not only at it (``>=``)
    detection_beyond: ClassVar[bool] = False

    def check(self, mission):
        out = []
        if self.obstacle == "ball":
            if mission.world.ball is None:
                out.append((("obstacle",), "obstacle 'ball' needs world.ball"))
        else:
            names = [o.name for o in mission.world.obstacles]
            if self.obstacle not in names:
                out.append(
                    (
                        ("obstacle",),
                        f"no obstacle named {self.obstacle!r} in world.obstacles{near(self.obstacle, names)}",
                    )
                )
        detect = getattr(self, "detection_distance", None)
        if detect is not None and (
            detect <= self.safe_distance if self.detection_beyond else detect < self.safe_distance
        ):
            bound = ">" if self.detection_beyond else ">="
            found = f"found {detect}"
            out.append(
                (
                    ("detection_distance",),
                    f"expected detection_distance {bound} safe_distance ({self.safe_distance}), {found}",
                )
            )
        return out

    def geometry(self, mission) -> Geometry:
        """The named obstacle's geometry (the ball: a point, moved every step)."""
        if self.obstacle == "ball":
            return Circle((0.0, 0.0))
        return next(o for o in mission.world.obstacles if o.name == self.obstacle).geometry()

    @property
    def moves(self):
        return self.obstacle == "ball"

    def update(self, task, mission, sensed, points):
        if self.obstacle == "ball":  # the measured ball (none measured: the origin, as at the start)
            task.geometry.center = (0.0, 0.0) if sensed.ball is None else sensed.ball

    def keeps_from(self):
        return None if self.obstacle == "ball" else (self.obstacle, float(self.safe_distance))

    def drawn_radii(self) -> list[tuple[float, str]]:
        """The circles a figure draws round a point obstacle: ``(radius [m], line style)``."""
        return [(self.safe_distance, "k-")]

    def circles(self, mission):
        geometry = None if self.obstacle == "ball" else self.geometry(mission)
        if not isinstance(geometry, Circle):
            return []  # the ball moves; a shape is drawn as itself (its world entry)
        return [(np.asarray(geometry.center), radius, style) for radius, style in self.drawn_radii()]


@register
class ObstacleAvoidanceSpec(_ObstacleTask):
    """The paper's obstacle avoidance: keep safe_distance, active closer than detection_distance."""

    type: Literal["obstacle_avoidance"]
    detection_distance: Positive = Field(description="activation distance [m]")

    def build(self, mission, *, name, gain):
        return Avoidance(
            geometry=self.geometry(mission),
            safe_distance=self.safe_distance,
            detection_distance=self.detection_distance,
            gain=gain or self.gain,
            name=name,
        )

    def drawn_radii(self) -> list[tuple[float, str]]:
        return [(self.safe_distance, "k-"), (self.detection_distance, "k:")]


@register
class ObstacleClearanceSpec(_ObstacleTask):
    """Set-based obstacle task (distance >= safe_distance), for method hqp."""

    set_based = True
    type: Literal["obstacle_clearance"]
    detection_distance: Positive | None = Field(
        None,
        description="its row only closer than this [m] (default: always); exact when gain * (detection_distance - "
        "safe_distance) >= the point's top speed: the row is slack when it appears",
    )

    #: its row comes in only beyond the bound: a detection distance at it would never be slack
    detection_beyond = True

    def build(self, mission, *, name, gain):
        within = self.detection_distance
        return Clearance(
            geometry=self.geometry(mission),
            safe_distance=self.safe_distance,
            gain=gain or self.gain,
            name=name,
            activation=None if within is None else Activation(within=within),
        )
