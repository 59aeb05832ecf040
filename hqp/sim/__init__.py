"""The simulator that runs missions: robot, ball, sensors, link, supervisor, coordination."""

from __future__ import annotations

from typing import Any

__all__ = ["Simulation", "Trace"]


def __getattr__(name: str) -> Any:
    # lazy, so that the mission schema can read hqp.sim.robot_models' registry without a cycle
    if name in __all__:
        from . import runner

        return getattr(runner, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
