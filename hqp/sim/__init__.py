"""The simulator that runs missions: one loop (:mod:`hqp.sim.loop`) over a world and a control.

:class:`Simulation` runs any mission — one robot, a team, an IR-SIM world — and fills a
:class:`Trace` (every array over the robots: a single robot is a team of one);
:func:`outputs_for` names the module that writes that mission's files and figures.
"""

from __future__ import annotations

from typing import Any

from .loop import Simulation
from .trace import RobotTrace, RunFailed, Trace

__all__ = ["RobotTrace", "RunFailed", "Simulation", "Trace", "outputs_for", "simulation_for"]


def simulation_for(mission: Any, **options: Any) -> Simulation:
    """The simulation of ``mission`` (``seed``, ``coordination``, ``solver``: overrides of the file's)."""
    return Simulation(mission, **options)


def outputs_for(mission: Any) -> Any:
    """The module writing ``mission``'s outputs (``results``, ``trajectory_writer``, ``figure``, ``animation``)."""
    from ..worlds import engine_of

    if engine_of(mission) == "irsim" and getattr(mission, "tasks", None) is None:  # the built-in hierarchy's
        from . import irsim_outputs

        return irsim_outputs
    if mission.team is not None:
        from . import team_outputs as kind
    else:
        from . import outputs as kind
    if engine_of(mission) == "mujoco":
        return RenderedOutputs(kind)
    return kind


class RenderedOutputs:
    """A mission kind's outputs (``kind``) with the GIF rendered by MuJoCo (:mod:`hqp.sim.mujoco_animation`)."""

    def __init__(self, kind: Any) -> None:
        self.kind = kind

    def __getattr__(self, name: str) -> Any:
        return getattr(self.kind, name)

    @staticmethod
    def animation(mission: Any, trace: Trace, path: Any, fps: int = 5) -> None:
        from .mujoco_animation import animation

        animation(mission, trace, path, fps)
