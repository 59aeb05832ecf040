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
        from . import team_outputs

        return team_outputs
    from . import outputs

    return outputs
