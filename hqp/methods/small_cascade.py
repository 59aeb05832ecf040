r"""The cascade of :mod:`hqp.methods.cascade` for a control step's tiny hierarchies, on DAQP, in Python floats.

A robot's hierarchy is often a few equality levels over two or three inputs under
bounds (the paper's case study: an obstacle row over move-to-goal, two velocities).
There numpy's cost per call (1-3 µs on 2-vectors), some hundred of them a solve
through the general cascade's objects, is several times DAQP's own: the engine cost
7x two bare ``daqp.solve`` calls. This module runs the same cascade for such a
hierarchy with the arithmetic in Python floats and one ``daqp.solve`` per level
(DAQP's public call, with the settings of the solver's back-end):

level :math:`k`, over :math:`z` (``Z`` the null space of the levels above, ``u`` their point),

.. math::

    \min_z\; \tfrac12\|W^{1/2}(A_k(u + Zz) - b_k)\|^2 + \tfrac12\epsilon\|z\|^2
    \quad\text{s.t.}\quad lb \le u + Zz \le ub,

the bounds DAQP's simple bounds at the first level (``Z = I``, ``u = 0``) and two-sided
rows ``lb - u <= Z z <= ub - u`` after, each side moved onto ``u`` where ``u`` meets it
only within the tolerance (``z = 0`` feasible), a row whose projection on ``Z``
vanished left out; then ``Z`` times the null space of the level's unit rows projected
on ``Z`` (:func:`hqp.linalg.null_space`, the general cascade's). Exactly the QPs of
:class:`~hqp.methods.cascade._LevelQP` for a level of equality rows, summed in another
order.

**What it takes** (:func:`fits`): method ``hqp`` on the plain DAQP back-end, at most
:data:`SMALL` inputs, equality levels only of at most :data:`SMALL` rows each, dense,
no hard rows ``G u <= h``. **What it accepts**: a level's point only when DAQP found
it (exit flag 1 or 4), it holds the bounds within :data:`~hqp.methods.attempts.EXACT`
and the bound of :mod:`hqp.methods.certificate` certifies it within the preset's gap,
the general cascade's first-attempt acceptance. Anything else (a miss, a point to
polish, a NaN) returns ``None``: the general cascade then solves the hierarchy from its
start, with its recovery, and records whatever it did. The answers agree with the
general cascade's (``tests/test_small_cascade.py``, random tiny hierarchies, and
against a brute-force lexicographic solve).
"""

from __future__ import annotations

import math
import time
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from ..backends.base import Preset
from ..backends.direct import INEXACT
from ..linalg import null_space, weighted_equality_rows
from ..problem import Hierarchy
from .attempts import EXACT
from .cascade import PRUNE, CascadeResult

Array = NDArray[np.float64]

#: the most inputs, and the most rows a level, taken here (a control step's; beyond, numpy's calls pay)
SMALL = 6
#: the room to an infinite side in the complementarity (as :mod:`hqp.methods.certificate` takes it)
_FAR = 1e150


def fits(hierarchy: Hierarchy) -> bool:
    """The hierarchy is one this module solves: few inputs, equality levels of few dense rows, no hard rows."""
    if hierarchy.n > SMALL or hierarchy.G is not None:
        return False
    return all(not (level.p or level.m > SMALL or sparse.issparse(level.A)) for level in hierarchy.levels)


def solve_small_cascade(
    hierarchy: Hierarchy, daqp_solve: Any, settings: dict, preset: Preset, *, epsilon: float, rcond: float
) -> CascadeResult | None:
    """The module docstring's cascade; ``None`` when a level's point is not accepted as DAQP gave it.

    ``daqp_solve`` is ``daqp.solve``; ``settings`` its keyword settings (the back-end's);
    ``preset`` the tolerance and the gap the answers are held to; ``epsilon`` the
    regularisation (and damping), also the certificate's lower bound of every Hessian.
    """
    n = hierarchy.n
    bounded = hierarchy.bounds is not None
    lb = hierarchy.lb.tolist() if bounded else []
    ub = hierarchy.ub.tolist() if bounded else []
    u = [0.0] * n
    Z: Array | None = None  # None: the identity
    levels = hierarchy.levels
    optimised = [False] * len(levels)
    solve_time, iterations = 0.0, 0
    for k, level in enumerate(levels):
        if Z is not None and Z.shape[1] == 0:
            break  # no freedom left: the levels below cannot move u
        A, b = weighted_equality_rows(level)
        if Z is None:  # u = 0; the bounds as DAQP's simple bounds on z = u
            M, r = A.tolist(), b.tolist()
            G, hi, lo = [], ub, lb
        else:  # the bounds as rows lb - u <= Z z <= ub - u, met at z = 0, those that vanished on Z left out
            M = (A @ Z).tolist()
            r = [bi - _dot(row, u) for row, bi in zip(A.tolist(), b.tolist())]
            G, hi, lo = [], [], []
            for row, l_i, u_i, v in zip(Z.tolist() if bounded else (), lb, ub, u):
                if _dot(row, row) > PRUNE * PRUNE:
                    G.append(row)
                    hi.append(u_i - v if u_i > v else 0.0)
                    lo.append(l_i - v if l_i < v else 0.0)
        P, q = _normal_equations(M, r, n if Z is None else Z.shape[1], epsilon)
        t0 = time.perf_counter()
        x, _, flag, info = daqp_solve(
            np.array(P),
            np.array(q),
            np.array(G) if G else _no_rows(len(q)),
            np.array(hi),
            np.array(lo),
            np.zeros(len(hi), dtype=np.intc),  # DAQP writes its active set here: one each call
            **settings,
        )
        solve_time += time.perf_counter() - t0
        if flag != 1 and flag != INEXACT:
            return None
        iterations += info["iterations"]
        xs = x.tolist()
        if not _certified(P, q, 0.5 * _dot(r, r), G, hi, lo, xs, info["lam"].tolist(), Z is None, epsilon, preset):
            return None
        u = xs if Z is None else [v + d for v, d in zip(u, (Z @ x).tolist())]
        optimised[k] = True
        if k < len(levels) - 1:
            Z = _fixed(A, Z, rcond)
    if not math.isfinite(sum(u)):
        return None
    if bounded and max(max(l_i - v, v - u_i) for v, l_i, u_i in zip(u, lb, ub)) > preset.tolerance:
        return None  # the bounds at the end: the general cascade's check names it
    names = tuple("daqp" if done else None for done in optimised)
    return CascadeResult(np.array(u), optimised, names, (), solve_time, iterations, 0.0, ())


def _certified(P, q, c, G, hi, lo, x, lam, box: bool, mu: float, preset: Preset) -> bool:
    r"""The certificate's cheap bound (:mod:`hqp.methods.certificate`) holds and the sides are met within EXACT.

    ``lam`` is DAQP's: one signed multiplier per simple bound (``box``) or per row of
    ``G``, positive where the upper side acts. :math:`\rho = Px + q + G^T\lambda` (or
    :math:`+\lambda` on the box), the gap :math:`\sum \lambda^+ (hi - v) + \lambda^- (v - lo) + \|\rho\|^2/2\mu`
    with :math:`v` the rows' (or the box's) values, against the gap relative to
    :math:`1 + |f(x)|`. Plain loops: on two or three numbers a comprehension's frame costs more than its sums.
    """
    n = len(x)
    rho = list(q)
    value = c
    for i in range(n):
        row, xi = P[i], x[i]
        Px_i = 0.0
        for j in range(n):
            Px_i += row[j] * x[j]
        rho[i] += Px_i
        value += (0.5 * Px_i + q[i]) * xi
    values = x if box else [_dot(row, x) for row in G]
    violation = complementarity = 0.0
    size = 1.0
    for k in range(len(lam)):
        v, h, g, z = values[k], hi[k], lo[k], lam[k]
        if z:
            if box:
                rho[k] += z
            else:
                row = G[k]
                for j in range(n):
                    rho[j] += z * row[j]
            complementarity += z * min(h - v, _FAR) if z > 0.0 else -z * min(v - g, _FAR)
        violation = max(violation, v - h, g - v)
        if not box:  # a violation is relative to the rows' finite sides
            size = max(size, 1.0 + (abs(h) if h < math.inf else 0.0), 1.0 + (abs(g) if g > -math.inf else 0.0))
    if not violation <= EXACT * size:  # NaN too: the general cascade's polish, or its error, then
        return False
    gap = complementarity + _dot(rho, rho) / (2.0 * mu)
    return gap <= preset.gap * (1.0 + abs(value))


def _fixed(A: Array, Z: Array | None, rcond: float) -> Array | None:
    """``Z`` times the null space of the level's unit rows projected on ``Z`` (the general cascade's ``_hold``).

    One row in the plane (the paper's obstacle row, before any level fixed a direction)
    is the perpendicular, as :func:`hqp.linalg.null_space` gives it, without its numpy calls.
    """
    if Z is None and A.shape == (1, 2):
        a0, a1 = A[0].tolist()
        norm = math.hypot(a0, a1)
        if norm == 0.0:  # weight 0: fixes nothing
            return None
        # unit row: rank 0 only below rcond (null_space's test with scale 1)
        return np.array([[-a1 / norm], [a0 / norm]]) if rcond < 1.0 else np.eye(2)
    norms = np.sqrt(np.add.reduce(A * A, axis=1))
    if not norms.all():  # rows of weight 0 fix nothing
        A, norms = A[norms > 0], norms[norms > 0]
    if not A.shape[0]:
        return Z
    F = A / norms[:, None] if Z is None else (A / norms[:, None]) @ Z
    null = null_space(F, rcond=rcond, scale=1.0)
    return null if Z is None else Z @ null


def _normal_equations(M: list[list[float]], r: list[float], nz: int, epsilon: float) -> tuple[list, list[float]]:
    """``P = M^T M + epsilon I`` and ``q = -M^T r`` over ``nz`` variables, in Python floats."""
    P = [[0.0] * nz for _ in range(nz)]
    q = [0.0] * nz
    for row, ri in zip(M, r):
        for i in range(nz):
            a = row[i]
            if a:
                Pi = P[i]
                for j in range(nz):
                    Pi[j] += a * row[j]
                q[i] -= a * ri
    for i in range(nz):
        P[i][i] += epsilon
    return P, q


def _dot(a: list[float], b: list[float]) -> float:
    return sum([x * y for x, y in zip(a, b)])


@cache
def _no_rows(n: int) -> Array:
    return np.zeros((0, n))  # empty: nothing for DAQP to write into
