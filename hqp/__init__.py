"""hqp — task-priority control of robots: hierarchical QPs solved level by level.

The paper's null-space-based behavioural (NSB) control (Antonelli, Arrichiello,
Chiaverini 2008) is the equality special case; the layered and motor-schema
schemes are recovered through level weights.

>>> import numpy as np, hqp
>>> levels = [hqp.Level(A=[1.0, 0.0], b=[1.0]), hqp.Level(A=np.eye(2), b=[0.0, 2.0])]
>>> hqp.solve(levels, method="strict").u
array([1., 2.])
"""

from importlib import import_module
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # what the names are, for type checkers and editors (at run time: on first use, below)
    from .backends import DEFAULT_SOLVER, installed_solvers
    from .controller import Controller, solve_tasks
    from .errors import (
        AccuracyWarning,
        HQPError,
        InfeasibleError,
        InputError,
        SolverError,
        SolverNotFound,
        WorldError,
    )
    from .level import Level
    from .solution import LevelReport, Recovery, Solution, Status
    from .solver import METHODS, HierarchySolver, solve

#: each public name and the module it lives in, imported on first use (PEP 562): ``python -m hqp``
#: installs its stop-signal handlers before numpy and scipy load, and ``import hqp.stopping``
#: costs nothing
_PUBLIC = {
    "DEFAULT_SOLVER": "backends",
    "installed_solvers": "backends",
    "Controller": "controller",
    "solve_tasks": "controller",
    **dict.fromkeys(
        ("AccuracyWarning", "HQPError", "InfeasibleError", "InputError", "SolverError", "SolverNotFound", "WorldError"),
        "errors",
    ),
    "Level": "level",
    **dict.fromkeys(("LevelReport", "Recovery", "Solution", "Status"), "solution"),
    **dict.fromkeys(("METHODS", "HierarchySolver", "solve"), "solver"),
}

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
    """A public name's module on first use; ``hqp.bench`` (the benchmarks) too."""
    if name in _PUBLIC:
        value = getattr(import_module(f".{_PUBLIC[name]}", __name__), name)
        globals()[name] = value  # found once
        return value
    if name == "bench":
        return import_module(".bench", __name__)
    raise AttributeError(f"module 'hqp' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
