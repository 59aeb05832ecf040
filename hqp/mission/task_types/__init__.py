"""Task types of mission files: one module each, registered once, read by everything else.

A task type is a :class:`TaskType` subclass — the keys its ``tasks.NAME`` entry takes
(a pydantic model with ``type: Literal["..."]``), the cross-references it needs, and
how it becomes an :class:`hqp.tasks.Task` — decorated with :func:`register`. The
schema's ``tasks`` union, the loader's checks, the reference page (``hqp schema``),
the simulator and the figures all read :data:`TASK_TYPES`; every module of this
package is imported here, so adding a task type to missions is adding one module
(see ``keep_heading.py``, the shortest).
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from ..fields import Spec

if TYPE_CHECKING:
    from ...tasks import Task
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

    robots: list[str] | None = Field(
        None, description="team missions: the robots it applies to, by name (default: the whole team)"
    )

    def check(self, mission: MissionSpec) -> list[tuple[tuple[Any, ...], str]]:
        """Problems with the rest of the file, as ``(key path below tasks.NAME, message)``."""
        return []

    def build(self, mission: MissionSpec, *, name: str, gain: float | None) -> Task:
        """The task object, once per supervisor state (``gain``: that state's override, if any)."""
        raise NotImplementedError

    def update(self, task: Task, mission: MissionSpec, ball: Array | None) -> None:
        """Move what moves with the world, every step (``ball``: its measured position, if any)."""

    @property
    def moves(self) -> bool:
        """Whether :meth:`update` changes anything for this entry (the simulator skips it otherwise)."""
        return type(self).update is not TaskType.update

    def goal_point(self, mission: MissionSpec, ball: Array | None) -> Array | None:
        """The point the task drives to [m], for ``reached:`` conditions and the summary; ``None``: none."""
        return None

    def circles(self, mission: MissionSpec) -> list[tuple[Array, float, str]]:
        """``(center, radius, line style)`` the figures draw for this task (safety circles)."""
        return []


def member_indices(mission: MissionSpec, robots: list[str] | None) -> list[int] | None:
    """The team indices of ``robots`` (names, checked by the loader); ``None``: the whole team."""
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


def obstacle_spec(mission: MissionSpec, obstacle: str):
    """The world.obstacles entry named ``obstacle`` (a point or a shape)."""
    return next(o for o in mission.world.obstacles if o.name == obstacle)


def obstacle_center(mission: MissionSpec, obstacle: str, ball: Array | None) -> Array:
    """Where an obstacle named in a task is [m]: one of world.obstacles, or the ball."""
    if obstacle == "ball":
        return np.zeros(2) if ball is None else np.asarray(ball, dtype=np.float64)
    return np.asarray(next(o.center for o in mission.world.obstacles if o.name == obstacle), dtype=np.float64)


def _import_all() -> None:
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        importlib.import_module(f"{__name__}.{info.name}")


_import_all()
