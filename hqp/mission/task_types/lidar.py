"""``lidar_clearance``, ``lidar_avoidance``: keep clear of what each robot's 2D LiDAR returns (IR-SIM worlds).

Every step the task takes each robot's returns in the world's frame (the IR-SIM
world's scans, :class:`hqp.worlds.Sensed`), clustered: the nearest return of each run
of neighbouring beams (:meth:`hqp.geometry.PointSet.nearest_per_cluster`); each return
closer than ``within`` is a point obstacle for that robot this step:
:class:`hqp.tasks.PointsClearance` (set-based, for hqp) or :class:`hqp.tasks.PointsAvoidance`
(the paper's rule per point, for nsb and strict).
The robot avoids what it senses, not what the world lists.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ...geometry import PointSet
from ...tasks import PointsAvoidance, PointsClearance
from ..fields import Positive
from .base import TaskType, member_indices, register


class _LidarSpec(TaskType):
    team_only = True  # its rows are per robot already (each robot's own returns)
    safe_distance: Positive = Field(
        description="from each sensed point, for the controlled point [m]: the robot's radius, the offset and a margin"
    )
    within: Positive = Field(description="returns closer than this have a row [m]")
    gain: Positive = Field(description="lambda [1/s]")
    cluster_gap: Positive = Field(0.1, description="neighbouring returns closer than this are one obstacle [m]")

    def check(self, mission):
        carried = getattr(mission, "lidar_robots", None)
        if carried is None:
            return [(("type",), "a LiDAR task needs an IR-SIM world (simulation.engine: irsim): its robots sense")]
        out = []
        missing = [r for r in (self.robots or mission.team.names()) if r not in carried]
        if missing:
            where = ("robots",) if self.robots else ("type",)
            out.append((where, f"no lidar2d sensor in the IR-SIM world on {', '.join(missing)}"))
        if self.within <= self.safe_distance:
            out.append((("within",), f"expected within > safe_distance ({self.safe_distance}), found {self.within}"))
        return out

    @property
    def moves(self):
        return True

    def update(self, task, mission, sensed, points):
        """Each robot's scan, clustered about its controlled point (a robot not of the task: no points)."""
        members = range(len(points)) if self.robots is None else set(member_indices(mission, self.robots))
        scans = sensed.scans or [np.zeros((0, 2))] * len(points)
        task.points = [
            PointSet(scan).nearest_per_cluster(point, self.cluster_gap).points if i in members else np.zeros((0, 2))
            for i, (scan, point) in enumerate(zip(scans, points))
        ]

    def _kw(self, mission, name, gain) -> dict:
        return {
            "safe_distances": self.safe_distance,
            "within": self.within,
            "gain": gain or self.gain,
            "name": name,
            "robots": member_indices(mission, self.robots),
        }


@register
class LidarClearanceSpec(_LidarSpec):
    """Set-based clearance from every sensed point (IR-SIM worlds), for hqp."""

    set_based = True
    type: Literal["lidar_clearance"]

    def build(self, mission, *, name, gain):
        return PointsClearance(**self._kw(mission, name, gain))


@register
class LidarAvoidanceSpec(_LidarSpec):
    """The paper's avoidance of every sensed point, while the level below closes on it (IR-SIM worlds)."""

    type: Literal["lidar_avoidance"]

    def build(self, mission, *, name, gain):
        return PointsAvoidance(**self._kw(mission, name, gain))
