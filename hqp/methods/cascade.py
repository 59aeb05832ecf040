r"""The hierarchical QP, solved level by level (``method="hqp"``).

Level :math:`k` solves, over the correction :math:`z` and the slacks :math:`w` of
its own inequality rows,

.. math::

    \min_{z,w}\; \tfrac12\|W_A^{1/2}(A_k (u_{k-1} + Z z) - b_k)\|^2 + \tfrac12 \|W_G^{1/2} w\|^2
                 + \tfrac12 \epsilon (\|z\|^2 + \|w\|^2)

    \text{s.t.}\quad G_k (u_{k-1} + Z z) - w \le h_k,\qquad
    G_j (u_{k-1} + Z z) \le h_j + w_j^\star + \tau \;\; (j < k),\qquad
    \text{hard rows and bounds on } u_{k-1} + Z z,

where :math:`Z` is an orthonormal basis of the null space of every equality row
above (so those rows keep exactly the values they reached — no equality
constraint is ever handed to a back-end, which makes dependent rows harmless and
shrinks the later QPs), :math:`w_j^\star = \max(0, G_j u_j - h_j)` the slack level
:math:`j` settled on, :math:`\tau` the back-end's tolerance and
:math:`\epsilon = \lambda^2 + \epsilon_0` the damping plus a tiny regularisation
that makes every QP strictly convex (quadprog and DAQP need it). When :math:`Z`
has no column left, the lower levels cannot move :math:`u` and the cascade stops.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..backends import QP, Backend
from ..errors import InfeasibleError, SolverError
from ..linalg import solve_and_null_space, weighted_equality_rows
from ..problem import Hierarchy

Array = NDArray[np.float64]

#: margin given to rows active at the previous level's solution [row units]: small
#: enough not to change what the levels below achieve (a margin of 1e-8 moved
#: lower-level costs by 1e-6 on the test hierarchies), large enough to spare the
#: active-set back-ends the degenerate vertex that many rows active at z = 0 form
MARGIN = 1e-10


@dataclass
class CascadeResult:
    """``u``, which levels were optimised, and the time spent building and solving [s]."""

    u: Array
    optimised: list[bool]
    build_time: float
    solve_time: float
    iterations: int


def _fail(hierarchy: Hierarchy, k: int, backend: Backend, status: str, why: str) -> SolverError:
    name = hierarchy.names[k]
    return SolverError(
        f"level {k} ({name!r}): back-end {backend.name!r} {why} (status: {status}); no u is returned",
        level=k,
        level_name=name,
        solver=backend.name,
        status=status,
    )


def solve_cascade(
    hierarchy: Hierarchy, backend: Backend, *, tolerance: float, epsilon: float, rcond: float
) -> CascadeResult:
    """Run the cascade of the module docstring with ``backend``."""
    n = hierarchy.n
    u = np.zeros(n)
    Z: Array | None = None  # None: identity, nothing fixed yet
    held_G: list[Array] = []  # inequality rows of higher levels, in u-space
    held_h: list[Array] = []
    optimised: list[bool] = []
    build = solve = 0.0
    iterations = 0
    last = len(hierarchy.levels) - 1
    for k, level in enumerate(hierarchy.levels):
        if Z is not None and Z.shape[1] == 0:
            optimised.append(False)
            continue
        t0 = time.perf_counter()
        qp = _level_qp(hierarchy, level, u, Z, held_G, held_h, epsilon, MARGIN if k else None)
        t1 = time.perf_counter()
        res = backend.solve(qp, slot=k)
        build += t1 - t0
        solve += res.solve_time
        iterations += res.iterations
        if not res.found:
            if k == 0 and not hierarchy.hard_constraints_feasible():
                raise InfeasibleError(
                    "the hard constraints (bounds and G u <= h) admit no u "
                    f"(back-end {backend.name!r} reported {res.status!r} at level 0)"
                )
            raise _fail(hierarchy, k, backend, res.status, "found no solution")
        t2 = time.perf_counter()
        x = res.x
        scale = 1.0 + float(np.max(np.abs(qp.h))) if qp.h is not None and qp.h.size else 1.0
        if qp.violation(x) > tolerance * scale:
            raise _fail(
                hierarchy,
                k,
                backend,
                res.status,
                f"returned a point violating its constraints by {qp.violation(x):.3g} (tolerance {tolerance:g})",
            )
        nz = n if Z is None else Z.shape[1]
        z = x[:nz]
        u = u + (z if Z is None else Z @ z)
        if level.p:
            held_G.append(level.G)
            held_h.append(level.h + np.maximum(level.G @ u - level.h, 0.0))
        if level.m and k < last:
            A, _ = weighted_equality_rows(level)
            M = A if Z is None else A @ Z
            _, null = solve_and_null_space(M, np.zeros(M.shape[0]), rcond=rcond, scale=float(np.sqrt(np.sum(A * A))))
            Z = null if Z is None else Z @ null
        build += time.perf_counter() - t2
        optimised.append(True)
    viol = hard_violation(hierarchy, u)
    if viol > tolerance * _hard_scale(hierarchy) + MARGIN * len(optimised):
        k = len(optimised) - 1
        raise _fail(
            hierarchy,
            k,
            backend,
            "hard constraints violated",
            f"left the hard constraints violated by {viol:.3g} (tolerance {tolerance:g})",
        )
    return CascadeResult(u, optimised, build, solve, iterations)


def hard_violation(hierarchy: Hierarchy, u: Array) -> float:
    """Largest violation of the bounds and hard rows at ``u`` (0 when they hold)."""
    v = 0.0
    if hierarchy.lb is not None:
        v = max(v, float(np.max(hierarchy.lb - u)))
    if hierarchy.ub is not None:
        v = max(v, float(np.max(u - hierarchy.ub)))
    if hierarchy.G is not None and hierarchy.G.shape[0]:
        v = max(v, float(np.max(hierarchy.G @ u - hierarchy.h)))
    return v


def _hard_scale(hierarchy: Hierarchy) -> float:
    s = 1.0
    for arr in (hierarchy.lb, hierarchy.ub, hierarchy.h):
        if arr is not None and arr.size:
            fin = arr[np.isfinite(arr)]
            if fin.size:
                s = max(s, 1.0 + float(np.max(np.abs(fin))))
    return s


def _level_qp(
    hierarchy: Hierarchy,
    level,
    u: Array,
    Z: Array | None,
    held_G: list[Array],
    held_h: list[Array],
    epsilon: float,
    tau: float | None,
) -> QP:
    """The QP of one level in the variables ``x = (z, w)``.

    ``tau`` is the margin of rows active at ``u``; ``None`` at the first level, whose
    ``u = 0`` is no solution of anything yet, so nothing is relaxed there.
    """
    n = hierarchy.n
    nz = n if Z is None else Z.shape[1]
    p = level.p
    nx = nz + p
    A, b = weighted_equality_rows(level)
    M = A if Z is None else A @ Z
    r = b - A @ u
    P = np.zeros((nx, nx))
    P[:nz, :nz] = M.T @ M
    P.flat[:: nx + 1] += epsilon
    q = np.zeros(nx)
    q[:nz] = -(M.T @ r)
    if p:
        _, wg = level.weights()
        idx = np.arange(nz, nx)
        P[idx, idx] += 1.0 if wg is None else wg

    rows: list[Array] = []
    rhs: list[Array] = []

    def add(Gu: Array, hu: Array, slack: bool = False) -> None:
        # rows Gu (u0 + Z z) <= hu, in x-space
        block = np.zeros((Gu.shape[0], nx))
        block[:, :nz] = Gu if Z is None else Gu @ Z
        if slack:
            block[:, nz:] = -np.eye(p)
            rhs.append(hu - Gu @ u)
        else:
            # a row active at u0, or violated by no more than the back-end's tolerance (the level
            # above was checked against it), is relaxed to the margin tau: z = 0 stays feasible,
            # else a 1e-8 violation at level 0 can empty the set at level 1
            rhs.append(hu - Gu @ u if tau is None else np.maximum(hu - Gu @ u, tau))
        rows.append(block)

    if p:
        add(level.G, level.h, slack=True)
    for Gj, hj in zip(held_G, held_h):
        add(Gj, hj)
    if hierarchy.G is not None:
        add(hierarchy.G, hierarchy.h)
    lb = ub = None
    if hierarchy.has_bounds:
        lo = hierarchy.lb if hierarchy.lb is not None else np.full(n, -np.inf)
        hi = hierarchy.ub if hierarchy.ub is not None else np.full(n, np.inf)
        if Z is None:  # bounds stay native box bounds on z (slacks unbounded)
            lo_z, hi_z = lo - u, hi - u
            if tau is not None:
                lo_z, hi_z = np.minimum(lo_z, -tau), np.maximum(hi_z, tau)
            lb = np.concatenate((lo_z, np.full(p, -np.inf)))
            ub = np.concatenate((hi_z, np.full(p, np.inf)))
        else:  # bounds become general rows on z
            fin_hi, fin_lo = np.isfinite(hi), np.isfinite(lo)
            if fin_hi.any():
                add(np.eye(n)[fin_hi], hi[fin_hi])
            if fin_lo.any():
                add(-np.eye(n)[fin_lo], -lo[fin_lo])
    G = np.vstack(rows) if rows else None
    h = np.concatenate(rhs) if rhs else None
    return QP(P, q, G, h, lb, ub)
