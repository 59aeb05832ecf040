r"""The cascade of :mod:`hqp.methods.cascade` for a control step's tiny hierarchies, on DAQP, in Python floats.

A robot's hierarchy is often a few levels over two or three inputs under bounds (the
paper's case study: an obstacle row over move-to-goal, two velocities; a set-based
clearance row over a goal). There numpy's cost per call (1-3 µs on 2-vectors), some
hundred of them a solve through the general cascade's objects, is several times DAQP's
own: the engine cost 7x two bare ``daqp.solve`` calls. This module runs the same cascade
for such a hierarchy with the arithmetic in Python floats and one ``daqp.solve`` per
level (DAQP's public call, with the settings of the solver's back-end). Level :math:`k`,
over :math:`x = (z, w)` (``Z`` the null space of the levels above, ``u`` their point,
``w`` the slacks of the level's own inequality rows),

.. math::

    \min_{z,w}\; \tfrac12\|W_A^{1/2}(A_k(u + Zz) - b_k)\|^2 + \tfrac12\|W_G^{1/2}w\|^2 + \tfrac12\epsilon\|x\|^2

    \text{s.t.}\quad G_k(u + Zz) - w \le h_k,\quad \hat g_j^T(u + Zz) \le \hat h_j\ (\text{held}),
    \quad lb \le u + Zz \le ub,

the bounds DAQP's simple bounds while ``Z = I`` and two-sided rows after; each held or
bound side moved onto ``u`` where ``u`` meets it only within the tolerance (``z = 0``
feasible); a held or bound row whose projection on ``Z`` vanished left out. Then the
level's equality rows and the inequality rows it had to violate shrink ``Z`` (the null
space of their unit rows projected on ``Z``, :func:`hqp.linalg.null_space`), and the rows
it met are held as unit rows. A level of inequality rows all met where it starts takes
no QP. Exactly :mod:`hqp.methods.cascade`'s steps, summed in another order.

**What it takes** (:func:`fits`): method ``hqp`` on the plain DAQP back-end, at most
:data:`SMALL` inputs and :data:`SMALL` rows of each kind a level, dense, no hard rows
``G u <= h``. **What it accepts**: a level's point only when DAQP found it (exit flag 1
or 4), it holds the QP's rows and bounds within :data:`~hqp.methods.attempts.EXACT`
(relative to the rows' sides) and the bound of :mod:`hqp.methods.certificate` certifies it
within the preset's gap: the general cascade's acceptance of a first attempt. Anything
else (a miss, a point to polish, a NaN) returns ``None``: the general cascade then solves
the hierarchy from its start, with its recovery, and records whatever it did. The answers
agree with the general cascade's and with an independent lexicographic reference on
random tiny hierarchies (``tests/test_small_cascade.py``).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..backends.base import Preset
from ..backends.direct import INEXACT, no_rows
from ..linalg import null_space, weighted_equality_rows
from ..problem import Hierarchy
from .attempts import EXACT
from .cascade import MET, PRUNE, VIOLATED, CascadeResult

Array = NDArray[np.float64]

#: the most inputs, and the most rows of each kind a level, taken here: the measured crossover. On random
#: hierarchies the small cascade was 1.77x faster than the general one at 2 inputs (median), 1.38x at 6, 1.22x
#: at 8, 0.99x at 10, 0.65x at 16 (AMD EPYC, 2026-12-20, hierarchies of tests/strategies.make_case, 40 a size)
SMALL = 8
#: the room to an infinite side in the complementarity (as :mod:`hqp.methods.certificate` takes it)
_FAR = 1e150


def fits(hierarchy: Hierarchy) -> bool:
    """The hierarchy is one this module solves: few inputs, levels of few dense rows, no hard rows."""
    if hierarchy.n > SMALL or hierarchy.G is not None:
        return False
    for level in hierarchy.levels:  # noqa: SIM110 (a loop: all() over a generator costs a frame a call)
        if level.m > SMALL or level.p > SMALL or level.is_sparse:
            return False
    return True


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
    lb = hierarchy.bounds.lower.tolist() if bounded else []  # both sides, +-inf where one is absent
    ub = hierarchy.bounds.upper.tolist() if bounded else []
    u = [0.0] * n
    Z: Array | None = None  # None: the identity
    held: list[tuple[list[float], float]] = []  # unit rows g^T u <= h the levels above met
    levels = hierarchy.levels
    used: list[str | None] = [None] * len(levels)
    solve_time, iterations = 0.0, 0
    for k, level in enumerate(levels):
        if Z is not None and Z.shape[1] == 0:
            break  # no freedom left: the levels below cannot move u
        A, b = weighted_equality_rows(level)
        _, wg = level.weights()
        G, h = level.G.tolist(), level.h.tolist()
        on = [True] * level.p if wg is None else [w > 0.0 for w in wg.tolist()]  # weight 0: the row is off
        Gu = [_dot(g, u) for g in G]
        if (
            not level.m
            and level.p
            and all(v <= hi for v, hi, o in zip(Gu, h, on) if o)
            and (k or not bounded or all(lo <= 0.0 <= hi for lo, hi in zip(lb, ub)))
        ):  # every row met where the level starts: its QP's optimum is x = 0 (hqp.methods.cascade._met_at)
            used[k] = MET
        else:
            qp = _LevelQP(A, b, G, h, Gu, wg, u, Z, held, lb, ub, bounded, epsilon, first=k == 0)
            t0 = time.perf_counter()
            try:
                x, _, flag, info = daqp_solve(*qp.arguments(), **settings)
            except Exception:  # whatever DAQP raises: the general cascade's call reports it, naming the level
                return None
            solve_time += time.perf_counter() - t0
            if flag != 1 and flag != INEXACT:
                return None
            iterations += info["iterations"]
            xs = x.tolist()
            if not qp.certified(xs, info["lam"].tolist(), epsilon, preset):
                return None
            step = xs[: qp.nz] if Z is None else (Z @ x[: qp.nz]).tolist()
            u = [v + d for v, d in zip(u, step)]
            used[k] = "daqp"
        if k < len(levels) - 1:
            Z, held = _hold(A, G, h, on, u, Z, held, preset.tolerance, rcond)
    if not math.isfinite(sum(u)):
        return None
    if bounded and max(max(l_i - v, v - u_i) for v, l_i, u_i in zip(u, lb, ub)) > preset.tolerance:
        return None  # the bounds at the end: the general cascade's check names it
    optimised = [name is not None for name in used]
    return CascadeResult(np.array(u), optimised, tuple(used), (), solve_time, iterations, 0.0, ())


class _LevelQP:
    """One level's QP in ``x = (z, w)`` as lists: ``P``, ``q``, ``c``, the rows ``R`` with their sides, the box."""

    __slots__ = ("P", "R", "box", "c", "hi", "lo", "nz", "q")

    def __init__(self, A, b, G, h, Gu, wg, u, Z, held, lb, ub, bounded: bool, epsilon: float, *, first: bool):
        inf = math.inf
        Zl = None if Z is None else Z.tolist()
        nz = len(u) if Z is None else Z.shape[1]
        p = len(G)
        M = A.tolist()
        r = [bi - _dot(row, u) for row, bi in zip(M, b.tolist())]
        if Zl is not None:
            M = [_project(row, Zl) for row in M]
        self.nz, self.c = nz, 0.5 * _dot(r, r)
        self.P, self.q = _normal_equations(M, r, nz, p, epsilon, wg)
        # the level's own rows over (z, w): G_k (u + Z z) - w <= h_k
        pad = [0.0] * p
        R, hi, lo = [], [], []
        for i, (g, hk, gu) in enumerate(zip(G, h, Gu)):
            row = (g if Zl is None else _project(g, Zl)) + pad
            row[nz + i] = -1.0
            R.append(row)
            hi.append(hk - gu)
            lo.append(-inf)
        # held rows, met at u within the tolerance above: their sides moved onto u (z = 0 feasible)
        for g, hj in held:
            gz = g if Zl is None else _project(g, Zl)
            if Zl is not None and _dot(gz, gz) <= PRUNE * PRUNE:
                continue  # it cannot move any more
            side = hj - _dot(g, u)
            R.append(gz + pad)
            hi.append(side if side > 0.0 else 0.0)
            lo.append(-inf)
        self.box: tuple[list[float], list[float]] | None = None
        if bounded and Zl is None:  # DAQP's simple bounds on z, the slacks free
            if first:
                bl, bu = lb, ub
            else:
                bl = [lo_i - v if lo_i < v else 0.0 for lo_i, v in zip(lb, u)]
                bu = [hi_i - v if hi_i > v else 0.0 for hi_i, v in zip(ub, u)]
            self.box = (bl + [-inf] * p, bu + [inf] * p)
        elif bounded:  # two-sided rows lb - u <= Z z <= ub - u
            for row, l_i, u_i, v in zip(Zl, lb, ub, u):
                if _dot(row, row) > PRUNE * PRUNE:
                    R.append(row + pad)
                    hi.append(u_i - v if u_i > v else 0.0)
                    lo.append(l_i - v if l_i < v else 0.0)
        self.R, self.hi, self.lo = R, hi, lo

    def arguments(self) -> tuple[Array, ...]:
        """``(H, f, A, bupper, blower, sense)`` for ``daqp.solve``: the box first, as DAQP's simple bounds."""
        nx = len(self.q)
        bu, bl = self.hi, self.lo
        if self.box is not None:
            bl, bu = self.box[0] + bl, self.box[1] + bu
        return (
            np.array(self.P),
            np.array(self.q),
            np.array(self.R) if self.R else no_rows(nx),
            np.array(bu),
            np.array(bl),
            np.zeros(len(bu), dtype=np.intc),  # DAQP writes its active set here: one each call
        )

    def certified(self, x: list[float], lam: list[float], mu: float, preset: Preset) -> bool:
        r"""The certificate's cheap bound (:mod:`hqp.methods.certificate`) holds and every side is met within EXACT.

        ``lam`` is DAQP's: one signed multiplier per simple bound, then one per row,
        positive where the upper side acts. :math:`\rho = Px + q + R^T\lambda_R + \lambda_{box}`,
        the gap :math:`\sum \lambda^+ (hi - v) + \lambda^- (v - lo) + \|\rho\|^2/2\mu` over rows and box
        (an infinite side's room taken as 1e150), against the gap relative to :math:`1 + |f(x)|`.
        A negative multiplier of a one-sided row is taken as 0 (any multipliers of the right
        signs give a valid bound). Plain loops: on two or three numbers a comprehension's
        frame costs more than its sums.
        """
        P, q, nx = self.P, self.q, len(x)
        rho = list(q)
        value = self.c
        for i in range(nx):
            row, Px_i = P[i], 0.0
            for j in range(nx):
                Px_i += row[j] * x[j]
            rho[i] += Px_i
            value += (0.5 * Px_i + q[i]) * x[i]
        violation = complementarity = 0.0
        if self.box is not None:
            for i in range(nx):
                v, z = x[i], lam[i]
                lo, hi = self.box[0][i], self.box[1][i]
                violation = max(violation, v - hi, lo - v)
                if z:
                    rho[i] += z
                    complementarity += z * min(hi - v, _FAR) if z > 0.0 else -z * min(v - lo, _FAR)
            lam = lam[nx:]
        size = 1.0
        for row, hi, lo, z in zip(self.R, self.hi, self.lo, lam):
            v = _dot(row, x)
            violation = max(violation, v - hi, lo - v)
            size = max(size, 1.0 + (abs(hi) if hi < math.inf else 0.0), 1.0 + (abs(lo) if lo > -math.inf else 0.0))
            if z < 0.0 and lo == -math.inf:
                z = 0.0  # a one-sided row: a negative multiplier only loosens the bound
            if z:
                for j in range(nx):
                    rho[j] += z * row[j]
                complementarity += z * min(hi - v, _FAR) if z > 0.0 else -z * min(v - lo, _FAR)
        if not violation <= EXACT * size:  # NaN too: the general cascade's polish, or its error, then
            return False
        gap = complementarity + _dot(rho, rho) / (2.0 * mu)
        return gap <= preset.gap * (1.0 + abs(value))


def _hold(A, G, h, on, u, Z, held, tolerance: float, rcond: float):
    """What the level fixes for the levels below (``hqp.methods.cascade._hold``): a smaller ``Z``, more held rows."""
    fixed = A.tolist()
    if G:
        held = list(held)
        for g, hk, o in zip(G, h, on):
            if not o:
                continue
            v = _dot(g, u) - hk
            if v > VIOLATED * tolerance * (1.0 + abs(hk)):
                fixed.append(g)  # violated: its value is fixed, as an equality, for the levels below
            else:
                norm = math.sqrt(_dot(g, g)) or 1.0
                held.append(([a / norm for a in g], (hk + (v if v > 0.0 else 0.0)) / norm))
    if fixed:
        Z = _fixed(fixed, Z, rcond)
    return Z, held


def _fixed(rows: list[list[float]], Z: Array | None, rcond: float) -> Array | None:
    """``Z`` times the null space of ``rows`` made unit rows, projected on ``Z`` (the general cascade's ``_hold``).

    A row of norm 0 (weight 0) fixes nothing; ``None`` stays the identity when nothing is fixed.
    """
    unit = []
    for row in rows:
        norm = math.sqrt(_dot(row, row))
        if norm != 0.0:  # NaN kept, as the general cascade keeps it
            unit.append([a / norm for a in row])
    if not unit:
        return Z
    F = np.array(unit) if Z is None else np.array(unit) @ Z
    null = null_space(F, rcond=rcond, scale=1.0)  # one row in the plane: its perpendicular, in Python floats
    return null if Z is None else Z @ null


def _normal_equations(M: list[list[float]], r: list[float], nz: int, p: int, epsilon: float, wg) -> tuple:
    """``P = diag(M^T M, W_G) + epsilon I`` and ``q = (-M^T r, 0)`` over ``nz`` variables and ``p`` slacks."""
    nx = nz + p
    P = [[0.0] * nx for _ in range(nx)]
    q = [0.0] * nx
    for row, ri in zip(M, r):
        for i in range(nz):
            a = row[i]
            if a:
                Pi = P[i]
                for j in range(nz):
                    Pi[j] += a * row[j]
                q[i] -= a * ri
    weights = [1.0] * p if wg is None else wg.tolist()
    for i in range(p):
        P[nz + i][nz + i] = weights[i]
    for i in range(nx):
        P[i][i] += epsilon
    return P, q


def _project(row: list[float], Z: list[list[float]]) -> list[float]:
    """``row Z``: a row over ``u`` as a row over ``z``."""
    out = [0.0] * len(Z[0])
    for a, zrow in zip(row, Z):
        if a:
            for j, zj in enumerate(zrow):
                out[j] += a * zj
    return out


def _dot(a: list[float], b: list[float]) -> float:
    return sum([x * y for x, y in zip(a, b)])
