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
:math:`j` settled on, :math:`\tau` a margin of :data:`MARGIN` (10⁻¹⁰) given to the
held and hard rows active at :math:`u_{k-1}` (so :math:`z = 0` stays feasible), and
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
from ..linalg import frobenius, null_space, weighted_equality_rows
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
        A, b = weighted_equality_rows(level)
        M = A if Z is None else A @ Z
        qp = _level_qp(hierarchy, level, A, b, M, u, Z, held_G, held_h, epsilon, MARGIN if k else None)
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
        viol = qp.violation(x)
        if viol > tolerance and viol > tolerance * (1.0 + np.abs(qp.h).max(initial=0.0)):
            raise _fail(
                hierarchy,
                k,
                backend,
                res.status,
                f"returned a point violating its constraints by {viol:.3g} (tolerance {tolerance:g})",
            )
        nz = n if Z is None else Z.shape[1]
        z = x[:nz]
        u = u + (z if Z is None else Z @ z)
        if level.p:
            held_G.append(level.G)
            held_h.append(level.h + np.maximum(level.G @ u - level.h, 0.0))
        if level.m and k < last:
            null = null_space(M, rcond=rcond, scale=frobenius(A))
            Z = null if Z is None else Z @ null
        build += time.perf_counter() - t2
        optimised.append(True)
    viol = hard_violation(hierarchy, u)
    if viol > tolerance and viol > tolerance * _hard_scale(hierarchy) + MARGIN * len(optimised):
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
        v = max(v, (hierarchy.lb - u).max())
    if hierarchy.ub is not None:
        v = max(v, (u - hierarchy.ub).max())
    if hierarchy.G is not None:
        v = max(v, (hierarchy.G @ u - hierarchy.h).max(initial=0.0))
    return float(v)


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
    A: Array,
    b: Array,
    M: Array,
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
    first = tau is None  # the first level starts from u = 0: no product with u needed
    r = b if first else b - A @ u
    if p:
        P = np.zeros((nx, nx))
        P[:nz, :nz] = M.T @ M
        P.flat[:: nx + 1] += epsilon
        _, wg = level.weights()
        P.flat[nz * (nx + 1) :: nx + 1] += 1.0 if wg is None else wg
        q = np.zeros(nx)
        q[:nz] = -(M.T @ r)
    else:  # the common case (no slack): the products are the QP, no copies
        P = M.T @ M
        P.flat[:: nx + 1] += epsilon
        q = -(M.T @ r)

    # rows in u-space: the level's own (with slacks), the held ones, the hard ones; with
    # Z != I the bounds join them as rows, with Z = I they stay native box bounds
    blocks = ([level.G] if p else []) + held_G
    limits = ([level.h] if p else []) + held_h
    if hierarchy.G is not None:
        blocks.append(hierarchy.G)
        limits.append(hierarchy.h)
    if Z is not None and hierarchy.has_bounds:
        bound_G, bound_h = hierarchy.bound_rows
        blocks.append(bound_G)
        limits.append(bound_h)
    lb = ub = None
    if Z is None and hierarchy.has_bounds:
        lo_z, hi_z = hierarchy.lb_or_inf - u, hierarchy.ub_or_inf - u
        if tau is not None:
            lo_z, hi_z = np.minimum(lo_z, -tau), np.maximum(hi_z, tau)
        if p:  # the slacks are unbounded
            lo_z = np.concatenate((lo_z, np.full(p, -np.inf)))
            hi_z = np.concatenate((hi_z, np.full(p, np.inf)))
        lb, ub = lo_z, hi_z
    if not blocks:
        return QP(P, q, None, None, lb, ub)
    Gu = np.vstack(blocks) if len(blocks) > 1 else blocks[0]
    h = np.concatenate(limits) if len(limits) > 1 else limits[0]
    if not first:
        h = h - Gu @ u
    if tau is not None:
        # a row active at u0, or violated by no more than the back-end's tolerance (the level
        # above was checked against it), is relaxed to the margin tau: z = 0 stays feasible,
        # else a 1e-8 violation at level 0 can empty the set at level 1
        h[p:] = np.maximum(h[p:], tau)
    if not p:
        return QP(P, q, Gu if Z is None else Gu @ Z, h, lb, ub)
    G = np.zeros((Gu.shape[0], nx))
    G[:, :nz] = Gu if Z is None else Gu @ Z
    G[:p, nz:] = -np.eye(p)
    return QP(P, q, G, h, lb, ub)
