"""From the mission's task entries to task objects: built once per state, moved with the world each step.

The task types themselves are plug-ins (:mod:`hqp.mission.task_types`); this module
only calls them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..mission.schema import MissionSpec
from ..tasks import Task

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Scene:
    """What the controller knows at one step: the ball's measured position [m], if any."""

    ball: Array | None


def target_of(mission: MissionSpec, name: str, scene: Scene) -> Array | None:
    """Where task ``name`` is heading now [m] (``None`` for a task without a target)."""
    return mission.tasks[name].goal_point(mission, scene.ball)


def build_task(mission: MissionSpec, name: str, gains: dict[str, float]) -> Task:
    """The task object of ``name``, once per supervisor state (``gains``: that state's overrides)."""
    return mission.tasks[name].build(mission, name=name, gain=gains.get(name))


def update_task(mission: MissionSpec, name: str, task: Task, scene: Scene) -> None:
    """Move what moves with the world at this step (the ball as an obstacle or a kick, the kick point)."""
    mission.tasks[name].update(task, mission, scene.ball)
