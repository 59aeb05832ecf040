"""Exceptions of the :mod:`hqp` package.

Every error the package raises derives from :class:`HQPError`. Errors caused by
the caller's input also derive from :class:`ValueError`, so ``except ValueError``
catches them as Python users expect.
"""

from __future__ import annotations


class HQPError(Exception):
    """Root of every error raised by :mod:`hqp`."""


class InputError(HQPError, ValueError):
    """The problem given to :func:`hqp.solve` is malformed (shape, value, option)."""


class SolverNotFound(InputError):
    """The requested QP back-end is unknown or not installed."""

    def __init__(self, name: str, installed: list[str]) -> None:
        self.name = name
        self.installed = installed
        listed = ", ".join(installed) if installed else "none"
        super().__init__(
            f"solver {name!r} is not available; installed back-ends: {listed}. "
            "Install every back-end with: pip install 'hqp-control[solvers]'"
        )


class InfeasibleError(HQPError):
    """The hard constraints (bounds and ``G u <= h`` under every level) admit no ``u``."""


class SolverError(HQPError):
    """A QP back-end failed on one level; ``u`` is not returned.

    Attributes:
        level: index of the failing level (0 = highest priority), or ``None`` for
            a single-QP method.
        level_name: the level's name.
        solver: name of the back-end that failed.
        status: the back-end's own status text.

    """

    def __init__(self, message: str, *, level: int | None, level_name: str | None, solver: str, status: str) -> None:
        self.level = level
        self.level_name = level_name
        self.solver = solver
        self.status = status
        super().__init__(message)
