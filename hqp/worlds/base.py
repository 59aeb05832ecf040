"""The world protocol (:class:`World`), what it shows (:class:`Sensed`, :class:`Row`) and the registry of worlds.

A world holds the robots' true state and whatever else moves (a ball, IR-SIM's own
objects). The simulation loop (:mod:`hqp.sim.loop`) asks it every control step for what
the controller senses (:meth:`World.sense`), hands it the robots' commands
(:meth:`World.send`), records its true row (:meth:`World.row`) and lets it move on
(:meth:`World.advance`). A world knows nothing of tasks, stacks or QPs.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: the worlds by the engine name a mission's ``simulation.engine`` gives
WORLDS: dict[str, Callable[[Any, int], World]] = {}


def register(engine: str) -> Callable[[type[World]], type[World]]:
    """A class decorator adding a world for missions whose ``simulation.engine`` is ``engine``."""

    def add(cls: type[World]) -> type[World]:
        if engine in WORLDS and WORLDS[engine] is not cls:
            raise ValueError(f"world engine {engine!r} is registered twice ({WORLDS[engine]}, {cls})")
        WORLDS[engine] = cls
        return cls

    return add


@dataclass
class Sensed:
    """What the controller knows at one step (measured, not true)."""

    t: float  #: [s]
    poses: Array  #: (N, 3) each robot's measured pose [m, m, rad]
    ball: Array | None = None  #: the ball's measured position [m]
    scans: list[Array] | None = None  #: per robot, its LiDAR's returns in the world frame [m], (k, 2) each
    goals: Array | None = None  #: (N, 2) each robot's own goal [m], where the world gives robots goals


@dataclass
class Row:
    """What a world shows of one step for the trace: the true values, not the sensed ones."""

    t: float  #: [s]
    pose: Array  #: (N, 3) [m, m, rad]
    point: Array  #: (N, 2) the controlled points [m]
    command: Array  #: (N, 2) what each robot executes [m/s, rad/s]
    ball: Array | None = None  #: the ball's position [m]


class World(ABC):
    """A world of ``names`` robots, stepped every ``dt`` [s] for ``steps`` steps (module docstring).

    Attributes:
        names: the robots' names, in the order of every per-robot array.
        radii: their body radii [m].
        dt: the control step [s].
        steps: the steps after the first (the run has ``steps + 1`` rows).
        timed: whether the loop times :meth:`advance` (the trace's ``world_step_times``:
            a world whose own step is worth comparing with the controller's).
        judges: whether :meth:`flags` is the world's verdict on arrivals and collisions
            (the summary then reports it); a world without contacts says nothing.
        Options: a pydantic model of the world's own settings, ``simulation.options`` in a
            mission file (checked when the file is loaded), or ``None``.

    """

    names: list[str]
    radii: list[float]
    dt: float
    steps: int
    timed: bool = False
    judges: bool = False
    Options: Any = None

    @abstractmethod
    def sense(self, t: float) -> Sensed:
        """What the controller senses at ``t``."""

    @abstractmethod
    def send(self, t: float, commands: list[Array], *, last: bool) -> None:
        """The robots' commands of the step at ``t`` (``last``: the run's last step, the world will not move on)."""

    @abstractmethod
    def row(self, t: float) -> Row:
        """The true state at ``t`` for the trace (after :meth:`send`: what the robots execute)."""

    @abstractmethod
    def advance(self, t: float) -> None:
        """Move from ``t`` to ``t + dt``."""

    def truth(self) -> Any:
        """What the supervisor may read of the true world (a ball's state); ``None`` by default."""
        return None

    def kicks(self) -> list[float]:
        """The times of the ball's kicks so far [s] (a world with a ball); none by default."""
        return []

    def flags(self) -> tuple[list[str], list[str]]:
        """The robots that have arrived and those in a collision, by the world's own judgement (none by default)."""
        return [], []

    @staticmethod  # noqa: B027 (optional: most worlds take any simulation section)
    def check(simulation: Any) -> None:
        """Raise a ``ValueError`` where the mission's ``simulation`` section does not suit this world (at load)."""

    def report(self) -> dict:
        """What the world alone can tell of the run, for ``summary.json``'s ``world`` section (nothing by default)."""
        return {}

    def close(self) -> None:  # noqa: B027 (optional: most worlds hold nothing to release)
        """Release what the world holds (an IR-SIM environment); nothing by default."""


def engine_of(mission: Any) -> str:
    """The world a mission runs in: ``simulation.engine`` (an IR-SIM mission with tasks is IR-SIM's)."""
    if getattr(mission, "irsim", None) is not None:
        return "irsim"
    return getattr(mission.simulation, "engine", "hqp")


#: the modules of the worlds shipped, imported when a mission first names their engine
BUILT_IN = {"hqp": "kinematic", "irsim": "irsim", "mujoco": "mujoco"}
#: what a shipped world needs installed: ``(module, the extra that brings it)``
NEEDS = {"irsim": ("irsim", "irsim"), "mujoco": ("mujoco", "mujoco")}


def engines() -> list[str]:
    """Every engine a mission may name: the shipped worlds', the registered ones, the plug-ins' (:mod:`hqp.plugins`)."""
    from .. import plugins

    return sorted({*BUILT_IN, *WORLDS, *plugins.names("hqp.worlds")})


def check_engine(mission: Any) -> None:
    """An :class:`~hqp.InputError` when the mission's world is unknown or needs an extra that is not installed."""
    from ..errors import InputError

    engine = engine_of(mission)
    if engine not in engines():
        raise InputError(f"simulation.engine: no world {engine!r}; known: {', '.join(engines())}")
    if engine in NEEDS and not _installed(NEEDS[engine][0]):
        extra = NEEDS[engine][1]
        raise InputError(
            f"simulation.engine {engine}: the world needs the {extra!r} extra: pip install 'hqp-control[{extra}]'"
        )


def _installed(module: str) -> bool:
    """Whether ``module`` can be imported (a finder that refuses it counts as not installed)."""
    from importlib.util import find_spec

    try:
        return find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def world_class(engine: str) -> Callable[[Any, int], World]:
    """The world registered for ``engine``: a shipped one's module or the plug-ins imported when first asked."""
    from importlib import import_module

    from .. import plugins

    if engine not in WORLDS and engine in BUILT_IN:
        import_module(f"hqp.worlds.{BUILT_IN[engine]}")
    if engine not in WORLDS:
        plugins.load("hqp.worlds")
    return WORLDS[engine]


def world_for(mission: Any, seed: int) -> World:
    """The world of ``mission``'s engine (:func:`engine_of`), seeded."""
    return world_class(engine_of(mission))(mission, seed)
