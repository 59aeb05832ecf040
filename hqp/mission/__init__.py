"""Missions as files: the schema, the loader, and the simulator that runs them."""

from .loader import MissionError, Problem, load_mission, parse_mission
from .schema import MissionSpec

__all__ = ["MissionError", "MissionSpec", "Problem", "load_mission", "parse_mission"]
