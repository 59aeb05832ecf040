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
    """The hard constraints (bounds and ``G u <= h`` under every level) admit no ``u``.

    Attributes:
        rows: indices of the hard rows ``G u <= h`` that conflict (a Farkas certificate's support).
        bounds: the bounds in the conflict, as ``"lb[i]"`` / ``"ub[i]"``.
        violation: the least total violation any ``u`` leaves (> 0).

    """

    def __init__(
        self, message: str, *, rows: tuple[int, ...] = (), bounds: tuple[str, ...] = (), violation: float = 0.0
    ) -> None:
        self.rows = rows
        self.bounds = bounds
        self.violation = violation
        super().__init__(message)


class WorldError(HQPError):
    """A world could not go on (a physics engine gone unstable): the run stops there, and says why."""


class SolverError(HQPError):
    """Every attempt to solve one level failed, though its hard constraints are feasible; no ``u``.

    Attributes:
        level: index of the failing level (0 = highest priority), or ``None`` for
            a single-QP method.
        level_name: the level's name.
        solver: name of the back-end the solver was made with.
        status: that back-end's own status text.
        attempts: every attempt made, each ``"what: outcome"``, in order.

    """

    def __init__(
        self,
        message: str,
        *,
        level: int | None,
        level_name: str | None,
        solver: str,
        status: str,
        attempts: tuple[str, ...] = (),
    ) -> None:
        self.level = level
        self.level_name = level_name
        self.solver = solver
        self.status = status
        self.attempts = attempts
        super().__init__(message)


class AccuracyWarning(UserWarning):
    """A back-end whose answers are not held to the cascade's accuracy guarantee was chosen.

    Raised (as a warning) when a solver is made with ``"daqp_hierarchical"``: DAQP's own
    soft-constraint hierarchy is not the lexicographic least squares wherever a level's
    inequality rows conflict (docs/engine.md measures how often and by how much).
    """


def not_finite(method: str, solver: str) -> SolverError:
    """The error of an answer with a NaN or an infinity in it: such a ``u`` is never handed on."""
    return SolverError(
        f"method {method!r}: u is not finite (rows so large or small that their products overflow); no u is returned",
        level=None,
        level_name=None,
        solver=solver,
        status="not finite",
    )
