r"""How far a QP point can be from the optimum: a bound from its multipliers, and a polish when it is too far.

Every QP the engine builds is convex, :math:`P \succeq \mu I` with :math:`\mu \ge \epsilon > 0`
(the regularisation of :mod:`hqp.solver`):

.. math::

    \min_x f(x) = \tfrac12 x^T P x + q^T x + c
    \quad\text{s.t.}\quad G x \le h,\quad lb \le x \le ub .

**The bound.** Take any multipliers :math:`z \ge 0` of the rows and :math:`z_b` of the box
(positive where an upper bound acts, negative where a lower one does; qpsolvers' convention),
and the stationarity residual :math:`\rho = P x + q + G^T z + z_b`. For every feasible
:math:`y`, convexity gives :math:`f(y) \ge f(x) + \nabla f(x)^T (y - x) + \tfrac12 (y-x)^T P (y-x)`,
and :math:`z^T (h - G y) \ge 0`, :math:`z_b^{+T} (ub - y) \ge 0`, :math:`z_b^{-T} (y - lb) \ge 0`; so

.. math::

    f(x) - f^\star \;\le\; \underbrace{z^T (h - G x) + z_b^{+T}(ub - x) + z_b^{-T}(x - lb)}_{\text{complementarity}}
    \;+\; \tfrac12 \rho^T P^{-1} \rho
    \;\le\; \text{complementarity} + \frac{\|\rho\|^2}{2\mu} .

It holds for any :math:`x` and any multipliers of the right signs: nothing of the back-end is
trusted but the numbers it returned, which the bound re-evaluates. An exact active-set answer
(DAQP, quadprog) has both terms at round-off; an interior point stopped early has a visible
complementarity gap. A back-end that returns no multipliers gets least-squares ones on the rows
its point holds (:func:`estimate_multipliers`).

**The polish.** When the bound is above the tolerance, the rows the multipliers say are active
(a multiplier larger than its row's slack: an interior point's complementary pairs) are held as
equalities and the KKT system of that equality-constrained QP is solved (by LU where it is not
singular, else by least squares: dependent active rows are harmless); the polished point passes
only if the same bound certifies it. What the certificate measures is in :class:`Certificate`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..backends.base import QP

Array = NDArray[np.float64]


class Certificate(NamedTuple):
    """What a point of one QP is worth."""

    #: the largest violation of the QP's rows and bounds [row units] (0 when feasible)
    violation: float
    #: the bound of the module docstring on f(x) - f* [objective units]
    gap: float
    #: one plus the absolute value of f(x): what ``gap`` is relative to (the level's cost, its constant included)
    scale: float

    def holds(self, gap_tolerance: float) -> bool:
        """The point is optimal within ``gap_tolerance`` relative to its cost (its violation is judged apart)."""
        return self.gap <= gap_tolerance * self.scale


def certify(qp: QP, x: Array, z: Array | None, z_box: Array | None, mu: float, tolerance: float) -> Certificate:
    r"""The bound of the module docstring at ``x``, as tight as needed to show ``gap <= tolerance * scale``.

    With the back-end's multipliers ``z`` (rows) and ``z_box`` (box) first, the cheap form
    :math:`\|\rho\|^2 / 2\mu` (``mu`` > 0: a lower bound of ``P``'s eigenvalues); when that does
    not certify ``x``, the exact :math:`\tfrac12\rho^T P^{-1}\rho`; then multipliers fitted to
    ``x`` by least squares on the rows it holds (:func:`estimate_multipliers`: a back-end's
    multipliers can be off where its point is not). Every one is a valid bound: the smallest is kept.
    """
    if z is None or z_box is None:
        z, z_box = estimate_multipliers(qp, x)
    cert = _small_bound(qp, x, z, z_box, mu) if qp.n <= SMALL and qp.rows <= SMALL else None
    if cert is None:
        cert = _bound(qp, x, z, z_box, mu, exact=False)
    if cert.holds(tolerance):
        return cert
    cert = min(cert, _bound(qp, x, z, z_box, mu, exact=True), key=_gap)
    if cert.holds(tolerance):
        return cert
    return min(cert, _bound(qp, x, *estimate_multipliers(qp, x), mu, exact=True), key=_gap)


def _gap(cert: Certificate) -> float:
    return cert.gap


def _bound(qp: QP, x: Array, z: Array, z_box: Array, mu: float, *, exact: bool) -> Certificate:
    r"""The module docstring's bound with these multipliers; ``exact``: :math:`\tfrac12\rho^T P^{-1}\rho`."""
    Px = qp.P.dot(x)
    rho = Px + qp.q
    value = 0.5 * float(x.dot(Px)) + float(qp.q.dot(x)) + qp.c
    violation = complementarity = 0.0
    if qp.rows:
        if qp.g is None and _smallest(z) < 0.0:
            z = _positive(z)  # one-sided rows: a negative multiplier would only loosen the bound
        rho += z.dot(qp.G)
        violation, complementarity = _sides(qp.G.dot(x), qp.g, qp.h, z)
    if qp.lb is not None or qp.ub is not None:
        rho += z_box
        v, c = _sides(x, qp.lb, qp.ub, z_box)
        violation, complementarity = max(violation, v), complementarity + c
    stationarity = _exact_stationarity(qp.P, rho, mu) if exact else float(rho.dot(rho)) / (2.0 * mu)
    gap = complementarity + stationarity
    return Certificate(max(violation, 0.0), max(gap, 0.0) if gap < np.inf else np.inf, 1.0 + abs(value))


def _exact_stationarity(P: Array, rho: Array, mu: float) -> float:
    r""":math:`\tfrac12 \rho^T P^{-1} \rho`: by Cholesky, :math:`P = L L^T` and :math:`\tfrac12\|L^{-1}\rho\|^2`.

    A tenth of an eigendecomposition's work (0.05 ms against 0.6 ms at 100 variables). Where
    rounding leaves ``P`` not numerically positive definite (the factorisation fails), by
    eigenvalues floored at ``mu``, the premise :math:`P \succeq \mu I` of the bound:
    :math:`\tfrac12 \sum_i (v_i^T \rho)^2 / \max(\lambda_i, \mu)`.
    """
    try:
        lower = np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        eigenvalues, vectors = np.linalg.eigh(P)
        projected = vectors.T.dot(rho)
        return 0.5 * float(np.sum(projected * projected / np.maximum(eigenvalues, mu)))
    from scipy.linalg import solve_triangular

    y = solve_triangular(lower, rho, lower=True, check_finite=False)
    return 0.5 * float(y.dot(y))


#: a QP of at most this many variables and rows is bounded in Python floats (a control step's: there
#: numpy's cost per call, some twenty-five of them, is the whole of the bound's)
SMALL = 8


def _small_bound(qp: QP, x: Array, z: Array, z_box: Array, mu: float) -> Certificate | None:
    """:func:`_bound`'s cheap form in Python floats, for a small QP; ``None`` when a number is not finite.

    The same sums in another order: the figures agree to rounding (a test holds them to
    :func:`_bound`'s). NaN and infinities in the point or the multipliers go to numpy's
    path, whose propagation of them the acceptance relies on.
    """
    xs = x.tolist()
    n = len(xs)
    rows = qp.rows
    box = qp.lb is not None or qp.ub is not None
    zs = z.tolist() if rows else []
    zb = z_box.tolist() if box else []
    if not n or not math.isfinite(sum(xs) + sum(zs) + sum(zb)):
        return None
    P, q = qp.P.tolist(), qp.q.tolist()
    Px = [sum([a * b for a, b in zip(row, xs)]) for row in P]
    rho = [a + b for a, b in zip(Px, q)]
    value = 0.5 * sum([a * b for a, b in zip(xs, Px)]) + sum([a * b for a, b in zip(q, xs)]) + qp.c
    if not math.isfinite(value):
        return None  # overflowed: numpy's path
    violation = complementarity = 0.0
    if rows:
        if qp.g is None and min(zs) < 0.0:
            zs = [v if v > 0.0 else 0.0 for v in zs]  # one-sided rows: a negative multiplier only loosens
        G = qp.G.tolist()
        for zk, row in zip(zs, G):
            if zk:
                rho = [r + zk * a for r, a in zip(rho, row)]
        Gx = [sum([a * b for a, b in zip(row, xs)]) for row in G]
        if not math.isfinite(sum(Gx)):
            return None  # overflowed: numpy's path
        violation, complementarity = _small_sides(Gx, None if qp.g is None else qp.g.tolist(), qp.h.tolist(), zs)
    if box:
        rho = [r + b for r, b in zip(rho, zb)]
        v, c = _small_sides(
            xs, None if qp.lb is None else qp.lb.tolist(), None if qp.ub is None else qp.ub.tolist(), zb
        )
        violation, complementarity = max(violation, v), complementarity + c
    gap = complementarity + sum([r * r for r in rho]) / (2.0 * mu)
    return Certificate(max(violation, 0.0), max(gap, 0.0) if gap < math.inf else math.inf, 1.0 + abs(value))


def _small_sides(values: list, lower: list | None, upper: list | None, z: list) -> tuple[float, float]:
    """:func:`_sides` in Python floats."""
    violation = complementarity = 0.0
    if upper is not None:
        room = [a - b for a, b in zip(upper, values)]
        violation = -min(room)
        complementarity = sum([(zk if zk > 0.0 else 0.0) * (r if r < _FAR else _FAR) for zk, r in zip(z, room)])
    if lower is not None:
        room = [a - b for a, b in zip(values, lower)]
        violation = max(violation, -min(room))
        complementarity += sum([(-zk if zk < 0.0 else 0.0) * (r if r < _FAR else _FAR) for zk, r in zip(z, room)])
    return violation, complementarity


def _sides(values: Array, lower: Array | None, upper: Array | None, z: Array) -> tuple[float, float]:
    r"""``lower <= values <= upper`` with signed multipliers ``z``: the largest violation and the complementarity.

    The complementarity is :math:`\sum z^+ (\text{upper} - v) + z^- (v - \text{lower})`. An infinite
    side's room is taken as :data:`_FAR`: nothing where its multiplier is zero (as it is where a
    back-end was not given the side), a bound too large to certify where it is not.
    """
    violation = complementarity = 0.0
    if upper is not None:
        room = upper - values
        violation = -float(_smallest(room))
        complementarity = float(_positive(z).dot(_minimum(room, _FAR)))
    if lower is not None:
        room = values - lower
        violation = max(violation, -float(_smallest(room)))
        complementarity += float(_positive(-z).dot(_minimum(room, _FAR)))
    return violation, complementarity


#: the room to an infinite side: finite, so that a zero multiplier times it is zero, and far
#: below overflow for any multiplier a back-end returns
_FAR = 1e150
_smallest = np.minimum.reduce  # ufunc methods called directly: a control step's arrays are tiny
_minimum = np.minimum


def _positive(z: Array) -> Array:
    return np.maximum(z, 0.0)


def estimate_multipliers(qp: QP, x: Array, *, near: float = 1e-7) -> tuple[Array, Array]:
    r"""Multipliers fitted to ``x``: least squares on the rows and bounds it holds, each of its side's sign.

    A row or finite bound within ``near`` (relative to ``1 + |bound|``) of its limit counts as
    held; :math:`\min_\lambda \|P x + q + C_{\text{held}}^T \lambda\|` over multipliers >= 0 at upper
    sides and <= 0 at lower ones (scipy's non-negative least squares, the lower sides' columns
    negated) gives them. Used for a back-end that returns none, and where a back-end's own are off.
    """
    held = _Active.near(qp, x, near)
    C, _ = held.rows(qp)
    if not C.shape[0]:
        return held.scatter(np.zeros(0), qp)
    from scipy.optimize import lsq_linear, nnls

    # the sign a side allows, +1 at an upper side (lambda >= 0) and -1 at a lower one (lambda <= 0):
    # with a lower side's column negated every multiplier is >= 0, a non-negative least squares
    sign = np.concatenate([np.full(count, side) for count, side in zip(held.counts(), (1.0, -1.0, 1.0, -1.0))])
    M, rhs = C.T * sign, -(qp.P.dot(x) + qp.q)
    try:  # Lawson-Hanson, compiled: 10x faster than the bounded least squares below on these sizes
        lam = nnls(M, rhs, maxiter=10 * M.shape[1] + 10)[0]
    except RuntimeError:  # its iteration limit (older scipy raise it): the same problem by BVLS
        lam = lsq_linear(M, rhs, bounds=(0.0, np.inf), method="bvls").x
    return held.scatter(sign * lam, qp)


def onto_active(qp: QP, x: Array, *, near: float = 1e-9) -> Array:
    """``x`` moved the least distance that puts it exactly on the rows and bounds it holds within ``near``.

    For a point that is optimal but meets its active rows only within a back-end's
    tolerance (violated by 1e-11, say): the correction is of the size of that violation,
    so the objective changes by as little; the caller certifies the result.
    """
    held = _Active.near(qp, x, near)
    C, d = held.rows(qp)
    if not C.shape[0]:
        return x
    r = d - C.dot(x)
    try:  # independent rows (the usual case): the normal equations, a k x k solve
        step = C.T.dot(np.linalg.solve(C.dot(C.T), r))
    except np.linalg.LinAlgError:  # dependent rows: the least-norm step by least squares
        step = np.linalg.lstsq(C, r, rcond=None)[0]
    return x + step


#: rounds of the polish: rows it violates join its active set, rows with a multiplier of the wrong sign leave
POLISH_ROUNDS = 5


def polish(
    qp: QP, x: Array, z: Array | None, z_box: Array | None, *, near: float = 1e-7
) -> tuple[Array, Array, Array] | None:
    """The optimum of ``qp`` on the active set the multipliers point to (module docstring), or ``None``.

    A row acts where its multiplier is larger than its slack (an interior point's complementary
    pairs) or where ``x`` holds it within ``near``. The equality-constrained QP on those rows is
    solved through its KKT system (:func:`_kkt_solve`: LU, or least squares where dependent rows
    make it singular); a row the result violates joins, a row whose multiplier came out negative leaves,
    for :data:`POLISH_ROUNDS` rounds at most. Returns ``(x, z, z_box)``, which the caller
    certifies; ``None`` when the KKT solve breaks down.
    """
    if z is None or z_box is None:
        z, z_box = estimate_multipliers(qp, x)
    active = _Active.acting(qp, x, z, z_box, near)
    n = qp.n
    for _ in range(POLISH_ROUNDS):
        C, d = active.rows(qp)
        k = C.shape[0]
        K = np.zeros((n + k, n + k))
        K[:n, :n] = qp.P
        K[:n, n:] = C.T
        K[n:, :n] = C
        rhs = np.concatenate((-qp.q, d))
        if not (np.isfinite(K).all() and np.isfinite(rhs).all()):
            return None  # a QP with NaN or inf (rows built unchecked): LAPACK is called unchecked below
        sol = _kkt_solve(K, rhs)
        if not np.isfinite(sol).all():
            return None
        x = sol[:n]
        z, z_box = active.scatter(sol[n:], qp)
        changed = active.revised(qp, x, z, z_box, near)
        if changed is None:
            break
        active = changed
    return x, z, z_box


#: the polish's KKT matrix is solved by LU where LAPACK's estimate of its reciprocal condition is above this;
#: the least squares below truncates nothing there either (its rank test is at machine epsilon)
KKT_RCOND = 1e-14


def _kkt_solve(K: Array, rhs: Array) -> Array:
    """``K s = rhs`` (finite ``K``, square), with one step of iterative refinement on the same factors.

    Where ``K`` is not numerically singular, by LU with partial pivoting (``getrf``/``getrs``):
    a fifth of the least squares' time on a polish at 100 inputs, and as accurate (on the
    random set's polished levels, whose flat directions leave ``K`` at condition 1e12-1e13,
    both are within the same 1e-4 of a solve refined in extended precision). Where
    dependent active rows make ``K`` singular, the least-norm least squares
    (:func:`_least_squares`), refined the same way: dependent rows are harmless there.
    """
    from scipy.linalg.lapack import get_lapack_funcs

    getrf, getrs, gecon = get_lapack_funcs(("getrf", "getrs", "gecon"), (K,))
    lu, pivots, info = getrf(K)
    if info == 0:
        rcond, info = gecon(lu, float(np.abs(K).sum(axis=0).max()), norm="O")
        if info == 0 and rcond > KKT_RCOND:
            sol = getrs(lu, pivots, rhs)[0]
            return sol + getrs(lu, pivots, rhs - K.dot(sol))[0]
    sol = _least_squares(K, rhs)
    return sol + _least_squares(K, rhs - K.dot(sol))


def _least_squares(K: Array, rhs: Array) -> Array:
    """The least-norm least-squares solution of ``K s = rhs`` (finite ``K``).

    LAPACK's complete orthogonal factorisation (``gelsy``, QR with column pivoting): the
    same least-norm answer as an SVD where ``K`` is rank deficient, 3-4x faster on a
    polish's KKT systems (tens of rows).
    """
    from scipy.linalg import lstsq

    return lstsq(K, rhs, lapack_driver="gelsy", check_finite=False)[0]


def _mask(present: object, size: int, mask) -> Array:
    """``mask()`` where the constraints are ``present``, else ``size`` times False."""
    if not present:
        return np.zeros(size, dtype=bool)
    with np.errstate(invalid="ignore"):  # comparisons with an infinite side are False (masked anyway)
        return mask()


def _near(side: Array, room: Array, near: float) -> Array:
    """Where a finite ``side`` is within ``near`` (relative to ``1 + |side|``): ``room`` is the distance to it."""
    return np.isfinite(side) & (room <= near * (1.0 + np.abs(side)))


class _Active(NamedTuple):
    """Constraints held as equalities: rows of ``G`` at their upper and lower sides, bounds at theirs (masks).

    Boolean masks, not index sets: set unions and differences are ``|`` and ``&`` (a polish
    round revises the set four times), and a mask indexes in the same ascending order.
    """

    row_up: Array
    row_down: Array
    box_up: Array
    box_down: Array

    @classmethod
    def near(cls, qp: QP, x: Array, near: float) -> _Active:
        """What ``x`` holds within ``near`` (relative to ``1 + |side|``)."""
        Gx = qp.G.dot(x) if qp.rows else None
        m, n = qp.rows, qp.n
        return cls(
            _mask(qp.rows, m, lambda: _near(qp.h, qp.h - Gx, near)),
            _mask(qp.rows and qp.g is not None, m, lambda: _near(qp.g, Gx - qp.g, near)),
            _mask(qp.ub is not None, n, lambda: _near(qp.ub, qp.ub - x, near)),
            _mask(qp.lb is not None, n, lambda: _near(qp.lb, x - qp.lb, near)),
        )

    @classmethod
    def acting(cls, qp: QP, x: Array, z: Array, z_box: Array, near: float) -> _Active:
        """What ``x`` holds within ``near``, and where a multiplier exceeds its side's slack."""
        held = cls.near(qp, x, near)
        Gx = qp.G.dot(x) if qp.rows else None
        m, n = qp.rows, qp.n
        return cls(
            held.row_up | _mask(qp.rows, m, lambda: np.isfinite(qp.h) & (z > qp.h - Gx)),
            held.row_down | _mask(qp.rows and qp.g is not None, m, lambda: np.isfinite(qp.g) & (-z > Gx - qp.g)),
            held.box_up | _mask(qp.ub is not None, n, lambda: np.isfinite(qp.ub) & (z_box > qp.ub - x)),
            held.box_down | _mask(qp.lb is not None, n, lambda: np.isfinite(qp.lb) & (-z_box > x - qp.lb)),
        )

    def revised(self, qp: QP, x: Array, z: Array, z_box: Array, near: float) -> _Active | None:
        """The set after one polish round: violated sides in, wrong-signed multipliers out; ``None`` if unchanged."""
        tiny = 1e-12 * (1.0 + float(np.max(np.abs(z), initial=0.0)) + float(np.max(np.abs(z_box), initial=0.0)))
        Gx = qp.G.dot(x) if qp.rows else None
        m, n = qp.rows, qp.n
        new = _Active(
            (self.row_up & (z >= -tiny)) | _mask(qp.rows, m, lambda: Gx - qp.h > near * (1.0 + np.abs(qp.h))),
            (self.row_down & (z <= tiny))
            | _mask(qp.rows and qp.g is not None, m, lambda: qp.g - Gx > near * (1.0 + np.abs(qp.g))),
            (self.box_up & (z_box >= -tiny))
            | _mask(qp.ub is not None, n, lambda: x - qp.ub > near * (1.0 + np.abs(qp.ub))),
            (self.box_down & (z_box <= tiny))
            | _mask(qp.lb is not None, n, lambda: qp.lb - x > near * (1.0 + np.abs(qp.lb))),
        )
        if all(np.array_equal(a, b) for a, b in zip(new, self)):
            return None
        return new

    def counts(self) -> tuple[int, int, int, int]:
        """How many constraints of each kind are held, in :meth:`rows`' order."""
        return tuple(int(np.count_nonzero(mask)) for mask in self)  # type: ignore[return-value]

    def rows(self, qp: QP) -> tuple[Array, Array]:
        """``(C, d)``: the held constraints as ``C x = d`` (a row of ``G`` as it is, a bound as a unit row)."""
        n = qp.n
        up, down, box_up, box_down = self.counts()
        parts = [
            (qp.G[self.row_up], qp.h[self.row_up]) if up else None,
            (qp.G[self.row_down], qp.g[self.row_down]) if down else None,
        ]
        for mask, count, side in ((self.box_up, box_up, qp.ub), (self.box_down, box_down, qp.lb)):
            if count:
                idx = np.flatnonzero(mask)
                unit = np.zeros((count, n))
                unit[np.arange(count), idx] = 1.0
                parts.append((unit, side[idx]))
        parts = [part for part in parts if part is not None]
        if not parts:
            return np.zeros((0, n)), np.zeros(0)
        return np.vstack([C for C, _ in parts]), np.concatenate([d for _, d in parts])

    def scatter(self, lam: Array, qp: QP) -> tuple[Array, Array]:
        """The multipliers ``lam`` of :meth:`rows`, back as signed ``(z, z_box)`` (the engine's convention)."""
        z, z_box = np.zeros(qp.rows), np.zeros(qp.n)
        k = 0
        for target, mask, count in zip((z, z, z_box, z_box), self, self.counts()):
            if count:  # one mask names each constraint once: a masked add (a row at both sides gets both)
                target[mask] += lam[k : k + count]
                k += count
        return z, z_box
