"""From the mission's task specs to task objects, at the current step (targets move with the ball)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..mission.schema import MissionSpec
from ..tasks import (
    ExecuteKick,
    MoveToGoal,
    ObstacleAvoidance,
    ObstacleClearance,
    StayInField,
    Task,
)

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Scene:
    """What the controller knows at one step: the ball's measured position [m], if any."""

    ball: Array | None


def kick_point(mission: MissionSpec, ball: Array, distance: float) -> Array:
    """The point ``distance`` [m] behind the ball on the goal-to-ball line."""
    goal = np.asarray(mission.world.goal.center)
    direction = goal - ball
    return ball - distance * direction / np.hypot(*direction)


def target_of(mission: MissionSpec, name: str, scene: Scene) -> Array:
    """Where a move_to_goal task is heading now [m]."""
    spec = mission.tasks[name]
    if spec.target == "kick_point":
        return kick_point(mission, scene.ball, spec.kick_distance)
    if spec.target == "rest":
        return np.asarray(mission.world.rest, dtype=np.float64)
    return np.asarray(spec.target, dtype=np.float64)


def build_task(mission: MissionSpec, name: str, gains: dict[str, float]) -> Task:
    """The task object of ``name``, once per supervisor state (``gains``: that state's overrides).

    What moves during a run (the ball as an obstacle, the kick point) is set every step
    by :func:`update_task`.
    """
    spec = mission.tasks[name]
    gain = gains.get(name)
    if spec.type in ("obstacle_avoidance", "obstacle_clearance"):
        center = (
            (0.0, 0.0)
            if spec.obstacle == "ball"
            else next(o.center for o in mission.world.obstacles if o.name == spec.obstacle)
        )
        if spec.type == "obstacle_avoidance":
            return ObstacleAvoidance(
                center=center,
                safe_distance=spec.safe_distance,
                detection_distance=spec.detection_distance,
                gain=gain or spec.gain,
                name=name,
            )
        return ObstacleClearance(center=center, safe_distance=spec.safe_distance, gain=gain or spec.gain, name=name)
    if spec.type == "move_to_goal":  # the kick point moves with the ball: set every step
        goal = (0.0, 0.0) if spec.target == "kick_point" else target_of(mission, name, Scene(ball=None))
        return MoveToGoal(goal=goal, gain=gain or spec.gain, name=name)
    if spec.type == "execute_kick":
        return ExecuteKick(
            target=mission.world.goal.center,
            gain=gain or 1.0,  # a state's gain scales the kick velocity
            gain_line=spec.gain_line,
            gain_along=spec.gain_along,
            alpha=spec.alpha,
            name=name,
        )
    f = mission.world.field
    return StayInField(
        x_min=f.x_min,
        x_max=f.x_max,
        y_min=f.y_min,
        y_max=f.y_max,
        margin=spec.margin,
        gain=gain or spec.gain,
        name=name,
    )


def update_task(mission: MissionSpec, name: str, task: Task, scene: Scene) -> None:
    """Move what moves with the world at this step: the ball as an obstacle or a kick, the kick point."""
    spec = mission.tasks[name]
    if spec.type in ("obstacle_avoidance", "obstacle_clearance"):
        if spec.obstacle == "ball":
            task.center = scene.ball
    elif spec.type == "move_to_goal":
        if spec.target == "kick_point":
            task.goal = target_of(mission, name, scene)
    elif spec.type == "execute_kick":
        task.ball = scene.ball
