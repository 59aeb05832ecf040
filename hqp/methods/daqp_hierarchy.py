r"""DAQP's native hierarchical mode (``method="hqp", solver="daqp_hierarchical"``).

DAQP solves a lexicographic sequence of soft-constraint problems in one call: the
constraints are grouped into priority levels by ``break_points`` (cumulative row
counts), and each level minimises the squared violation of its rows while the
levels above keep theirs. Equality rows are rows with equal lower and upper
bounds; the cost ``H = \epsilon I`` only regularises (DAQP needs ``H`` positive
definite). The hard constraints are the first level.

Its formulation differs from the cascade in the details (soft-constraint
weights, proximal iterations), so it is a fast alternative whose accuracy is
measured, not a reference: on equality-only levels it agrees with ``"strict"``.
"""

from __future__ import annotations

import time
from ctypes import c_int
from typing import Any

import numpy as np

from ..backends.direct import BIG
from ..errors import InfeasibleError, SolverError
from ..linalg import weighted_equality_rows
from ..problem import Hierarchy


def solve_daqp_hierarchy(
    hierarchy: Hierarchy, settings: dict[str, Any], *, epsilon: float, tolerance: float
) -> tuple[np.ndarray, float, float]:
    """Returns ``(u, build_time, solve_time)``."""
    import daqp

    t0 = time.perf_counter()
    n = hierarchy.n
    rows, lo, hi, breaks = [], [], [], []
    count = 0
    if hierarchy.has_bounds:
        lb = hierarchy.lb if hierarchy.lb is not None else np.full(n, -np.inf)
        ub = hierarchy.ub if hierarchy.ub is not None else np.full(n, np.inf)
        lo.append(np.maximum(lb, -BIG))
        hi.append(np.minimum(ub, BIG))
        count += n
    if hierarchy.G is not None:
        rows.append(hierarchy.G)
        lo.append(np.full(hierarchy.G.shape[0], -BIG))
        hi.append(hierarchy.h)
        count += hierarchy.G.shape[0]
    if count:
        breaks.append(count)
    for level in hierarchy.levels:
        A, b = weighted_equality_rows(level)
        _, wg = level.weights()
        G, h = level.G, level.h
        if wg is not None:
            s = np.sqrt(wg)
            G, h = G * s[:, None], h * s
        rows += [A, G]
        lo += [b, np.full(level.p, -BIG)]
        hi += [b, h]
        count += level.m + level.p
        breaks.append(count)
    A_all = np.vstack(rows) if rows else np.zeros((0, n))
    bu, bl = np.concatenate(hi), np.concatenate(lo)
    sense = np.zeros(count, dtype=c_int)
    H = epsilon * np.eye(n)
    t1 = time.perf_counter()
    x, _, flag, _ = daqp.solve(H, np.zeros(n), A_all, bu, bl, sense,
                               break_points=np.array(breaks, dtype=c_int), **settings)
    t2 = time.perf_counter()
    if flag <= 0:
        raise SolverError(
            f"back-end 'daqp_hierarchical' failed on the whole hierarchy (exit flag {flag}); no u is returned",
            level=None, level_name=None, solver="daqp_hierarchical", status=f"exit flag {flag}",
        )
    x = np.asarray(x)
    hard = hierarchy.has_bounds or hierarchy.G is not None
    if hard:
        viol, scale = 0.0, 1.0
        if hierarchy.has_bounds:
            viol = max(float(np.max(bl[:n] - x)), float(np.max(x - bu[:n])))
        if hierarchy.G is not None:
            viol = max(viol, float(np.max(hierarchy.G @ x - hierarchy.h)))
            scale += float(np.max(np.abs(hierarchy.h), initial=0.0))
        if viol > tolerance * scale:
            raise InfeasibleError(
                "the hard constraints (bounds and G u <= h) admit no u: "
                f"DAQP's hierarchy violates them by {viol:.3g}"
            )
    return x, t1 - t0, t2 - t1
