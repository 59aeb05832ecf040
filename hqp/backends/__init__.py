"""QP back-ends: direct paths for the hot ones, qpsolvers for the rest, and DAQP's native hierarchy.

Names are qpsolvers' names. ``"daqp"``, ``"proxqp"``, ``"osqp"`` and ``"quadprog"``
take the direct path; ``"qpsolvers:NAME"`` forces the qpsolvers path for any
installed qpsolvers back-end; other qpsolvers names (``"clarabel"``, ``"piqp"``,
``"highs"``, ...) go through qpsolvers. ``"daqp_hierarchical"`` is DAQP's own
lexicographic mode (one call for the whole hierarchy), usable with ``method="hqp"``.
"""

from __future__ import annotations

import importlib.util
from functools import cache
from typing import Any

import numpy as np

from ..errors import InputError, SolverNotFound
from .base import QP, Backend, Preset, QPResult
from .direct import DaqpBackend, OsqpBackend, ProxqpBackend, QuadprogBackend
from .generic import QpsolversBackend
from .presets import ACCURACIES, PRESETS, preset_for

__all__ = [
    "ACCURACIES",
    "DEFAULT_SOLVER",
    "HIERARCHICAL",
    "PRESETS",
    "QP",
    "Backend",
    "Preset",
    "QPResult",
    "installed_solvers",
    "make_backend",
    "resolve",
]

#: default back-end: measured fastest on the small dense QPs of control loops,
#: an exact active-set method, and a light dependency installed with the package
DEFAULT_SOLVER = "daqp"
#: DAQP's native hierarchical mode
HIERARCHICAL = "daqp_hierarchical"

_DIRECT: dict[str, tuple[type[Backend], str]] = {
    "daqp": (DaqpBackend, "daqp"),
    "quadprog": (QuadprogBackend, "quadprog"),
    "proxqp": (ProxqpBackend, "proxsuite"),
    "osqp": (OsqpBackend, "osqp"),
}


@cache
def _qpsolvers_available() -> tuple[str, ...]:
    import qpsolvers

    return tuple(sorted(qpsolvers.available_solvers))


@cache
def _module_present(module: str) -> bool:
    return importlib.util.find_spec(module) is not None


def installed_solvers() -> list[str]:
    """Every ``solver=`` name that works on this machine."""
    names = [name for name, (_, mod) in _DIRECT.items() if _module_present(mod)]
    if _module_present("daqp"):
        names.append(HIERARCHICAL)
    names += [s for s in _qpsolvers_available() if s not in _DIRECT]
    names += [f"qpsolvers:{s}" for s in _qpsolvers_available()]
    return names


def resolve(solver: str | Backend) -> tuple[str, str]:
    """``(path, qpsolvers_name)`` with path ``"direct"``, ``"qpsolvers"`` or ``"hierarchical"``.

    A :class:`Backend` instance (a back-end of the caller's own) takes the direct path.
    """
    if isinstance(solver, Backend):
        return "direct", solver.name
    if not isinstance(solver, str):
        raise InputError(f"solver must be a string (a qpsolvers name), got {type(solver).__name__}")
    if solver == HIERARCHICAL and _module_present("daqp"):
        return "hierarchical", "daqp"
    if solver in _DIRECT and _module_present(_DIRECT[solver][1]):
        return "direct", solver
    name = solver.removeprefix("qpsolvers:")
    if name in _qpsolvers_available():
        return "qpsolvers", name
    raise SolverNotFound(solver, installed_solvers())


def make_backend(solver: str | Backend, accuracy: str, settings: dict[str, Any]) -> tuple[Backend, Preset]:
    """A fresh back-end for ``solver`` whose settings are the preset's, updated by ``settings``.

    A :class:`Backend` instance is used as it is, with the preset of its ``name``
    when that is a known back-end's (else a tolerance of 1e-6); ``settings`` are
    then refused, they belong to the instance.
    """
    if accuracy not in ACCURACIES:
        raise InputError(f"accuracy must be one of {', '.join(ACCURACIES)}, got {accuracy!r}")
    if isinstance(solver, Backend):
        if settings:
            raise InputError(f"solver settings {sorted(settings)} given with a back-end instance: set them on it")
        return solver, preset_for(solver.name, accuracy)
    path, name = resolve(solver)
    preset = preset_for(name, accuracy, path=path)
    merged = {**preset.settings, **settings}
    if path == "qpsolvers":
        backend: Backend = QpsolversBackend(name, merged)
    elif path == "hierarchical":
        backend = DaqpBackend(merged)
    else:
        backend = _DIRECT[name][0](merged)
    if settings:
        _check_settings(backend, settings)
    return backend, preset


#: a one-variable QP a back-end must solve with the settings it was given (min x^2/2, x <= 1)
_PROBE = QP(P=np.eye(1), q=np.zeros(1), G=np.ones((1, 1)), h=np.ones(1))


def _check_settings(backend: Backend, settings: dict[str, Any]) -> None:
    """The user's ``settings`` refused where the back-end refuses them (asked on a one-variable QP, once).

    A back-end raises on a setting it does not know (DAQP a ``TypeError``, OSQP a
    ``ValueError``, Clarabel through qpsolvers an ``AttributeError`` that qpsolvers reports
    as a miss); left to the solve, that would be a miss the recovery answers with another
    back-end. A back-end that ignores what it does not know (PIQP and HiGHS through
    qpsolvers) cannot be asked: its settings pass as given.
    """
    try:
        result = backend.solve(_PROBE)
    except (TypeError, ValueError, AttributeError) as exc:
        result = None
        why = f"{type(exc).__name__}: {exc}"
    else:
        why = result.status
    if result is None or not result.found:
        raise InputError(f"solver settings {sorted(settings)}: back-end {backend.name!r} refused them ({why})")
