"""The base of every task type (:class:`TaskType`) and the registry (:data:`TASK_TYPES`, :func:`register`).

What the simulator and the outputs need of a task is asked of its type here, never by
its ``type`` name: where it drives (:meth:`TaskType.goal_point`), how far the robots are from
that (:meth:`TaskType.goal_error`), what it keeps them from (:meth:`TaskType.keeps_from`,
:meth:`TaskType.robot_distance`), what moves with the world (:meth:`TaskType.update`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from ..fields import Name, Spec

if TYPE_CHECKING:
    from ...tasks import Task
    from ...worlds.base import Sensed
    from ..schema import MissionSpec

Array = NDArray[np.float64]

#: the registered task types by their ``type`` name, in registration order
TASK_TYPES: dict[str, type[TaskType]] = {}


class TaskType(Spec):
    """One task type of mission files (subclasses declare ``type: Literal["name"]`` and their keys)."""

    #: its rows are inequalities: the mission needs coordination.method hqp or weighted
    set_based: ClassVar[bool] = False
    #: a task on a team's stacked points (team missions only); the others are one robot's, and in a
    #: team each robot of ``robots`` gets its own rows (:class:`hqp.tasks.EachRobot`)
    team_only: ClassVar[bool] = False
    #: how many moving bodies close the distance it keeps (two robots of a pair close at twice the speed)
    closing_bodies: ClassVar[int] = 1

    robots: list[Name] | None = Field(
        None, description="team missions: the robots it applies to, by name (default: the whole team)"
    )

    # -- the file ---------------------------------------------------------------------------
    def check(self, mission: MissionSpec) -> list[tuple[tuple[Any, ...], str]]:
        """Problems with the rest of the file, as ``(key path below tasks.NAME, message)``."""
        return []

    def build(self, mission: MissionSpec, *, name: str, gain: float | None) -> Task:
        """The task object, once per supervisor state (``gain``: that state's override, if any)."""
        raise NotImplementedError

    # -- the run ----------------------------------------------------------------------------
    def update(self, task: Task, mission: MissionSpec, sensed: Sensed, points: Array) -> None:
        """Move what moves with the world, every step.

        ``sensed``: what the controller knows now (:class:`hqp.worlds.Sensed`: the time, the
        measured ball, the scans); ``points``: the robots' controlled points [m], ``(N, 2)``.
        """

    @property
    def moves(self) -> bool:
        """Whether :meth:`update` changes anything for this entry (the simulator skips it otherwise)."""
        return type(self).update is not TaskType.update

    def goal_point(self, mission: MissionSpec, sensed: Sensed | None) -> Array | None:
        """Where the task drives now [m] (``sensed`` ``None``: at the start); ``None``: it has no goal."""
        return None

    @property
    def has_goal(self) -> bool:
        """Whether it drives to a point (``reached:`` conditions, the summary's goal error)."""
        return type(self).goal_point is not TaskType.goal_point

    def goal_error(self, mission: MissionSpec, points: Array, sensed: Sensed | None) -> float | None:
        """How far from :meth:`goal_point` [m]: the farthest of its robots' controlled points ``(N, 2)``."""
        goal = self.goal_point(mission, sensed)
        if goal is None:
            return None
        idx = member_indices(mission, self.robots)
        d = (points if idx is None else points[idx]) - goal
        return float(np.max(np.hypot(d[:, 0], d[:, 1])))

    def fixed_goal(self, mission: MissionSpec) -> Array | None:
        """The goal when the file fixes it (the figures mark it) [m]; ``None`` when it moves or there is none."""
        return None

    # -- what the outputs measure -------------------------------------------------------------
    def keeps_from(self) -> tuple[str, float] | None:
        """``(obstacle name, safe distance [m])`` of a task that keeps the robots from a named obstacle."""
        return None

    def robot_distance(self) -> float | None:
        """The distance it keeps between robots [m] (inter-robot tasks), else ``None``."""
        return None

    def formation_error(self, mission: MissionSpec, points: Array) -> float | None:
        """How far the robots ``(N, 2)`` are from the shape it keeps [m] (a formation), else ``None``."""
        return None

    def circles(self, mission: MissionSpec) -> list[tuple[Array, float, str]]:
        """``(center, radius, line style)`` the figures draw for this task (safety circles)."""
        return []


def member_indices(mission: MissionSpec, robots: list[str] | None) -> list[int] | None:
    """The team indices of ``robots`` (names, checked by the loader); ``None``: the whole team (or one robot)."""
    if robots is None:
        return None
    names = mission.team.names()
    return [names.index(r) for r in robots]


def register(cls: type[TaskType]) -> type[TaskType]:
    """Add a task type (a class decorator); its name is its ``type`` field's one literal value."""
    (name,) = cls.model_fields["type"].annotation.__args__
    if name in TASK_TYPES:
        raise ValueError(f"task type {name!r} is registered twice ({TASK_TYPES[name].__module__}, {cls.__module__})")
    TASK_TYPES[name] = cls
    return cls
