"""The simulator that runs missions: robot, ball, sensors, link, supervisor, coordination."""

from __future__ import annotations

from typing import Any

__all__ = ["Simulation", "TeamSimulation", "TeamTrace", "Trace", "outputs_for", "simulation_for"]


def simulation_for(mission: Any, **options: Any) -> Any:
    """The simulator for ``mission``: :class:`Simulation` for one robot, :class:`TeamSimulation` for a team."""
    if getattr(mission, "irsim", None) is not None:  # an IR-SIM mission with tasks (IrsimTeamMissionSpec)
        from .irsim_team import IrsimTeamSimulation

        return IrsimTeamSimulation(mission, **options)
    if getattr(mission.simulation, "engine", "hqp") == "irsim":
        from .irsim_run import IrsimSimulation

        return IrsimSimulation(mission, **options)
    if mission.team is not None:
        from .team import TeamSimulation

        return TeamSimulation(mission, **options)
    from .runner import Simulation

    return Simulation(mission, **options)


def outputs_for(mission: Any) -> Any:
    """The module writing ``mission``'s outputs (``TrajectoryWriter``, ``figure``, ``animation``)."""
    if getattr(mission.simulation, "engine", "hqp") == "irsim":
        from . import irsim_outputs

        return irsim_outputs
    if mission.team is not None:
        from . import team_outputs

        return team_outputs
    from . import outputs

    return outputs


def __getattr__(name: str) -> Any:
    # lazy, so that the mission schema can read hqp.sim.robot_models' registry without a cycle
    if name in ("Simulation", "Trace"):
        from . import runner

        return getattr(runner, name)
    if name in ("TeamSimulation", "TeamTrace"):
        from . import team

        return getattr(team, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
