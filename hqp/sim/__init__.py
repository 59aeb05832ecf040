"""The simulator that runs missions: robot, ball, sensors, link, supervisor, coordination."""

from .runner import Simulation, Trace

__all__ = ["Simulation", "Trace"]
