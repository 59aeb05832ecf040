"""The entry points: :func:`solve` (one call) and :class:`HierarchySolver` (a control loop)."""

from __future__ import annotations

import os
import threading
import time
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import threads
from .backends import DEFAULT_SOLVER, HIERARCHICAL, Backend, make_backend, resolve
from .backends.direct import DaqpBackend
from .errors import AccuracyWarning, InputError, SolverError, not_finite
from .level import Level
from .linalg import RCOND, finite
from .methods.attempts import Attempts
from .methods.cascade import CascadeResult, solve_cascade
from .methods.closed_form import coupled_blocks, saturate, saturate_blocks, solve_nsb, solve_strict
from .methods.compiled_cascade import (
    UNREADABLE,
    Declined,
    Retry,
    Setup,
    compiled_fits,
    compiled_retry,
    compiled_settings,
    compiled_setup,
    solve_compiled_cascade,
    solve_levels,
    wanted,
)
from .methods.daqp_hierarchy import solve_daqp_hierarchy
from .methods.small_cascade import fits, solve_small_cascade
from .methods.weighted import solve_weighted_closed_form, weighted_qp
from .problem import Hierarchy, build_hierarchy
from .solution import (
    _OPTIMAL,
    DENSE,
    DENSE_AFTER_SMALL,
    DENSE_AFTER_SPARSE,
    SMALL,
    SMALL_COMPILED,
    SPARSE,
    Recovery,
    Solution,
    Status,
)

Array = NDArray[np.float64]

METHODS = ("nsb", "strict", "hqp", "weighted")
#: regularisation that keeps every QP strictly convex; its effect on a level's
#: cost is at most ``epsilon * |u|^2 / 2``, far below every back-end's tolerance
EPSILON = 1e-10

#: method 'hqp' takes the sparse cascade by default (structure='auto') from this many variables on,
#: when its rows have at most SPARSE_ROWS_UP_TO nonzeros on average: where it was faster here, on
#: team hierarchies and on random ones of controlled density (docs/benchmark.md, "Dense or sparse")
SPARSE_FROM = 100
SPARSE_ROWS_UP_TO = 8.0


def _check_options(method: str, solver: object, damping: object, rcond: object, saturation: str, structure: str):
    """A :class:`HierarchySolver`'s arguments that do not fit, each an :class:`~hqp.InputError` naming it."""
    if method not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if not (isinstance(damping, (int, float)) and np.isfinite(damping) and damping >= 0):
        raise InputError(f"damping must be a finite number >= 0, got {damping!r}")
    if not (isinstance(rcond, (int, float)) and 0 <= rcond < 1):
        raise InputError(f"rcond must be in [0, 1), got {rcond!r}")
    if saturation not in ("scale", "error"):
        raise InputError(f"saturation must be 'scale' or 'error', got {saturation!r}")
    if structure not in ("auto", "dense", "sparse"):
        raise InputError(f"structure must be 'auto', 'dense' or 'sparse', got {structure!r}")
    if structure == "sparse" and method != "hqp":
        raise InputError(f"structure='sparse' is a path of method 'hqp', got method {method!r}")
    if method in ("nsb", "strict") and solver is not None:
        raise InputError(f"method {method!r} is closed-form and takes no solver (got solver={solver!r})")
    if solver == HIERARCHICAL and method != "hqp":
        raise InputError(f"solver {HIERARCHICAL!r} solves a whole hierarchy: use it with method='hqp'")


#: method 'hqp''s routes (HierarchySolver._route): the sparse cascade, the compiled small cascade, the dense ones
_SPARSE, _COMPILED, _DENSE = "sparse", "compiled", "dense"
#: the routes that call no BLAS (the sparse kernels and PIQP's own, the compiled cascade's C loops): no thread limit
_NO_BLAS = (_SPARSE, _COMPILED)

#: Solution.declined where the compiled cascade could not read a level's arrays in place
UNREAD = "the compiled cascade could not read the rows in place (C-contiguous float64 of the level's sizes expected)"


class HierarchySolver:
    r"""Solves hierarchies again and again with the same method and back-end.

    Keeps the back-end's workspaces between calls (OSQP and ProxQP update their
    data and warm-start from the previous step), so a control loop should make one
    and call :meth:`solve` every step. One solver per thread: its workspaces are
    not shared safely.

    A QP the back-end misses is recovered (:mod:`hqp.methods.attempts`: a wider
    margin for the held rows, then the other installed exact back-ends) and the
    solution says so (:attr:`Solution.recovered`); an error is raised only when the
    hard constraints admit no ``u`` (:class:`InfeasibleError`, with the rows that
    conflict) or when every attempt failed (:class:`SolverError`, listing them).

    Args:
        method: ``"nsb"`` (paper Eq. 6), ``"strict"`` (lexicographic null-space
            recursion), ``"hqp"`` (cascade of QPs, inequalities anywhere) or
            ``"weighted"`` (one QP under the level weights, paper Eq. 9).
        solver: qpsolvers name of the QP back-end (``"daqp"``, ``"proxqp"``,
            ``"osqp"``, ``"quadprog"``, ``"clarabel"``, ...), ``"qpsolvers:NAME"``
            to force the qpsolvers path, ``"daqp_hierarchical"``, or an instance
            of :class:`hqp.backends.Backend` (a back-end of your own). ``None``
            means ``"daqp"`` for the QP methods (fastest here on small dense
            QPs, exact active set, installed with the package) and no back-end
            for the closed forms.
        accuracy: back-end preset, ``"default"``, ``"low"``, ``"mid"`` or ``"high"``.
        damping: :math:`\lambda \ge 0`; each level adds :math:`\lambda^2\|\Delta u\|^2`
            to its least squares (damped least squares: the damped
            pseudo-inverse in ``"nsb"``/``"strict"``).
        rcond: singular values below ``rcond * s_max`` count as zero.
        saturation: what the closed forms do with bounds ``lb``/``ub``: ``"scale"``
            shrinks ``u`` along its direction until it fits (the paper's
            saturation; needs ``lb <= 0 <= ub``), ``"error"`` refuses bounds.
        recover: ``False`` reports the back-end's first miss as a
            :class:`SolverError` instead of recovering (to measure a back-end as it is).
        fallbacks: the back-ends recovery tries after ``solver`` (names or
            instances), in order; ``None``: the installed ones of
            ``hqp.methods.attempts.FALLBACKS`` (daqp, quadprog, clarabel, proxqp, piqp).
        structure: method ``"hqp"`` only. ``"dense"``: the null-space cascade
            (:mod:`hqp.methods.cascade`); ``"sparse"``: the levels above held as
            sparse rows, each level a sparse QP for PIQP or Clarabel
            (:mod:`hqp.methods.sparse_cascade`, always at 1e-9); ``"auto"``: sparse
            from :data:`SPARSE_FROM` variables on for rows of at most
            :data:`SPARSE_ROWS_UP_TO` nonzeros on average, when no dense back-end was asked
            for by name, no accuracy preset or solver setting was given (they are the
            dense path's), and a sparse one is installed. ``Solution.level_solvers`` says which
            ran; a sparse level no back-end answers falls back to the dense cascade,
            recorded in ``Solution.recovered``.
        blas_threads: BLAS threads during a solve of 16 inputs or more (:mod:`hqp.threads`):
            ``"default"`` is ``HQP_BLAS_THREADS`` or 1; ``None`` leaves BLAS as it is.
        **solver_settings: passed to the back-end untouched, over the preset.

    """

    def __init__(
        self,
        method: str = "hqp",
        solver: str | Backend | None = None,
        *,
        accuracy: str = "high",
        damping: float = 0.0,
        rcond: float = RCOND,
        saturation: str = "scale",
        recover: bool = True,
        fallbacks: Sequence[str | Backend] | None = None,
        structure: str = "auto",
        blas_threads: int | str | None = "default",
        **solver_settings: Any,
    ) -> None:
        self.blas_threads = threads.default_threads() if blas_threads == "default" else threads.checked(blas_threads)
        _check_options(method, solver, damping, rcond, saturation, structure)
        self.method = method
        self.damping = float(damping)
        self.rcond = float(rcond)
        self.saturation = saturation
        self.epsilon = self.damping**2 + EPSILON
        closed = method in ("nsb", "strict")
        self._explicit_solver = solver is not None
        self.structure = structure
        #: the sparse back-ends the sparse cascade tries, in order (empty: it is never taken)
        self.sparse_solvers = self._sparse_solvers(solver, structure) if method == "hqp" else []
        if (solver_settings or accuracy != "high") and self.sparse_solvers:
            # the sparse path solves at its own fixed 1e-9: settings and presets are the dense back-end's
            if structure == "sparse":
                raise InputError(
                    "structure='sparse' solves at 1e-9 with its own settings; accuracy presets and solver settings "
                    "apply to the dense path (structure='dense' or 'auto')"
                )
            self.sparse_solvers = []
        self.solver = None if closed else (DEFAULT_SOLVER if solver is None else solver)
        self.accuracy = accuracy
        self._attempts: Attempts | None = None
        self._small: Any = None
        self._compiled: Any = None
        self._speculation: Any = None  # what the sparse cascade learnt of this solver's hierarchies (made on first use)
        #: :meth:`solve` tries the compiled cascade on its arguments as they lie (solve_levels) before checking
        #: them: method hqp's dense path on it (below SPARSE_FROM inputs, where it takes hierarchies, never sparse)
        self._in_place = False
        self._retry: Retry | None = None
        self._setup: Setup | None = None  # what the compiled cascade is handed every solve, made once
        if self.solver is not None:
            self._path, _ = resolve(self.solver)
            if self._path == "hierarchical":
                warnings.warn(
                    "daqp_hierarchical solves DAQP's own soft-constraint hierarchy: where a level's inequality "
                    "rows conflict it is not the lexicographic least squares (off by more than 1e-6 on 44 of "
                    "300 random hierarchies, docs/engine.md); method='hqp' with solver='daqp' is",
                    AccuracyWarning,
                    stacklevel=2,
                )
            backend, preset = make_backend(self.solver, accuracy, solver_settings)
            self._attempts = Attempts(backend, preset, accuracy, recover=recover, fallbacks=fallbacks, mu=self.epsilon)
            #: DAQP's call for the small cascade (:mod:`hqp.methods.small_cascade`): the plain DAQP back-end only
            self._small = backend.daqp_solve if type(backend) is DaqpBackend and self._path != "hierarchical" else None
            #: its DAQP settings for the compiled small cascade (:mod:`hqp.methods.compiled_cascade`), when built
            self._compiled = compiled_settings(backend.settings) if self._small is not None and wanted() else None
            self._in_place = method == "hqp" and self._compiled is not None and structure != "sparse"
            #: the compiled cascade's retry of a level DAQP misses (the recovery's first step; none without recovery)
            self._retry = compiled_retry(backend) if recover and self._compiled is not None else None
            if self._compiled is not None:
                self._setup = compiled_setup(
                    self._compiled,
                    preset.tolerance,
                    preset.gap,
                    epsilon=self.epsilon,
                    rcond=self.rcond,
                    retry=self._retry,
                    solver=backend.name,
                )
        elif solver_settings:
            raise InputError(f"solver settings {sorted(solver_settings)} given to closed-form method {method!r}")
        elif fallbacks is not None:
            raise InputError(f"fallbacks given to closed-form method {method!r}: it calls no back-end")

    @staticmethod
    def _sparse_solvers(solver: object, structure: str) -> list[str]:
        from .methods.sparse_cascade import SPARSE_SOLVERS, available

        have = available()
        if isinstance(solver, str) and solver in SPARSE_SOLVERS:
            return [solver, *(s for s in have if s != solver)] if solver in have else []
        if solver is not None and structure == "auto":
            return []  # a dense back-end asked for by name: the dense path, unless structure='sparse'
        if structure == "sparse" and not have:
            raise InputError(
                f"structure='sparse' needs a sparse back-end ({', '.join(SPARSE_SOLVERS)}); none is installed"
            )
        return have

    def uses_sparse(self, hierarchy: Hierarchy) -> bool:
        """Whether ``hierarchy`` goes to the sparse cascade: forced, or (auto) by its size and density.

        Auto: from :data:`SPARSE_FROM` variables on, when its rows hold at most
        :data:`SPARSE_ROWS_UP_TO` nonzeros on average (a team's pair and formation rows
        touch 2 or 4 columns; a dense level's rows all of them, and then the dense path wins).
        """
        if not self.sparse_solvers or self._path == "hierarchical":
            return False
        if self.structure != "auto":
            return self.structure == "sparse"
        if hierarchy.n < SPARSE_FROM:
            return False
        rows = sum(level.m + level.p for level in hierarchy.levels)
        return rows > 0 and sum(level.nonzeros for level in hierarchy.levels) <= SPARSE_ROWS_UP_TO * rows

    def prepare(self, n: int) -> None:
        """Load now what solving a hierarchy of ``n`` inputs would load at its first solve.

        From :data:`SPARSE_FROM` inputs (or ``structure="sparse"``) the sparse back-ends
        (qpsolvers imports every one it finds: 100-200 ms), from
        :data:`hqp.threads.LIMIT_FROM` the BLAS thread limit's view of the libraries (15 ms) and,
        with recovery on, the fallback back-ends (the same import of qpsolvers), which the first
        miss that the first back-end's own retries do not answer would load (a 10-robot IR-SIM
        swap's step at 0.8 s: 100-110 ms, against 2 ms a step). A team's hierarchies are where
        DAQP's retries miss; one robot's (fewer inputs) keep the short start and load none of it.
        A control loop calls it before its first step, so that no step pays a first use
        (:class:`hqp.Controller` does, for its bounds' size). Answers are the same.
        """
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise InputError(f"HierarchySolver.prepare: n must be an integer >= 0 (the inputs), got {n!r}")
        threads.prepare(n, self.blas_threads)
        sparse = self.structure == "sparse" or (self.structure == "auto" and n >= SPARSE_FROM)
        if sparse and self.sparse_solvers and self._path != "hierarchical":
            from .methods import sparse_cascade

            sparse_cascade.prepare()
        if n >= threads.LIMIT_FROM and self._attempts is not None and self._attempts.recover:
            self._attempts.fallbacks()

    def reset(self) -> None:
        """Drop the back-ends' workspaces and what the sparse cascade learnt: the next solve starts cold."""
        if self._attempts is not None:
            self._attempts.reset()
        self._speculation = None

    def solve(
        self,
        levels: Sequence[Level] | Level,
        *,
        lb: ArrayLike | None = None,
        ub: ArrayLike | None = None,
        G: ArrayLike | None = None,
        h: ArrayLike | None = None,
    ) -> Solution:
        """Solve one hierarchy; ``lb <= u <= ub`` and ``G u <= h`` hold under every level."""
        t0 = time.perf_counter()
        if self._in_place:  # the compiled cascade reads the arguments where they lie, if it takes them as they are
            res = solve_levels(levels, lb, ub, G, h, self._setup)
            if type(res) is Solution:  # made by the extension (compiled_cascade.Reply): only its build time is ours
                res.__dict__["build_time"] = time.perf_counter() - t0 - res.solve_time
                return res
            if res is not None:  # declined: the general cascade, as the checked hierarchy's route would go
                hierarchy = build_hierarchy(levels, lb=lb, ub=ub, G=G, h=h)
                return self._solution(hierarchy.levels, *self._after_decline(hierarchy, res, ""), t0)
        return self.solve_hierarchy(build_hierarchy(levels, lb=lb, ub=ub, G=G, h=h), t0=t0)

    def solve_hierarchy(self, hierarchy: Hierarchy, *, t0: float | None = None) -> Solution:
        """:meth:`solve` for a hierarchy already checked (:func:`hqp.problem.build_hierarchy`).

        For callers that check their bounds once and solve every step (``hqp.Controller``).
        """
        if t0 is None:
            t0 = time.perf_counter()
        route = self._route(hierarchy)
        # BLAS threads limited (hqp.threads) for the dense paths; the sparse cascade's products are scipy's
        # sparse kernels and PIQP's own, the compiled small cascade's its own C loops: no BLAS (the limit
        # cost 0.1-0.2 ms a solve); where either falls back to the general cascade, that one limits them
        if hierarchy.n >= threads.LIMIT_FROM and route not in _NO_BLAS:
            with threads.limit(hierarchy.n, self.blas_threads):
                return self._solve_hierarchy(hierarchy, t0, route)
        return self._solve_hierarchy(hierarchy, t0, route)

    def _route(self, hierarchy: Hierarchy) -> str | None:
        """Method ``hqp``'s cascade for ``hierarchy``, decided once a solve: sparse, compiled or dense (else None)."""
        if self.method != "hqp" or self._path == "hierarchical":
            return None
        if self.uses_sparse(hierarchy):
            return _SPARSE
        return _COMPILED if self._compiled is not None and compiled_fits(hierarchy) else _DENSE

    def _calls_no_blas(self, hierarchy: Hierarchy) -> bool:
        """Method ``hqp`` on the sparse cascade, or on the compiled small cascade (which takes it first)."""
        return self._route(hierarchy) in _NO_BLAS

    def _solve_hierarchy(self, hierarchy: Hierarchy, t0: float, route: str | None) -> Solution:
        method = self.method
        if route is not _SPARSE and route is not _COMPILED:  # (the compiled cascade's fit: no sparse rows)
            hierarchy = hierarchy.dense()  # sparse rows (a large team's pairs) for a dense method: made dense
        if method in ("nsb", "strict"):
            u, optimised, scale = self._closed_form(hierarchy)
            return Solution._closed_form(u, method, hierarchy.levels, optimised, time.perf_counter() - t0, scale)
        if route is not None:
            return self._cascade(hierarchy, t0, route)
        if method == "weighted":
            u, fields = self._weighted(hierarchy)
            optimised = [True] * len(hierarchy.levels)
        else:
            u, optimised, fields = self._daqp_hierarchy(hierarchy.well_scaled())
        solve_time = fields.get("solve_time", 0.0)
        base = {
            "solver": self._attempts.backend.name if self._attempts is not None else "numpy",
            "status": Status.OPTIMAL,
            "hold_tolerance": 0.0,
            "saturation_scale": 1.0,
            "iterations": 0,
            "recovered": (),
            "level_solvers": (),
            "solve_time": 0.0,
            "refined": (),
            "not_met_below": (),
        }
        base.update(fields)
        if not finite(u):
            raise not_finite(method, base["solver"])
        return Solution._of(
            {
                "u": u,
                "method": method,
                "inputs": hierarchy.levels,
                "optimised": optimised,
                "build_time": time.perf_counter() - t0 - solve_time,
                **base,
            }
        )

    def _cascade(self, hierarchy: Hierarchy, t0: float, route: str) -> Solution:
        """Method ``hqp``: the cascade ``route`` names and its Solution (this runs every control step).

        Each level's rows are brought to about one size first (:meth:`Hierarchy.well_scaled`): the
        QPs' regularisation and tolerances are absolute. The compiled cascade reads them scaled
        where they lie; the others get the levels made so.
        """
        if route is _COMPILED:
            h, box = hierarchy, hierarchy.bounds
            lb, ub = (None, None) if box is None else (box.lower, box.upper)  # +-inf where a side is absent
            res = solve_levels(h.levels, lb, ub, h.G, h.h, self._setup)
            if type(res) is Solution:
                res.__dict__["build_time"] = time.perf_counter() - t0 - res.solve_time
                return res
            if res is None:  # rows it does not read in place (a caller's Level.from_arrays): the levels' views
                s = self._setup
                res = solve_compiled_cascade(
                    h, s.settings, s.tolerance, s.gap, epsilon=s.epsilon, rcond=s.rcond, retry=self._retry
                )
                if type(res) is CascadeResult:
                    return self._solution(h.levels, res, SMALL_COMPILED, "", t0)
            return self._solution(h.levels, *self._dense(h, res), t0)
        if route is _SPARSE:
            return self._solution(hierarchy.levels, *self._sparse(hierarchy), t0)
        return self._solution(hierarchy.levels, *self._dense(hierarchy, None), t0)

    def _solution(self, inputs: tuple[Level, ...], res: Any, cascade: str, declined: str, t0: float) -> Solution:
        """Method ``hqp``'s :class:`Solution` of a cascade's result (``cascade``: which gave it)."""
        solver = self._attempts.backend.name
        if cascade == SPARSE:  # the back-end that answered, not the dense one the solver was made with
            solver = next((s for s in res.level_solvers if s and s.endswith("(sparse)")), solver)
        u = res.u
        # (the compiled cascade declines a u that is not finite: its answers need no second look)
        if cascade is not SMALL_COMPILED and not finite(u):
            raise not_finite(self.method, solver)
        return Solution._of(
            {
                "u": u,
                "method": "hqp",
                "solver": solver,
                "status": _OPTIMAL,
                "inputs": inputs,
                "optimised": res.optimised,
                "build_time": time.perf_counter() - t0 - res.solve_time,
                "hold_tolerance": res.hold_margin,
                "saturation_scale": 1.0,
                "iterations": res.iterations,
                "recovered": res.recovered,
                "level_solvers": res.level_solvers,
                "solve_time": res.solve_time,
                "refined": res.refined,
                "not_met_below": res.not_met_below,
                "cascade": cascade,
                "declined": declined,
            }
        )

    def _sparse(self, hierarchy: Hierarchy) -> tuple[CascadeResult, str, str]:
        """The sparse cascade; the general dense one where it misses (recorded).

        Returns the result, which cascade gave it (:attr:`hqp.Solution.cascade`) and ``""``
        (:attr:`hqp.Solution.declined`: no small cascade was asked).
        """
        from .methods.sparse_cascade import Speculation, solve_sparse_cascade

        hierarchy = hierarchy.well_scaled()
        if self._speculation is None:
            self._speculation = Speculation()
        try:
            cascade = solve_sparse_cascade(
                hierarchy, self.sparse_solvers, epsilon=self.epsilon, speculation=self._speculation
            )
            return cascade, SPARSE, ""
        except SolverError as exc:
            if not self._attempts.recover:
                raise
            dense = self._general(hierarchy.dense())
            k = exc.level or 0
            miss = Recovery(k, hierarchy.names[k], (*exc.attempts, str(exc))[-3:], f"dense cascade ({self.solver})")
            return dense._replace(recovered=(miss, *dense.recovered)), DENSE_AFTER_SPARSE, ""

    def _dense(self, hierarchy: Hierarchy, compiled: Declined | str | None) -> tuple[CascadeResult, str, str]:
        """The Python small cascade where it fits, else the general dense one; after a decline, the general one.

        ``compiled``: what the compiled cascade said (its :class:`Declined`, or :data:`UNREADABLE`
        for rows it could not read), ``None`` where it was not asked. Returns the result, which
        cascade gave it (:attr:`hqp.Solution.cascade`) and why the small cascade declined the
        hierarchy (:attr:`hqp.Solution.declined`, ``""`` when it did not).
        """
        unread = UNREAD if compiled is UNREADABLE else ""  # said, whichever cascade answers instead
        scaled = hierarchy.well_scaled()
        res = compiled
        if self._small is not None and (compiled is None or compiled is UNREADABLE) and fits(scaled):
            att = self._attempts
            res = solve_small_cascade(
                scaled, self._small, att.backend.settings, att.preset, epsilon=self.epsilon, rcond=self.rcond
            )
            if isinstance(res, CascadeResult):
                return res, SMALL, unread
            res = Declined("the Python small cascade declined")
        if isinstance(res, Declined):
            return self._after_decline(scaled, res, unread)
        return self._general(scaled), DENSE, unread

    def _after_decline(self, hierarchy: Hierarchy, declined: Declined, unread: str) -> tuple[CascadeResult, str, str]:
        """A level's point the small cascade did not accept as DAQP gave it: the general cascade from the start.

        It recovers (a polish, a margin, another back-end) and records what it did; the
        result says why the small cascade declined (``unread``: and that the compiled one
        could not read the rows).
        """
        reason = "; ".join(filter(None, (unread, declined.reason)))
        return self._general(hierarchy.well_scaled()), DENSE_AFTER_SMALL, reason

    def _general(self, hierarchy: Hierarchy) -> CascadeResult:
        """The general dense cascade, under the BLAS thread limit (already set when the whole solve is under it)."""
        with threads.limit(hierarchy.n, self.blas_threads):
            return solve_cascade(hierarchy, self._attempts, epsilon=self.epsilon, rcond=self.rcond)

    def saturation_scale(self, u: Array, lb: Array | None, ub: Array | None) -> float:
        """The factor that brings the closed forms' ``u`` into the bounds (``saturation="scale"``)."""
        if self.saturation == "error":
            raise InputError(f"method {self.method!r} with saturation='error' takes no bounds")
        return saturate(u, lb, ub)  # raises InputError unless lb <= 0 <= ub

    def saturated(
        self, u: Array, lb: Array | None, ub: Array | None, rows: Sequence[Any], groups: Array | None
    ) -> tuple[Array, float]:
        """The closed forms' ``u`` in its bounds, each block of robots the ``rows`` tie together scaled alone.

        Returns ``u`` and the least factor (:func:`hqp.methods.closed_form.saturate_blocks`;
        ``rows``: every level's ``A``; ``groups``: each input's robot, ``None`` for one).
        """
        if self.saturation == "error":
            raise InputError(f"method {self.method!r} with saturation='error' takes no bounds")
        return saturate_blocks(u, lb, ub, coupled_blocks(rows, groups))

    def _closed_form(self, hierarchy: Hierarchy) -> tuple[Array, list[bool], float]:
        for k, level in enumerate(hierarchy.levels):
            if level.p:
                raise InputError(
                    f"level {k} ({hierarchy.names[k]!r}) has {level.p} inequality rows; method "
                    f"{self.method!r} takes equality rows only: use method='hqp'"
                )
        if hierarchy.G is not None:
            raise InputError(f"method {self.method!r} takes no hard rows G u <= h: use method='hqp'")
        fn = solve_nsb if self.method == "nsb" else solve_strict
        u, optimised = fn(hierarchy, damping=self.damping, rcond=self.rcond)
        scale = 1.0
        if hierarchy.has_bounds:
            rows = [level.A for level in hierarchy.levels]
            u, scale = self.saturated(u, hierarchy.lb, hierarchy.ub, rows, hierarchy.groups)
        return u, optimised, scale

    def _weighted(self, hierarchy: Hierarchy) -> tuple[Array, dict[str, Any]]:
        needs_qp = hierarchy.has_inequality_rows or hierarchy.has_bounds or hierarchy.G is not None
        if not needs_qp and not self._explicit_solver:
            u = solve_weighted_closed_form(hierarchy, damping=self.damping, rcond=self.rcond)
            return u, {"solver": "numpy"}
        qp = weighted_qp(hierarchy, self.epsilon)

        def check_feasible() -> None:
            conflict = hierarchy.hard_conflict()
            if conflict is not None:
                raise conflict

        outcome = self._attempts.solve(lambda margin: qp, slot=0, check_feasible=check_feasible)
        answer = outcome.answer
        if answer is None:
            raise SolverError(
                f"method 'weighted': no back-end solved its QP (tried: {'; '.join(outcome.failed)}); no u is returned",
                level=None,
                level_name=None,
                solver=self._attempts.backend.name,
                status=outcome.failed[0].split(": ", 1)[-1],
                attempts=tuple(outcome.failed),
            )
        recovered = (Recovery(None, None, tuple(answer.failed), answer.label),) if answer.failed else ()
        fields = {
            "solve_time": outcome.solve_time,
            "iterations": outcome.iterations,
            "recovered": recovered,
            "level_solvers": (answer.path,) * len(hierarchy.levels),
        }
        return answer.x[: hierarchy.n], fields

    def _daqp_hierarchy(self, hierarchy: Hierarchy) -> tuple[Array, list[bool], dict[str, Any]]:
        """DAQP's own hierarchy; when it misses, the cascade on DAQP answers, and the solution says so."""
        backend = self._attempts.backend
        out = solve_daqp_hierarchy(
            hierarchy, backend.settings, epsilon=self.epsilon, tolerance=self._attempts.preset.tolerance
        )
        n_levels = len(hierarchy.levels)
        if out.u is not None:
            fields = {"solver": HIERARCHICAL, "solve_time": out.solve_time, "level_solvers": (HIERARCHICAL,) * n_levels}
            return out.u, [True] * n_levels, fields
        conflict = hierarchy.hard_conflict()
        if conflict is not None:
            raise conflict
        if not self._attempts.recover:
            raise SolverError(
                f"back-end {HIERARCHICAL!r} failed on the whole hierarchy ({out.status}); no u is returned",
                level=None,
                level_name=None,
                solver=HIERARCHICAL,
                status=out.status,
                attempts=(f"{HIERARCHICAL}: {out.status}",),
            )
        res = solve_cascade(hierarchy, self._attempts, epsilon=self.epsilon, rcond=self.rcond)
        why = f"{HIERARCHICAL}: {out.status}"
        recovered = (Recovery(None, None, (why,), f"the cascade ({backend.name})"), *res.recovered)
        fields = {
            "solver": HIERARCHICAL,
            "solve_time": out.solve_time + res.solve_time,
            "iterations": res.iterations,
            "recovered": recovered,
            "level_solvers": res.level_solvers,
            "hold_tolerance": res.hold_margin,
        }
        return res.u, res.optimised, fields


def solve(
    levels: Sequence[Level] | Level,
    method: str = "hqp",
    solver: str | Backend | None = None,
    *,
    lb: ArrayLike | None = None,
    ub: ArrayLike | None = None,
    G: ArrayLike | None = None,
    h: ArrayLike | None = None,
    **options: Any,
) -> Solution:
    """Solve a task hierarchy once: a :class:`HierarchySolver` made for it.

    ``options`` are the solver's (``accuracy``, ``damping``, ``rcond``, ``saturation``,
    ``recover``, ``fallbacks``, ``structure``, ``blas_threads``, the back-end's settings);
    ``lb``, ``ub``, ``G``, ``h`` those of :meth:`HierarchySolver.solve`.

    Example::

        levels = [hqp.Level(A=J1, b=r1), hqp.Level(A=J2, b=r2, G=G2, h=h2)]
        sol = hqp.solve(levels, method="hqp", solver="proxqp", lb=lb, ub=ub)
        sol.u

    The solver is made once per thread for each set of arguments (a string back-end, hashable
    options) and :meth:`HierarchySolver.reset` before each call: the call starts cold, as with a
    new solver, without finding the back-ends again (15-20 us, the cost of the solve itself on the
    paper's case). A back-end instance, ``daqp_hierarchical`` (its warning is the caller's each
    time) or unhashable options make a new solver every call.
    """
    key: tuple | None = None
    if isinstance(solver, str | None) and solver != HIERARCHICAL:
        try:
            env = os.environ
            key = (method, solver, env.get("HQP_BLAS_THREADS"), env.get("HQP_COMPILED"), *sorted(options.items()))
            cached = _one_shot.__dict__.get(key)  # raises TypeError when an option is unhashable
        except TypeError:
            key, cached = None, None
        if cached is not None:
            cached.reset()
            return cached.solve(levels, lb=lb, ub=ub, G=G, h=h)
    made = HierarchySolver(method, solver, **options)
    if key is not None:
        cache = _one_shot.__dict__
        if len(cache) >= _ONE_SHOT_KEPT:
            cache.clear()
        cache[key] = made
    return made.solve(levels, lb=lb, ub=ub, G=G, h=h)


#: :func:`solve`'s solvers of this thread by their arguments (one solver per thread: workspaces are not shared)
_one_shot = threading.local()
#: at most this many kept a thread (a program that varies its options is not kept for)
_ONE_SHOT_KEPT = 32
