"""Team task types (team missions only): the barycenter, a formation, the spread, inter-robot avoidance.

Each builds one of :mod:`hqp.tasks.team` on the robots it names (``robots``, default
the whole team). They live in one module because they share that and nothing else
needs them; docs/teams.md gives their equations.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from ...tasks import Barycenter, Formation, RobotAvoidance, RobotClearance, Spread
from ...tasks.team import pattern
from ..fields import NonNegative, Positive, Spec, Vec2
from .base import TaskType, member_indices, register


def _team_size(mission, robots) -> int:
    return len(robots) if robots is not None else len(mission.team.names())


@register
class BarycenterSpec(TaskType):
    """The robots' barycenter to goal [m], which may move at velocity [m/s] (goal + velocity t)."""

    team_only = True
    type: Literal["barycenter"]
    goal: Vec2 = Field(description="the barycenter's goal at t = 0 [m]")
    velocity: Vec2 | None = Field(None, description="the goal moves at this velocity [m/s] (escorting)")
    gain: Positive = Field(description="Lambda [1/s]")

    def build(self, mission, *, name, gain):
        return Barycenter(
            goal=self.goal,
            goal_velocity=self.velocity,
            gain=gain or self.gain,
            name=name,
            robots=member_indices(mission, self.robots),
        )

    def goal_at(self, t: float) -> np.ndarray:
        """The goal at time ``t`` [s] [m]."""
        goal = np.asarray(self.goal, dtype=np.float64)
        return goal if self.velocity is None else goal + t * np.asarray(self.velocity, dtype=np.float64)

    @property
    def moves(self):
        return self.velocity is not None

    def update(self, task, mission, sensed, points):
        task.goal = self.goal_at(sensed.t)

    def goal_point(self, mission, sensed):
        return self.goal_at(0.0 if sensed is None else sensed.t)

    def goal_error(self, mission, points, sensed):
        """The barycenter's distance to its goal [m]."""
        idx = member_indices(mission, self.robots)
        p = points if idx is None else points[idx]
        return float(np.hypot(*(p.mean(axis=0) - self.goal_point(mission, sensed))))

    def fixed_goal(self, mission):
        return self.goal_at(0.0) if self.velocity is None else None


class ShapeSpec(Spec):
    """A formation's shape from a pattern (size: the number of robots of the task)."""

    shape: Literal["polygon", "line", "grid"]
    spacing: Positive = Field(description="[m]")


@register
class FormationSpec(TaskType):
    """The robots at their offsets from the barycenter [m] (a shape about it), in the order of robots."""

    team_only = True
    type: Literal["formation"]
    offsets: list[Vec2] | None = Field(None, description="one offset per robot [m] (centred on their mean)")
    pattern: ShapeSpec | None = Field(None, description="or: the offsets of a pattern (as team.pattern)")
    gain: Positive = Field(description="Lambda [1/s]")

    @model_validator(mode="after")
    def _one_way(self) -> FormationSpec:
        if (self.offsets is None) == (self.pattern is None):
            raise ValueError("expected exactly one of offsets (a list) and pattern")
        return self

    def check(self, mission):
        if mission.team is None:
            return []
        n = _team_size(mission, self.robots)
        if n < 2:
            return [(("robots",), f"a formation needs 2 robots or more, found {n}")]
        if self.offsets is None:
            return []
        if len(self.offsets) != n:
            whose = "robots" if self.robots is not None else "team"
            return [(("offsets",), f"expected {n} offsets, one per robot of the {whose}, found {len(self.offsets)}")]
        return []

    def shape(self, mission) -> np.ndarray:
        """The offsets [m], shape ``(N, 2)``, before centring."""
        if self.offsets is not None:
            return np.asarray(self.offsets, dtype=np.float64)
        return pattern(self.pattern.shape, _team_size(mission, self.robots), self.pattern.spacing)

    def formation_error(self, mission, points):
        r"""RMS over its robots of :math:`\|(p_i - p_b) - d_i\|` (the offsets centred) [m]."""
        idx = member_indices(mission, self.robots)
        p = points if idx is None else points[idx]
        d = self.shape(mission)
        e = (p - p.mean(axis=0)) - (d - d.mean(axis=0))
        return float(np.sqrt(np.mean(np.sum(e * e, axis=1))))

    def build(self, mission, *, name, gain):
        return Formation(
            offsets=self.shape(mission), gain=gain or self.gain, name=name, robots=member_indices(mission, self.robots)
        )


@register
class SpreadSpec(TaskType):
    """The robots' mean squared distance from their barycenter to variance [m^2] (a compact team)."""

    team_only = True
    type: Literal["spread"]
    variance: NonNegative = Field(description="[m^2]")
    gain: Positive = Field(description="Lambda [1/s]")

    def build(self, mission, *, name, gain):
        return Spread(
            variance=self.variance, gain=gain or self.gain, name=name, robots=member_indices(mission, self.robots)
        )


class _PairSpec(TaskType):
    team_only = True
    closing_bodies = 2
    safe_distance: Positive = Field(description="d [m], between control points")
    detection_distance: Positive = Field(description="pairs closer than this have a row [m]")
    gain: Positive = Field(description="lambda [1/s]")

    def check(self, mission):
        out = []
        n = _team_size(mission, self.robots) if mission.team is not None else 0
        if mission.team is not None and n < 2:
            out.append((("robots",), f"a task between robots needs 2 robots or more, found {n}"))
        if self.detection_distance < self.safe_distance:
            out.append(
                (
                    ("detection_distance",),
                    f"expected detection_distance >= safe_distance ({self.safe_distance}), found "
                    f"{self.detection_distance}",
                )
            )
        return out

    def robot_distance(self):
        return float(self.safe_distance)

    def _kw(self, mission, name, gain) -> dict:
        return {
            "safe_distance": self.safe_distance,
            "detection_distance": self.detection_distance,
            "gain": gain or self.gain,
            "name": name,
            "robots": member_indices(mission, self.robots),
        }


@register
class RobotAvoidanceSpec(_PairSpec):
    """NSB inter-robot avoidance: each close pair pushed to safe_distance while the level below closes it."""

    type: Literal["robot_avoidance"]

    def build(self, mission, *, name, gain):
        return RobotAvoidance(**self._kw(mission, name, gain))


@register
class RobotClearanceSpec(_PairSpec):
    """Set-based inter-robot avoidance: every close pair at least safe_distance apart, for hqp."""

    set_based = True
    type: Literal["robot_clearance"]

    def build(self, mission, *, name, gain):
        return RobotClearance(**self._kw(mission, name, gain))
