"""hqp — task-priority control of robots: hierarchical QPs solved level by level.

The paper's null-space-based behavioural (NSB) control (Antonelli, Arrichiello,
Chiaverini 2008) is the equality special case; the layered and motor-schema
schemes are recovered through level weights.

>>> import numpy as np, hqp
>>> levels = [hqp.Level(A=[1.0, 0.0], b=[1.0]), hqp.Level(A=np.eye(2), b=[0.0, 2.0])]
>>> hqp.solve(levels, method="strict").u
array([1., 2.])
"""

from .backends import DEFAULT_SOLVER, installed_solvers
from .controller import Controller, solve_tasks
from .errors import AccuracyWarning, HQPError, InfeasibleError, InputError, SolverError, SolverNotFound, WorldError
from .level import Level
from .solution import LevelReport, Recovery, Solution, Status
from .solver import METHODS, HierarchySolver, solve

__all__ = [
    "DEFAULT_SOLVER",
    "METHODS",
    "AccuracyWarning",
    "Controller",
    "HQPError",
    "HierarchySolver",
    "InfeasibleError",
    "InputError",
    "Level",
    "LevelReport",
    "Recovery",
    "Solution",
    "SolverError",
    "SolverNotFound",
    "Status",
    "WorldError",
    "installed_solvers",
    "solve",
    "solve_tasks",
]
__version__ = "0.1.0"


def __getattr__(name: str):
    """``hqp.bench`` (the benchmarks) on first use: ``import hqp`` stays the engine's light import."""
    if name == "bench":
        import importlib

        return importlib.import_module(".bench", __name__)
    raise AttributeError(f"module 'hqp' has no attribute {name!r}")
