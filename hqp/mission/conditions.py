"""The supervisor's conditions: one class per kind, each with :meth:`holds` and the checks it needs of a mission.

A transition's ``when`` in a mission file (``hqp.mission.schema.Condition``, exactly one
key) becomes one of these by :func:`condition`; the supervisor asks :meth:`holds` every
step, the loader asks :meth:`problems` once.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from .names import near

Array = NDArray[np.float64]


@dataclass
class Context:
    """What a condition reads at one step."""

    t: float  #: [s]
    entered: float  #: when the current state was entered [s]
    points: Array  #: (N, 2) the robots' measured controlled points [m]
    sensed: Any  #: the world's :class:`hqp.worlds.Sensed` (the measured ball)
    ball: Any  #: the world's true ball, where there is one (:class:`hqp.worlds.ball.Ball`)
    mission: Any  #: the mission (its world: the field, the ball's stopped speed)


class Kind(ABC):
    """One condition."""

    @abstractmethod
    def holds(self, ctx: Context) -> bool: ...

    def problems(self, mission: Any) -> Iterator[tuple[tuple[Any, ...], bool, str]]:
        """``(key path below the condition, whether it is met, message)`` for each requirement on the mission."""
        return iter(())


@dataclass
class Reached(Kind):
    """A task's goal reached within ``tolerance`` [m] (the task type's :meth:`goal_error`)."""

    task: str
    tolerance: float

    def holds(self, ctx: Context) -> bool:
        error = ctx.mission.tasks[self.task].goal_error(ctx.mission, ctx.points, ctx.sensed)
        return error is not None and error <= self.tolerance

    def problems(self, mission):
        spec = mission.tasks.get(self.task)
        targeted = [name for name, s in mission.tasks.items() if s.has_goal]
        yield (
            ("reached", "task"),
            spec is not None and spec.has_goal,
            f"expected the name of a task with a target (move_to_goal), found {self.task!r}{near(self.task, targeted)}",
        )


@dataclass
class Timer(Kind):
    """``seconds`` [s] since the state was entered."""

    seconds: float

    def holds(self, ctx: Context) -> bool:
        return ctx.t - ctx.entered >= self.seconds - 1e-12


@dataclass
class _OfTheBall(Kind):
    """A condition on the (true) ball: it needs ``world.ball`` and the parts of the world in ``needs``."""

    value: bool
    key: ClassVar[str] = ""
    needs: ClassVar[tuple[str, ...]] = ("ball",)

    def problems(self, mission):
        w = mission.world
        met = all(getattr(w, part) is not None for part in self.needs)
        yield (self.key,), met, "needs " + " and ".join(f"world.{part}" for part in self.needs)


@dataclass
class BallInGoal(_OfTheBall):
    """The ball in the goal's mouth, or (``value`` false) not."""

    key: ClassVar[str] = "ball_in_goal"
    needs: ClassVar[tuple[str, ...]] = ("ball", "goal")

    def holds(self, ctx: Context) -> bool:
        return ctx.ball.in_goal == self.value


@dataclass
class BallOutOfField(_OfTheBall):
    """The ball outside the field, or (``value`` false) inside it."""

    key: ClassVar[str] = "ball_out_of_field"
    needs: ClassVar[tuple[str, ...]] = ("ball", "field")

    def holds(self, ctx: Context) -> bool:
        f = ctx.mission.world.field
        x, y = ctx.ball.position
        return (not (f.x_min <= x <= f.x_max and f.y_min <= y <= f.y_max)) == self.value


@dataclass
class BallStopped(_OfTheBall):
    """The ball slower than ``world.ball.stopped_speed``, or (``value`` false) not."""

    key: ClassVar[str] = "ball_stopped"

    def holds(self, ctx: Context) -> bool:
        return (ctx.ball.speed < ctx.mission.world.ball.stopped_speed) == self.value


@dataclass
class _Several(Kind):
    """Conditions combined; their problems are under ``key`` in the file."""

    parts: list[Kind]
    key: ClassVar[str] = ""

    def problems(self, mission):
        for i, c in enumerate(self.parts):
            for path, ok, message in c.problems(mission):
                yield (self.key, i, *path), ok, message


@dataclass
class All(_Several):
    """Every one of ``parts``."""

    key: ClassVar[str] = "all"

    def holds(self, ctx: Context) -> bool:
        return all(c.holds(ctx) for c in self.parts)


@dataclass
class AnyOf(_Several):
    """At least one of ``parts`` (a file's ``any``)."""

    key: ClassVar[str] = "any"

    def holds(self, ctx: Context) -> bool:
        return any(c.holds(ctx) for c in self.parts)


@dataclass
class Not(Kind):
    """Not ``part`` (a file's ``not``)."""

    part: Kind

    def holds(self, ctx: Context) -> bool:
        return not self.part.holds(ctx)

    def problems(self, mission):
        for path, ok, message in self.part.problems(mission):
            yield ("not", *path), ok, message


def condition(spec: Any) -> Kind:
    """The condition object of a mission file's ``when`` (``hqp.mission.schema.Condition``)."""
    if spec.reached is not None:
        return Reached(spec.reached.task, spec.reached.tolerance)
    if spec.timer is not None:
        return Timer(spec.timer)
    if spec.ball_in_goal is not None:
        return BallInGoal(spec.ball_in_goal)
    if spec.ball_out_of_field is not None:
        return BallOutOfField(spec.ball_out_of_field)
    if spec.ball_stopped is not None:
        return BallStopped(spec.ball_stopped)
    if spec.all is not None:
        return All([condition(c) for c in spec.all])
    if spec.any is not None:
        return AnyOf([condition(c) for c in spec.any])
    return Not(condition(spec.not_))
