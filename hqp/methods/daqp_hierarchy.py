r"""DAQP's native hierarchical mode (``method="hqp", solver="daqp_hierarchical"``).

DAQP solves a lexicographic sequence of soft-constraint problems in one call: its
constraints are grouped into priority levels by ``break_points`` (cumulative row
counts), each level minimising the squared violation of its rows while the levels
above keep theirs. DAQP measures a row's violation after normalising the row
(:math:`|a_i^T u - b_i| / \|a_i\|`), so fed the task rows directly it would
minimise a row-normalised least squares, not the cascade's. The rows are therefore
lifted: one residual variable per row,

.. math::

    x = (u, e), \qquad \text{level 0 (hard):}\;\; W^{1/2}(A_k u - b_k) - e_{A,k} = 0,\;
    W^{1/2}(G_k u - h_k) - e_{G,k} = 0,\; lb \le u \le ub,\; G u \le h,

    \text{level } k:\;\; e_{A,k} = 0,\; e_{G,k} \le 0,

whose rows at level ``k`` are unit rows, so DAQP's violation there is exactly
:math:`\|W^{1/2}(A_k u - b_k)\|^2 + \|W^{1/2}\max(0, G_k u - h_k)\|^2`. DAQP needs
a positive-definite Hessian: ``H = \epsilon I``.
"""

from __future__ import annotations

import time
from ctypes import c_int
from typing import Any, NamedTuple

import numpy as np

from ..backends.direct import BIG
from ..linalg import weighted_equality_rows
from ..problem import Hierarchy

#: smallest regularising Hessian DAQP's hierarchy accepts here (1e-10 gives exit flag -8)
HESSIAN = 1e-8


class HierarchyOutcome(NamedTuple):
    """DAQP's answer for the whole hierarchy: ``u`` (``None`` when it missed) and why."""

    u: np.ndarray | None
    status: str
    solve_time: float


def daqp_hierarchy_arguments(hierarchy: Hierarchy, *, epsilon: float) -> tuple[tuple, dict[str, Any]]:
    """The positional arguments and ``break_points`` of the one ``daqp.solve`` call (module docstring)."""
    n = hierarchy.n
    sizes = [level.m + level.p for level in hierarchy.levels]
    ne = sum(sizes)
    nx = n + ne
    lo_b, hi_b = hierarchy.lb_or_inf, hierarchy.ub_or_inf
    hard_G = hierarchy.G if hierarchy.G is not None else np.zeros((0, n))
    hard_h = hierarchy.h if hierarchy.h is not None else np.zeros(0)
    # rows: [hard G | linking equalities | unit rows of each level]; simple bounds on u first
    A = np.zeros((hard_G.shape[0] + 2 * ne, nx))
    bu = np.empty(n + A.shape[0])
    bl = np.empty(n + A.shape[0])
    bl[:n], bu[:n] = np.maximum(lo_b, -BIG), np.minimum(hi_b, BIG)
    r = hard_G.shape[0]
    A[:r, :n] = hard_G
    bl[n : n + r], bu[n : n + r] = -BIG, hard_h
    col = n
    for level in hierarchy.levels:
        Aw, bw = weighted_equality_rows(level)
        _, wg = level.weights()
        Gw, hw = (level.G, level.h) if wg is None else (level.G * np.sqrt(wg)[:, None], level.h * np.sqrt(wg))
        k = level.m + level.p
        A[r : r + level.m, :n] = Aw
        A[r + level.m : r + k, :n] = Gw
        A[r : r + k, col : col + k] = -np.eye(k)
        bl[n + r : n + r + k] = bu[n + r : n + r + k] = np.concatenate((bw, hw))
        r += k
        col += k
    breaks = [n + r]  # level 0: bounds, hard rows and the linking equalities
    col = n
    for level, k in zip(hierarchy.levels, sizes):
        A[r : r + k, col : col + k] = np.eye(k)
        bu[n + r : n + r + k] = 0.0
        bl[n + r : n + r + level.m] = 0.0
        bl[n + r + level.m : n + r + k] = -BIG
        r += k
        col += k
        breaks.append(n + r)
    sense = np.zeros(bu.shape[0], dtype=c_int)
    H = max(epsilon, HESSIAN) * np.eye(nx)
    return (H, np.zeros(nx), A, bu, bl, sense), {"break_points": np.array(breaks, dtype=c_int)}


def solve_daqp_hierarchy(
    hierarchy: Hierarchy, settings: dict[str, Any], *, epsilon: float, tolerance: float
) -> HierarchyOutcome:
    """One ``daqp.solve`` for the whole hierarchy; a miss is returned, not raised (the solver recovers)."""
    import daqp

    n = hierarchy.n
    args, extra = daqp_hierarchy_arguments(hierarchy, epsilon=epsilon)
    t0 = time.perf_counter()
    try:
        x, _, flag, _ = daqp.solve(*args, **extra, **settings)
    except (TypeError, ValueError) as exc:  # a setting DAQP does not know or cannot take
        return HierarchyOutcome(None, f"its settings were refused ({exc})", time.perf_counter() - t0)
    dt = time.perf_counter() - t0
    if flag not in (1, 2):  # optimal, optimal with soft rows; 3 comes at its iteration limit, with any point
        return HierarchyOutcome(None, f"exit flag {flag}", dt)
    u = np.asarray(x)[:n]
    if not np.isfinite(u).all():
        return HierarchyOutcome(None, "a point with NaN or inf", dt)
    hard_G = hierarchy.G if hierarchy.G is not None else np.zeros((0, n))
    hard_h = hierarchy.h if hierarchy.h is not None else np.zeros(0)
    viol = max(
        float(np.max(hierarchy.lb_or_inf - u)),
        float(np.max(u - hierarchy.ub_or_inf)),
        float(np.max(hard_G @ u - hard_h, initial=0.0)),
    )
    if viol > tolerance * (1.0 + float(np.max(np.abs(hard_h), initial=0.0))):
        return HierarchyOutcome(None, f"a point violating the hard constraints by {viol:.3g}", dt)
    return HierarchyOutcome(u, "optimal", dt)
