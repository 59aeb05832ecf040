"""The entry points: :func:`solve` (one call) and :class:`HierarchySolver` (a control loop)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .backends import DEFAULT_SOLVER, HIERARCHICAL, make_backend, resolve
from .errors import InfeasibleError, InputError, SolverError
from .level import Level
from .linalg import RCOND
from .methods.cascade import CascadeWorkspace, solve_cascade, solve_cascade_daqp
from .methods.closed_form import saturate, solve_nsb, solve_strict
from .methods.daqp_hierarchy import solve_daqp_hierarchy
from .methods.weighted import solve_weighted_closed_form, weighted_qp
from .problem import Hierarchy, build_hierarchy, cascade_inputs
from .solution import Solution

Array = NDArray[np.float64]

METHODS = ("nsb", "strict", "hqp", "weighted")
#: regularisation that keeps every QP strictly convex; its effect on a level's
#: cost is at most ``epsilon * |u|^2 / 2``, far below every back-end's tolerance
EPSILON = 1e-10


class HierarchySolver:
    r"""Solves hierarchies again and again with the same method and back-end.

    Keeps the back-end's workspaces between calls (OSQP and ProxQP update their
    data and warm-start from the previous step) and the cascade's compiled state
    (:mod:`hqp.methods.cascade`), so a control loop should make one and call
    :meth:`solve` every step: on the paper's case a one-shot :func:`hqp.solve`
    costs about three times a loop step. One solver per thread: its workspace is
    not shared safely.

    Args:
        method: ``"nsb"`` (paper Eq. 6), ``"strict"`` (lexicographic null-space
            recursion), ``"hqp"`` (cascade of QPs, inequalities anywhere) or
            ``"weighted"`` (one QP under the level weights, paper Eq. 9).
        solver: qpsolvers name of the QP back-end (``"daqp"``, ``"proxqp"``,
            ``"osqp"``, ``"quadprog"``, ``"clarabel"``, ...), ``"qpsolvers:NAME"``
            to force the qpsolvers path, or ``"daqp_hierarchical"``. ``None``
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
        **solver_settings: passed to the back-end untouched, over the preset.

    """

    def __init__(
        self,
        method: str = "hqp",
        solver: str | None = None,
        *,
        accuracy: str = "high",
        damping: float = 0.0,
        rcond: float = RCOND,
        saturation: str = "scale",
        **solver_settings: Any,
    ) -> None:
        if method not in METHODS:
            raise InputError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
        if not (isinstance(damping, (int, float)) and np.isfinite(damping) and damping >= 0):
            raise InputError(f"damping must be a finite number >= 0, got {damping!r}")
        if not (isinstance(rcond, (int, float)) and 0 <= rcond < 1):
            raise InputError(f"rcond must be in [0, 1), got {rcond!r}")
        if saturation not in ("scale", "error"):
            raise InputError(f"saturation must be 'scale' or 'error', got {saturation!r}")
        self.method = method
        self.damping = float(damping)
        self.rcond = float(rcond)
        self.saturation = saturation
        self.epsilon = self.damping**2 + EPSILON
        closed = method in ("nsb", "strict")
        if closed and solver is not None:
            raise InputError(f"method {method!r} is closed-form and takes no solver (got solver={solver!r})")
        if solver == HIERARCHICAL and method != "hqp":
            raise InputError(f"solver {HIERARCHICAL!r} solves a whole hierarchy: use it with method='hqp'")
        self._explicit_solver = solver is not None
        self.solver = None if closed else (solver or DEFAULT_SOLVER)
        self._backend = None
        self._preset = None
        self._work: CascadeWorkspace | None = None  # set for the cascade
        if self.solver is not None:
            self._path, _ = resolve(self.solver)
            self._backend, self._preset = make_backend(self.solver, accuracy, solver_settings)
            if method == "hqp" and self._path != "hierarchical":
                self._work = CascadeWorkspace(
                    epsilon=self.epsilon,
                    rcond=self.rcond,
                    tolerance=self._preset.tolerance,
                    native=getattr(self._backend, "native", None),
                )
        elif solver_settings:
            raise InputError(f"solver settings {sorted(solver_settings)} given to closed-form method {method!r}")

    def reset(self) -> None:
        """Drop the back-end's workspaces: the next solve starts cold."""
        if self._backend is not None:
            self._backend.reset()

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
        if self._work is not None:
            return self._cascade(levels, lb, ub, G, h, t0)
        hierarchy = build_hierarchy(levels, lb=lb, ub=ub, G=G, h=h)
        method = self.method
        solve_time = 0.0
        iterations = 0
        scale = 1.0
        hold = 0.0
        optimised = [True] * len(hierarchy.levels)
        solver_name = "numpy"
        if method in ("nsb", "strict"):
            u, optimised, scale = self._closed_form(hierarchy)
            build_time = time.perf_counter() - t0
        elif method == "weighted":
            u, build_time, solve_time, solver_name = self._weighted(hierarchy, t0)
        elif self._path == "hierarchical":
            u, build_time, solve_time = solve_daqp_hierarchy(
                hierarchy, self._backend.settings, epsilon=self.epsilon, tolerance=self._preset.tolerance
            )
            build_time += _since(t0) - build_time - solve_time
            solver_name = HIERARCHICAL
        status = "optimal" if scale == 1.0 else "optimal (saturated)"
        return Solution._of(
            u=u,
            method=method,
            solver=solver_name,
            status=status,
            inputs=hierarchy.levels,
            optimised=optimised,
            build_time=build_time,
            solve_time=solve_time,
            hold_tolerance=hold,
            saturation_scale=scale,
            iterations=iterations,
        )

    def _cascade(self, levels, lb, ub, G, h, t0: float) -> Solution:
        """The cascade's path: only what the compiled kernels cannot check is checked here."""
        levels, lb_, ub_, G_, h_ = cascade_inputs(levels, lb, ub, G, h)
        run = solve_cascade if self._work.words is None else solve_cascade_daqp
        u, optimised, solve_time, iterations, held = run(
            levels,
            lb_,
            ub_,
            G_,
            h_,
            self._backend,
            self._work,
            lambda: build_hierarchy(levels, lb=lb, ub=ub, G=G, h=h),
        )
        sol = object.__new__(Solution)  # Solution._of inlined: the extra call measured ~2 us here
        sol.__dict__.update(
            u=u,
            method="hqp",
            solver=self._backend.name,
            status="optimal",
            inputs=levels,
            optimised=optimised,
            build_time=time.perf_counter() - t0 - solve_time,
            solve_time=solve_time,
            hold_tolerance=self._preset.tolerance if held else 0.0,
            saturation_scale=1.0,
            iterations=iterations,
        )
        return sol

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
            if self.saturation == "error":
                raise InputError(f"method {self.method!r} with saturation='error' takes no bounds")
            lo, hi = hierarchy.lb, hierarchy.ub
            if (lo is not None and (lo > 0).any()) or (hi is not None and (hi < 0).any()):
                raise InputError(
                    "saturation by scaling needs lb <= 0 <= ub (u = 0 must be admissible); "
                    "use method='hqp' for other bounds"
                )
            scale = saturate(u, lo, hi)
            u = u * scale
        return u, optimised, scale

    def _weighted(self, hierarchy: Hierarchy, t0: float) -> tuple[Array, float, float, str]:
        needs_qp = hierarchy.has_inequality_rows or hierarchy.has_bounds or hierarchy.G is not None
        if not needs_qp and not self._explicit_solver:
            u = solve_weighted_closed_form(hierarchy, damping=self.damping, rcond=self.rcond)
            return u, _since(t0), 0.0, "numpy"
        qp = weighted_qp(hierarchy, self.epsilon)
        res = self._backend.solve_or_fail(qp, slot=0)
        if not res.found:
            if not hierarchy.hard_constraints_feasible():
                raise InfeasibleError(
                    f"the hard constraints (bounds and G u <= h) admit no u: back-end "
                    f"{self._backend.name!r} reports {res.status!r}"
                )
            raise SolverError(
                f"method 'weighted': back-end {self._backend.name!r} found no solution "
                f"(status: {res.status}); no u is returned",
                level=None,
                level_name=None,
                solver=self._backend.name,
                status=res.status,
            )
        tol = self._preset.tolerance
        scale = 1.0 + (float(np.abs(qp.h).max(initial=0.0)) if qp.h is not None else 0.0)
        if qp.violation(res.x) > tol * scale:
            raise SolverError(
                f"method 'weighted': back-end {self._backend.name!r} returned a point violating its "
                f"constraints by {qp.violation(res.x):.3g}; no u is returned",
                level=None,
                level_name=None,
                solver=self._backend.name,
                status=res.status,
            )
        u = res.x[: hierarchy.n]
        return u, _since(t0) - res.solve_time, res.solve_time, self._backend.name


def solve(
    levels: Sequence[Level] | Level,
    method: str = "hqp",
    solver: str | None = None,
    *,
    lb: ArrayLike | None = None,
    ub: ArrayLike | None = None,
    G: ArrayLike | None = None,
    h: ArrayLike | None = None,
    accuracy: str = "high",
    damping: float = 0.0,
    rcond: float = RCOND,
    saturation: str = "scale",
    **solver_settings: Any,
) -> Solution:
    """Solve a task hierarchy once. See :class:`HierarchySolver` for every argument.

    Example::

        levels = [hqp.Level(A=J1, b=r1), hqp.Level(A=J2, b=r2, G=G2, h=h2)]
        sol = hqp.solve(levels, method="hqp", solver="proxqp", lb=lb, ub=ub)
        sol.u
    """
    return HierarchySolver(
        method, solver, accuracy=accuracy, damping=damping, rcond=rcond, saturation=saturation, **solver_settings
    ).solve(levels, lb=lb, ub=ub, G=G, h=h)


def _since(t0: float) -> float:
    return time.perf_counter() - t0
