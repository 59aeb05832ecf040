r"""The small cascade (:mod:`hqp.methods.small_cascade`) compiled: the same steps in C, on DAQP's C API.

The Python module's arithmetic on two or three numbers costs some hundred microseconds
a solve, four times DAQP's own work through ``daqp.solve``. The extension
``hqp.methods._small_cascade`` (``hqp/_native/small_cascade.c``) runs the same cascade
in C and calls ``daqp_quadprog`` of DAQP 0.11's C sources (``hqp/_native/daqp``, MIT),
built with the package when a C compiler is there (an optional build: without one the
install succeeds and the Python small cascade answers, :data:`STATUS` says why).

The same math as the Python module, step by step (the module docstring of
:mod:`hqp.methods.small_cascade`), for more hierarchies (:func:`compiled_fits`): up to
:data:`COMPILED_UP_TO` inputs and rows, and hard rows :math:`G u \le h` under every level
(unit rows, as the general cascade holds them: as they are at the first level, their sides
moved onto ``u`` where ``u`` meets them only within the tolerance after, checked at the
end). The level QPs, DAQP's exit flags accepted (1 and 4),
the certificate's bound against the preset's gap, every side within
:data:`~hqp.methods.attempts.EXACT`. A level DAQP misses (it calls a feasible level QP
infeasible on a nearly singular Hessian, or cycles) is asked again with DAQP's retry
settings, the first step of :mod:`hqp.methods.attempts`' recovery, and recorded in
``Solution.recovered`` as that step is (:class:`Retry`); anything else declines and the
general cascade solves the hierarchy from its start (``Solution.cascade`` says so). One difference in
how, not what: a null space of several rows is taken from a Householder QR with column
pivoting instead of LAPACK's SVD, an orthonormal basis of the same space (the levels below
see the same freedom; their costs agree to the tolerance, ``tests/test_compiled_cascade.py``).
"""

from __future__ import annotations

import os
from functools import partial
from typing import Any, NamedTuple

import numpy as np

from ..backends.direct import DaqpBackend
from ..errors import InputError
from ..level import Level
from ..problem import Hierarchy, row_scale
from ..solution import SMALL_COMPILED, Recovery, Solution, Status
from .attempts import EXACT, _variants
from .cascade import MET, PRUNE, VIOLATED, CascadeResult
from .small_cascade import _FAR

#: the extension's code of a level whose point DAQP found but the certificate did not accept (no DAQP exit flag)
NOT_CERTIFIED = 100


try:
    from . import _small_cascade as _native
except ImportError as exc:  # not built (no C compiler at install): the Python small cascade answers
    _native = None
    #: why the compiled cascade is not used, or ``"built"``
    STATUS = f"not built ({exc}); the Python small cascade answers"
else:
    _compiled_in = _native.constants()
    _ours = {"EXACT": EXACT, "PRUNE": PRUNE, "VIOLATED": VIOLATED, "FAR": _FAR, "NOT_CERTIFIED": NOT_CERTIFIED}
    if _compiled_in != _ours:  # an extension built from other sources than these modules: not used
        _native = None
        STATUS = f"built with other tolerances ({_compiled_in} against {_ours}): not used; rebuild the package"
    else:
        STATUS = "built"

#: the most inputs, rows of each kind a level and hard rows the compiled cascade takes, the measured crossover.
#: On ``hqp bench``'s random hierarchies (hqp.bench.problems.random_problem, 12 a size, depths 2-6) the general
#: cascade took 33x its time at 10 inputs (median), 13x at 20, 5.2x at 32, 2.2x at 50, 1.5x at 64 (AMD EPYC, one
#: BLAS thread, 2026-12-21). Since the C's independent sums run side by side (the same day, later; seeds 500-502,
#: interleaved): the compiled cascade took 0.64x the general cascade's time at 80 inputs (median; 0.50-0.81),
#: 0.83x at 100 (0.73-1.06), 0.97x at 128 (0.64-1.15) and 1.13x at 160 (1.01-1.46: BLAS's products win there)
COMPILED_UP_TO = 100


def compiled_fits(hierarchy: Hierarchy) -> bool:
    """The hierarchy is one the compiled cascade takes: dense rows, at most :data:`COMPILED_UP_TO` of everything.

    More than the Python small cascade (:func:`hqp.methods.small_cascade.fits`): larger, and with hard rows.
    """
    G = hierarchy.G
    if hierarchy.n > COMPILED_UP_TO or (G is not None and (type(G) is not np.ndarray or G.shape[0] > COMPILED_UP_TO)):
        return False
    for level in hierarchy.levels:  # a loop: all() over a generator costs a frame a call
        if level.m > COMPILED_UP_TO or level.p > COMPILED_UP_TO or level.is_sparse:
            return False
    return True


class View(NamedTuple):
    """A hierarchy as the extension reads it: each level's arrays and the factors its rows are read scaled by."""

    levels: tuple[tuple, ...]  #: ``(A, b, wa, G, h, wg)`` a level
    scales: tuple[float, ...] | None  #: :meth:`hqp.problem.Hierarchy.row_scales` (``None``: all 1)


def compiled_view(hierarchy: Hierarchy) -> View | None:
    """The :class:`View` of a hierarchy :func:`compiled_fits` takes; ``None`` for one it does not.

    One pass over the levels, each level's part made once and kept on it (a control loop's
    levels are solved again; a new level costs its part once).
    """
    if not compiled_fits(hierarchy):
        return None
    rows, scales = [], None
    for k, level in enumerate(hierarchy.levels):  # a loop: all() over a generator costs a frame a call
        part = level.__dict__.get("_compiled")
        if part is None:
            part = level.__dict__["_compiled"] = _part(level)
        rows.append(part[0])
        if part[1] != 1.0 and scales is None:
            scales = [1.0] * len(hierarchy.levels)
        if scales is not None:
            scales[k] = part[1]
    return View(tuple(rows), None if scales is None else tuple(scales))


def _part(level: Level) -> tuple[tuple, float]:
    """A level's part of a :class:`View`: its arrays and its row scale."""
    wa, wg = level.weights()
    return (level.A, level.b, wa, level.G, level.h, wg), row_scale(level)


#: what :func:`solve_compiled_cascade` returns for rows it cannot read in place (not C-contiguous float64, or not
#: of the level's sizes)
UNREADABLE = "unreadable"

#: the labels of the extension's codes a level: not reached (no freedom left), met where it starts, solved
_USED = (None, MET, "daqp")


def available() -> bool:
    """Whether the compiled small cascade is built and can be used (:data:`STATUS` says why not)."""
    return _native is not None


def wanted() -> bool:
    """``HQP_COMPILED``: ``1`` (or unset) uses the compiled small cascade where it is built, ``0`` the Python one.

    Read when a :class:`hqp.HierarchySolver` is made (to compare the two, or to rule the C out).
    """
    value = os.environ.get("HQP_COMPILED", "1").strip()
    if value not in ("0", "1"):
        raise InputError(f"HQP_COMPILED: expected 0 or 1, found {value!r}")
    return value == "1"


def compiled_settings(settings: dict[str, Any]) -> Any | None:
    """DAQP's ``settings`` (the back-end's keyword settings) made once for :func:`solve_compiled_cascade`.

    ``None`` when the extension is not built, or a setting is not one of DAQP's C settings
    (the Python small cascade then takes them as ``daqp.solve`` does).
    """
    if _native is None:
        return None
    try:
        return _native.settings(dict(settings))
    except (KeyError, TypeError, ValueError):
        return None


class Retry(NamedTuple):
    """DAQP's retry of a level it missed (:mod:`hqp.methods.attempts`' first recovery), as the C cascade asks it."""

    settings: Any  #: the back-end's settings with its retry settings, for the extension (:func:`compiled_settings`)
    label: str  #: the attempt, as the general cascade's recovery names it (``"daqp with eps_prox=..."``)
    backend: str  #: the back-end's name, for the failed attempt (``"daqp: infeasible"``)


def compiled_retry(backend: Any) -> Retry | None:
    """The :class:`Retry` of ``backend`` (a DAQP back-end): its first retry settings, ``None`` when it has none.

    The same attempt, with the same label, as the general cascade's recovery tries after
    the back-end's own miss (:func:`hqp.methods.attempts._variants`).
    """
    variants = _variants(backend, None)
    next(variants)  # the back-end as made: the first attempt
    for label, variant in variants:
        settings = compiled_settings(variant.settings)
        return None if settings is None else Retry(settings, label, backend.name)
    return None


class Reply(NamedTuple):
    """How :func:`solve_levels` answers a solver's hierarchy: an :class:`hqp.Solution` the extension makes.

    As ``Solution`` is made on the general path (no ``__init__``: its fields set on the new
    object, the others left at their class defaults): a copy of ``fields`` with the values of
    ``u``, ``inputs`` (the levels, a tuple), ``optimised``, ``level_solvers`` (``labels`` of
    each level's code), ``iterations``, ``solve_time`` and, where a level was retried,
    ``recovered`` (``recoveries(retried, inputs)``). ``build_time`` is the caller's to set:
    only it knows when the solve began. Against building the :data:`Answer` tuple and then the
    ``Solution`` in Python: 35.5k instructions a solve at 2 inputs → 30.2k, and the time over
    DAQP's own 3.0× → 2.6× (docs/benchmark.md, 2026-12-21).
    """

    solution: type  #: hqp.Solution
    #: the fields every answer sets: the solver's (method, solver, status, cascade) and placeholders of the others
    fields: dict
    labels: tuple  #: Solution.level_solvers' entry of each code (_USED)
    recoveries: Any  #: (retried, inputs) -> the Recovery records (:func:`recoveries` with the solver's retry)


class Setup(NamedTuple):
    """What every solve hands the extension besides the hierarchy, made once a solver (:func:`compiled_setup`)."""

    settings: Any  #: DAQP's settings (:func:`compiled_settings`)
    retry: Any  #: DAQP's retry settings (:attr:`Retry.settings`); ``None``: a level DAQP misses declines
    tolerance: float  #: the preset's
    gap: float  #: the preset's certificate gap
    epsilon: float  #: the regularisation, also the certificate's lower bound of every Hessian
    rcond: float  #: the rank test's
    reply: Reply | None = None  #: solve_levels' answer a Solution (:class:`Reply`); None: the :data:`Answer`


def compiled_setup(
    settings: Any,
    tolerance: float,
    gap: float,
    *,
    epsilon: float,
    rcond: float,
    retry: Retry | None = None,
    solver: str | None = None,
) -> Setup:
    """A solver's :class:`Setup`: ``settings`` from :func:`compiled_settings`, ``retry`` :func:`compiled_retry`'s.

    With ``solver`` (the back-end's name), :func:`solve_levels` answers an :class:`hqp.Solution`
    of that solver (:class:`Reply`); without, the extension's :data:`Answer`.
    """
    retried = None if retry is None else retry.settings
    reply = None
    if solver is not None:
        fields = {  # in the dataclass's order; the extension replaces the values of u ... solve_time
            "u": None,
            "method": "hqp",
            "solver": solver,
            "status": Status.OPTIMAL,
            "inputs": (),
            "optimised": [],
            "build_time": 0.0,
            "solve_time": 0.0,
            "iterations": 0,
            "level_solvers": (),
            "cascade": SMALL_COMPILED,
        }
        reply = Reply(Solution, fields, _USED, partial(recoveries, retry=retry))
    return Setup(settings, retried, float(tolerance), float(gap), float(epsilon), float(rcond), reply)


#: The extension's answer: ``(u, codes, solve_time, iterations, retried)``; ``codes`` one byte a level (a
#: label of :func:`labels`), ``solve_time`` [s] DAQP's own, ``retried`` ``(level, DAQP's first exit flag)`` for each
#: level the retry answered, or ``None`` (:func:`recoveries`).
Answer = tuple


def solve_compiled_cascade(
    hierarchy: Hierarchy,
    settings: Any,
    tolerance: float,
    gap: float,
    *,
    epsilon: float,
    rcond: float,
    view: View | None = None,
    retry: Retry | None = None,
) -> CascadeResult | Declined | str:
    """:func:`hqp.methods.small_cascade.solve_small_cascade` in C; :class:`Declined` when it declines.

    Solves ``hierarchy.well_scaled()`` (:meth:`hqp.problem.Hierarchy.well_scaled`) without
    making its levels: the extension reads each level's rows multiplied by its scale, a power
    of two (the same bits).

    :data:`UNREADABLE` when a level's arrays are not C-contiguous float64, or not of its
    sizes (a caller's :meth:`hqp.Level.from_arrays`): the Python small cascade then takes
    the hierarchy where it fits it, else the general cascade.

    ``settings``: from :func:`compiled_settings`; ``tolerance`` and ``gap``: the preset's;
    ``epsilon`` the regularisation, also the certificate's lower bound of every Hessian;
    ``rcond`` the rank test's; ``view``: :func:`compiled_view`'s (made here when not given).
    ``retry``: a level DAQP misses is asked again so (:func:`compiled_retry`), and where
    that answers, ``recovered`` says so as the general cascade's recovery would; ``None``:
    a miss declines (``recover=False``). The hierarchy must be one :func:`compiled_fits` takes.
    """
    if view is None:
        view = compiled_view(hierarchy)
    hard = hierarchy.G is not None
    u = np.empty(hierarchy.n)
    bounded = hierarchy.bounds is not None
    setup = compiled_setup(settings, tolerance, gap, epsilon=epsilon, rcond=rcond, retry=retry)
    try:
        out = _native.solve(
            u,
            hierarchy.bounds.lower if bounded else None,  # both sides, +-inf where one is absent
            hierarchy.bounds.upper if bounded else None,
            hierarchy.G if hard else None,
            hierarchy.h if hard else None,
            view.levels,
            view.scales,
            setup,
        )
    except (TypeError, ValueError):
        return UNREADABLE
    if type(out) is str:
        return Declined(out)
    return result((u, *out), hierarchy.levels, retry)


def solve_levels(levels: Any, lb: Any, ub: Any, G: Any, h: Any, setup: Setup) -> Solution | Answer | Declined | None:
    """:meth:`hqp.HierarchySolver.solve`'s arguments solved by the compiled cascade where they lie.

    Where :func:`hqp.problem.build_hierarchy` would take them as they are and
    :func:`compiled_fits` the hierarchy: a list or tuple of :class:`hqp.Level`, dense
    ``float64`` rows, the bounds ``float64[n]`` arrays (both or neither, ``lb <= ub``, no NaN,
    an infinity only of a side's own sign), ``G``, ``h`` ``float64`` arrays (finite, or
    neither), all C-contiguous.
    The extension reads them in place and each level's rows multiplied by its
    :func:`~hqp.problem.row_scale` (the answer of :func:`solve_compiled_cascade` on the
    checked hierarchy, to the bit: ``tests/test_in_place.py``), without making the
    hierarchy, its levels' views or their scaled copies.

    A :class:`hqp.Solution` where ``setup`` has a :class:`Reply` (its ``build_time`` left to the
    caller), else the extension's :data:`Answer` (:func:`result` makes it a
    :class:`~hqp.methods.cascade.CascadeResult`); ``None`` for anything else — the caller then
    checks the arguments (and says what is wrong with them) and solves the hierarchy its usual
    way; :class:`Declined` where the cascade declined it.
    """
    out = _native.solve_levels(levels, lb, ub, G, h, Level, COMPILED_UP_TO, setup)
    if type(out) is str:
        return Declined(out)
    return out


def labels(codes: bytes) -> tuple[tuple[str | None, ...], tuple[bool, ...]]:
    """The levels' labels (:attr:`hqp.Solution.level_solvers`) and which were optimised, of the extension's codes."""
    known = _LABELS.get(codes)
    if known is None:
        used = tuple(_USED[c] for c in codes)
        known = _LABELS[codes] = (used, tuple(name is not None for name in used))
    return known


def recoveries(retried: list | None, levels: Any, retry: Retry | None) -> tuple[Recovery, ...]:
    """``retried`` (an :data:`Answer`'s) as :class:`~hqp.Recovery` records, as the general cascade's recovery would."""
    if not retried:
        return ()
    return tuple(
        Recovery(k, levels[k].name or f"level {k}", (f"{retry.backend}: {_missed(flag)}",), retry.label)
        for k, flag in retried
    )


def _missed(flag: int) -> str:
    """A level's first miss (DAQP's exit flag, or :data:`NOT_CERTIFIED`) as the general cascade's recovery says it."""
    return "optimality not certified" if flag == NOT_CERTIFIED else DaqpBackend.status(flag)


def result(answer: Answer, levels: Any, retry: Retry | None) -> CascadeResult:
    """The extension's :data:`Answer` as a :class:`~hqp.methods.cascade.CascadeResult`."""
    u, codes, solve_time, iterations, retried = answer
    used, optimised = labels(codes)
    return CascadeResult(u, list(optimised), used, recoveries(retried, levels, retry), solve_time, iterations, 0.0, ())


class Declined(NamedTuple):
    """The compiled cascade did not take the hierarchy as DAQP answered it: why (:attr:`hqp.Solution.declined`)."""

    reason: str


#: the levels' labels by the extension's codes (a control loop's hierarchy gives the same few, every step)
_LABELS: dict[bytes, tuple[tuple[str | None, ...], tuple[bool, ...]]] = {}
