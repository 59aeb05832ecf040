r"""The hierarchical QP, solved level by level (``method="hqp"``).

Level :math:`k` solves, over the correction :math:`z` and the slacks :math:`w` of
its own inequality rows,

.. math::

    \min_{z,w}\; \tfrac12\|W_A^{1/2}(A_k (u_{k-1} + Z z) - b_k)\|^2 + \tfrac12 \|W_G^{1/2} w\|^2
                 + \tfrac12 \epsilon (\|z\|^2 + \|w\|^2)

    \text{s.t.}\quad G_k (u_{k-1} + Z z) - w \le h_k,\qquad
    G_j (u_{k-1} + Z z) \le h_j + w_j^\star \;\; (j < k,\ \text{held rows}),\qquad
    \text{hard rows and bounds on } u_{k-1} + Z z .

**What a level fixes.** The residuals of a level at its optimum are unique: its
cost is a strictly convex function of the vector :math:`(A_k u - b_k,\ \max(0, G_k u - h_k))`,
each entry convex in :math:`u`, so two optima with different vectors would have a
better midpoint. Hence every optimum shares :math:`A_k u` and, for each inequality
row the level had to violate (:math:`w_i^\star > 0`), :math:`g_i^T u = h_i + w_i^\star`.
Both are *equalities* for the levels below: they shrink :math:`Z` to an orthonormal
basis of the null space of those rows (projected on the current :math:`Z`), so no
equality is ever handed to a back-end, dependent rows are harmless, and the later
QPs shrink. Only the rows the level met (:math:`w_i^\star = 0`) are held as
inequalities :math:`g_i^T u \le h_i`. Holding a violated row as the inequality
:math:`g_i^T u \le h_i + w_i^\star` instead, as a plain cascade does, leaves the
equality implied by a combination of other rows: a feasible set with no interior
in that direction, which is where active-set and interior-point back-ends fail.

**Margins.** A held, hard or bound side that ``u_{k-1}`` meets only within the tolerance
the level above was accepted at is moved onto :math:`u_{k-1}`, so that :math:`z = 0` is
feasible; a row whose projection on :math:`Z` vanishes cannot change any more and is left
out of the QP. The QP is handed over as it is, without a margin: a point that violates a
row of a level above by even :math:`10^{-10}` can cost a level in between
:math:`\lambda \cdot 10^{-10}` of its optimum, and its multiplier :math:`\lambda` can be large
(10⁴ on random hierarchies). Every level's answer is certified optimal
(:mod:`hqp.methods.certificate`); when a back-end misses a level or its answer is not
certified, :mod:`hqp.methods.attempts` recovers (a polish, the active sides given a margin
of :data:`~hqp.methods.attempts.MARGIN`, other back-ends, a margin of the back-end's
tolerance), polishes a point found with a margin back onto the rows as they are, and the
solution records it. :math:`\epsilon = \lambda^2 + \epsilon_0` is the damping plus a tiny
regularisation that makes every QP strictly convex. When :math:`Z` has no column left, the
lower levels cannot move :math:`u` and the cascade stops.
"""

from __future__ import annotations

from functools import cache
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from ..backends import QP
from ..errors import SolverError
from ..level import Level
from ..linalg import restricted_basis, weighted_equality_rows
from ..problem import Hierarchy
from ..solution import Recovery
from .attempts import MARGIN, Attempts

Array = NDArray[np.float64]

#: a projected row shorter than this (relative to the row) can no longer move: left out
PRUNE = 1e-10
#: an inequality row violated by more than this many tolerances counts as violated
#: (fixed as an equality below); within it, as met (held as an inequality)
VIOLATED = 10.0


class CascadeResult(NamedTuple):
    """``u`` and how each level was reached."""

    u: Array
    optimised: list[bool]
    level_solvers: tuple[str | None, ...]
    recovered: tuple[Recovery, ...]
    solve_time: float
    iterations: int
    hold_margin: float  #: the largest margin kept in an answer (0 when every answer holds the rows as they are)
    refined: tuple[int, ...] = ()  #: the levels whose back-end point was polished to hold the rows exactly
    #: the levels held as met that the level below could not meet (the sparse cascade): then solved on their own
    not_met_below: tuple[int, ...] = ()


class _Rows(NamedTuple):
    """Inequality rows ``G u <= h`` with unit rows ``G``, so that margins and pruning are distances [m of u]."""

    G: Array
    h: Array


def _unsolved(name: str, k: int, failed: list[str], solver: str, level: Level | None = None) -> SolverError:
    """The error of a level no attempt answered (``failed``: each attempt, ``"what: why"``).

    A level whose rows hold a NaN or an infinity (built unchecked: ``Level.from_arrays(...,
    check=False)``) is said to, first: that, not the back-ends, is why.
    """
    cause = "" if level is None else not_finite_cause(level)
    return SolverError(
        f"level {k} ({name!r}): {cause}no back-end solved it (tried: {'; '.join(failed)}); no u is returned",
        level=k,
        level_name=name,
        solver=solver,
        status=failed[0].split(": ", 1)[-1],
        attempts=tuple(failed),
    )


def not_finite_cause(level: Level) -> str:
    """``"its rows contain NaN or inf ...; "`` when they do (a level built unchecked), else ``""``."""
    entries = (level.A, level.b, level.G, level.h)
    if all(np.isfinite(x.data if sparse.issparse(x) else x).all() for x in entries):
        return ""
    return "its rows contain NaN or inf (a level built unchecked); "


def solve_cascade(hierarchy: Hierarchy, attempts: Attempts, *, epsilon: float, rcond: float) -> CascadeResult:
    """Run the cascade of the module docstring on a validated hierarchy.

    Raises :class:`hqp.InfeasibleError` when the hard constraints admit no ``u`` and
    :class:`hqp.SolverError` when every attempt at a level failed.
    """
    levels = hierarchy.levels
    u = np.zeros(hierarchy.n)
    Z: Array | None = None  # None: the identity, nothing fixed yet
    held: _Rows | None = None  # inequality rows held from the levels above
    hard = _unit_rows(hierarchy.G, hierarchy.h) if hierarchy.G is not None else None
    optimised = [False] * len(levels)
    solvers: list[str | None] = [None] * len(levels)
    recovered: list[Recovery] = []
    refined: list[int] = []
    reached: list[Array] = []  # u after each level: what a relaxed level below may not give away
    solve_time, iterations, hold_margin, accepted = 0.0, 0, 0.0, 0.0
    tolerance = attempts.preset.tolerance
    last = len(levels) - 1
    for k, level in enumerate(levels):
        if Z is not None and Z.shape[1] == 0:
            break  # no freedom left: the levels below cannot move u
        if _met_at(level, u, hierarchy, first=k == 0):  # its QP's optimum is z = 0: no back-end call
            optimised[k], solvers[k] = True, MET
            if k < last:
                reached.append(u)
                Z, held = _hold(level, u, Z, held, attempts.preset.tolerance, rcond)
            continue
        build = _LevelQP(level, u, Z, held, hard, hierarchy, epsilon, first=k == 0)
        outcome = attempts.solve(
            build,
            slot=k,
            keeps_above=None if k == 0 else _keeps_above(levels, reached, u, Z, build.nz, attempts.preset.gap),
            check_feasible=_raise_if_infeasible(hierarchy) if k == 0 else None,
        )
        solve_time += outcome.solve_time
        iterations += outcome.iterations
        answer = outcome.answer
        if answer is None:
            raise _unsolved(hierarchy.names[k], k, outcome.failed, attempts.backend.name, level)
        if answer.failed:
            recovered.append(Recovery(k, hierarchy.names[k], tuple(answer.failed), answer.label))
        if answer.relaxed is not None:
            hold_margin = max(hold_margin, answer.relaxed)
        if answer.refined:
            refined.append(k)
        tolerance = max(tolerance, answer.tolerance)
        accepted = max(accepted, answer.accepted)
        optimised[k], solvers[k] = True, answer.path
        z = answer.x if answer.x.shape[0] == build.nz else answer.x[: build.nz]
        u = u + (z if Z is None else Z.dot(z))
        if k < last:
            reached.append(u)
            Z, held = _hold(level, u, Z, held, answer.tolerance, rcond)
    _check_hard(hierarchy, u, tolerance, attempts.backend.name, optimised, accepted, hard)
    return CascadeResult(
        u, optimised, tuple(solvers), tuple(recovered), solve_time, iterations, hold_margin, tuple(refined)
    )


#: ``level_solvers`` of a level whose rows all held at the point from above (no QP was solved)
MET = "none (rows met)"
#: ``level_solvers`` of a level of inequality rows held as constraints of the level below, whose solve met them
#: (the sparse cascade: no QP of its own was solved)
MET_BELOW = "none (rows met below)"


def _met_at(level: Level, u: Array, hierarchy: Hierarchy, *, first: bool) -> bool:
    r"""A level of inequality rows only, each met at ``u``: its QP's unique optimum is :math:`z = 0, w = 0`.

    Its objective is :math:`\tfrac12 x^T P x` with :math:`P \succ 0` and no linear term (no
    equality rows), so a feasible :math:`x = 0` is its one minimiser, of cost 0. Below the
    first level :math:`z = 0` is feasible by construction (the sides are moved onto ``u``),
    and the level's own rows are at :math:`w = 0` exactly when :math:`G_k u \le h_k`; at the
    first, ``u = 0`` must also meet the bounds and the hard rows. The rows the level holds
    for the levels below are the same as after a solve (:func:`_hold`).
    """
    if not rows_met(level, level.G.dot(u)):
        return False
    return not first or hard_violation(hierarchy, u) == 0.0


def rows_met(level: Level, Gu: Array) -> bool:
    """The level has inequality rows only and each one that is on (weight > 0) holds: ``Gu <= h``.

    A NaN is not met: the QP path then names it.
    """
    if level.m or not level.p:
        return False
    v = Gu - level.h
    _, wg = level.weights()
    if wg is not None:
        v = v[wg > 0]  # a row of weight 0 is off
    return bool((v <= 0.0).all())


def _keeps_above(levels, reached: list[Array], u: Array, Z: Array | None, nz: int, gap: float):
    """For a point found with held rows relaxed: why it gives a level above more than that level's gap, or ``""``."""

    def judge(x: Array) -> str:
        after = u + (x[:nz] if Z is None else Z.dot(x[:nz]))
        for j, before in enumerate(reached):
            was, now = levels[j].cost(before), levels[j].cost(after)
            if now - was > gap * (1.0 + abs(was)):
                return f"it gives level {j} away {now - was:.2g} of its cost (more than its gap {gap:g})"
        return ""

    return judge


@cache
def _regularisation(n: int, epsilon: float) -> Array:
    """``epsilon * I``, shared (read-only) between solves of one size."""
    out = epsilon * np.eye(n)
    out.setflags(write=False)
    return out


class _LevelQP:
    """One level's QP in ``x = (z, w)``, built when called with a margin for the sides active at ``u`` (or ``None``).

    The rows other than the level's own are, in order: the held rows (``n_held`` of
    them, the only ones a wider margin applies to), the hard rows and, once ``Z`` is
    not the identity, the bounds as two-sided rows ``lb - u <= Z z <= ub - u``; each in
    z-space with its sides at ``u``, those whose projection vanished left out. ``c`` is
    the level's cost at ``x = 0``, the objective's constant.
    """

    __slots__ = ("G", "P", "box", "c", "first", "g", "h", "n_held", "nz", "own", "p", "q")

    def __init__(
        self,
        level: Level,
        u: Array,
        Z: Array | None,
        held: _Rows | None,
        hard: _Rows | None,
        hierarchy: Hierarchy,
        epsilon: float,
        *,
        first: bool,
    ) -> None:
        nz = u.shape[0] if Z is None else Z.shape[1]
        self._objective(level, u, Z, nz, epsilon, first)
        G, h, g = self._rows(u, Z, nz, held, hard, hierarchy, first)
        if Z is not None and G.shape[0]:
            # a unit row whose projection on Z vanished cannot move any more: it was met at the
            # level that fixed it, and kept it would hand the back-end a row 0 <= margin
            keep = _row_norms_squared(G) > PRUNE * PRUNE
            if not keep.all():
                self.n_held = int(keep[: self.n_held].sum())
                G, h = G[keep], h[keep]
                g = None if g is None else g[keep]
        self.G, self.h, self.g = G, h, g

    def _objective(self, level: Level, u: Array, Z: Array | None, nz: int, epsilon: float, first: bool) -> None:
        """``P``, ``q``, ``c`` over ``z`` (and the level's own slacks ``w``, with its rows ``own``)."""
        A, b = weighted_equality_rows(level)
        p = level.p
        M = A if Z is None else A.dot(Z)
        r = b if first else b - A.dot(u)
        if p:
            nx = nz + p
            P = np.zeros((nx, nx))
            P[:nz, :nz] = M.T.dot(M)
            _, wg = level.weights()
            P.ravel()[nz * (nx + 1) :: nx + 1] = 1.0 if wg is None else wg
            q = np.zeros(nx)
            q[:nz] = M.T.dot(-r)
            # its own rows over (z, w): G_k (u + Z z) - w <= h_k
            self.own = (level.G if Z is None else level.G.dot(Z), level.h if first else level.h - level.G.dot(u))
        else:  # the common case: the products are the QP, no copies
            nx = nz
            P = M.T.dot(M)
            q = M.T.dot(-r)
        P += _regularisation(nx, epsilon)
        self.P, self.q, self.nz, self.p, self.first = P, q, nz, p, first
        self.c = 0.5 * float(r.dot(r))

    def _rows(
        self,
        u: Array,
        Z: Array | None,
        nz: int,
        held: _Rows | None,
        hard: _Rows | None,
        hierarchy: Hierarchy,
        first: bool,
    ) -> tuple[Array, Array, Array | None]:
        """``G z <= h`` (``g <= G z`` where two-sided): the rows held from above, the hard rows, the bounds."""
        G: list[Array] = []
        h: list[Array] = []
        for rows in (held, hard):
            if rows is not None:
                G.append(rows.G if Z is None else rows.G.dot(Z))
                h.append(rows.h if first else rows.h - rows.G.dot(u))
        self.n_held = 0 if held is None else held.h.shape[0]
        one_sided = sum(block.shape[0] for block in h)
        self.box: tuple[Array, Array] | None = None
        g: Array | None = None
        bounds = hierarchy.bounds
        if bounds is not None:
            lower, upper = bounds.lower, bounds.upper
            if Z is None:  # native box bounds on z (u is zero at the first level)
                self.box = (lower, upper) if first else (lower - u, upper - u)
            else:  # the bounds as two-sided rows in u, projected on Z
                G.append(Z)
                h.append(upper - u)
                g = lower - u
                if one_sided:
                    g = np.concatenate((_infinite(one_sided, -1.0), g))
        if len(G) > 1:
            return np.concatenate(G), np.concatenate(h), g
        if G:
            return G[0], h[0], g
        return _no_rows(nz), _NO_RHS, g

    def __call__(self, margin: float | None) -> QP:
        nz, p = self.nz, self.p
        h, g = self.h, self.g
        if not self.first:
            # z = 0 is feasible: a side met at u only within the tolerance the level above was
            # accepted at is moved onto u; asked for a margin, every side is at least that far
            m = 0.0 if margin is None else margin
            h = np.maximum(h, m)
            if g is not None:
                g = np.minimum(g, -m)
        lb = ub = None
        if self.box is not None:
            lb, ub = self.box
            if not self.first:
                lb, ub = np.minimum(lb, -m), np.maximum(ub, m)
            if p:  # the slacks are free
                lb = np.concatenate((lb, _infinite(p, -1.0)))
                ub = np.concatenate((ub, _infinite(p, 1.0)))
        if not p:
            if not h.shape[0]:
                return QP(self.P, self.q, None, None, lb, ub, self.c)
            return QP(self.P, self.q, self.G, h, lb, ub, self.c, g)
        own_G, own_h = self.own
        G = np.zeros((p + h.shape[0], nz + p))
        G[:p, :nz] = own_G
        G[:p, nz:] = -np.eye(p)
        G[p:, :nz] = self.G
        if g is not None:
            g = np.concatenate((_infinite(p, -1.0), g))
        return QP(self.P, self.q, G, np.concatenate((own_h, h)), lb, ub, self.c, g)


@cache
def _infinite(m: int, sign: float) -> Array:
    """``m`` infinities of ``sign`` (read-only, shared): the absent side of rows or bounds."""
    out = np.full(m, np.copysign(np.inf, sign))
    out.setflags(write=False)
    return out


def _hold(level: Level, u: Array, Z: Array | None, held: _Rows | None, tolerance: float, rcond: float):
    """What the level fixes for the levels below (module docstring): a smaller ``Z``, more held rows."""
    A, _ = weighted_equality_rows(level)
    fixed = A
    if level.p:
        G, h = level.G, level.h
        v = G.dot(u) - h
        _, wg = level.weights()
        on = np.ones(level.p, dtype=bool) if wg is None else wg > 0  # weight 0: the row is off
        violated = on & (v > VIOLATED * tolerance * (1.0 + np.abs(h)))
        met = on & ~violated
        if violated.any():
            fixed = np.vstack([A, G[violated]])
        if met.any():
            new = _unit_rows(G[met], h[met] + np.maximum(v[met], 0.0))
            held = new if held is None else _Rows(np.vstack([held.G, new.G]), np.concatenate([held.h, new.h]))
    if fixed.shape[0]:
        norms = np.sqrt(_row_norms_squared(fixed))
        if not norms.all():  # rows of weight 0 fix nothing
            fixed, norms = fixed[norms > 0], norms[norms > 0]
        # unit rows: the rank test is against 1, whatever the rows' scales
        F = fixed / norms[:, None] if Z is None else (fixed / norms[:, None]).dot(Z)
        if F.shape[0]:
            Z = restricted_basis(Z, F, rcond=rcond, scale=1.0)
    return Z, held


_NO_RHS = np.zeros(0)
_NO_RHS.setflags(write=False)


@cache
def _no_rows(n: int) -> Array:
    out = np.zeros((0, n))
    out.setflags(write=False)
    return out


def _row_norms_squared(G: Array) -> Array:
    return np.add.reduce(G * G, axis=1)


def _unit_rows(G: Array, h: Array) -> _Rows:
    """``G u <= h`` with each row scaled to unit norm (zero rows kept as they are)."""
    norms = np.sqrt(_row_norms_squared(G))
    norms[norms == 0] = 1.0
    return _Rows(G / norms[:, None], h / norms)


def _raise_if_infeasible(hierarchy: Hierarchy):
    def check() -> None:
        conflict = hierarchy.hard_conflict()
        if conflict is not None:
            raise conflict

    return check


def hard_violation(hierarchy: Hierarchy, u: Array, rows: _Rows | None = None) -> float:
    """Largest violation of the bounds and hard rows at ``u`` (0 when they hold).

    With ``rows`` (the hard rows scaled to unit norm, as the levels' QPs hold them) a
    row's violation is a distance in ``u``, the unit the QPs' answers were accepted in.
    """
    v = 0.0
    if hierarchy.lb is not None:
        v = max(v, float((hierarchy.lb - u).max()))
    if hierarchy.ub is not None:
        v = max(v, float((u - hierarchy.ub).max()))
    G, h = (hierarchy.G, hierarchy.h) if rows is None else rows
    if G is not None:
        v = max(v, float((G.dot(u) - h).max(initial=0.0)))
    return v


def _check_hard(
    hierarchy: Hierarchy,
    u: Array,
    tolerance: float,
    solver: str,
    optimised: list[bool],
    accepted: float = 0.0,
    hard: _Rows | None = None,
) -> None:
    """The safety net: every level's QP held the hard rows, so the final ``u`` must too.

    Within what the levels' QP points were accepted at (``accepted``: the tolerance
    relative to the sizes of each QP's rows, which the hard rows are among), or the
    tolerance relative to the hard rows' own sizes, whichever is larger. The rows are
    measured as the QPs hold them, ``hard`` (unit rows): a row of norm 4 accepted 1e-7
    away from its side is 4e-7 off in its own units, and no less met.
    """
    viol = hard_violation(hierarchy, u, hard)
    if viol <= tolerance:
        return
    scale = 1.0
    for arr in (hierarchy.lb, hierarchy.ub, None if hard is None else hard.h):
        if arr is not None and arr.size:
            fin = arr[np.isfinite(arr)]
            scale = max(scale, 1.0 + float(np.max(np.abs(fin), initial=0.0)))
    if viol > max(tolerance * scale, accepted) + MARGIN * sum(optimised):  # margins kept where no polish was
        k = max(i for i, done in enumerate(optimised) if done)
        raise SolverError(
            f"level {k}: the cascade left the hard constraints violated by {viol:.3g} "
            f"(tolerance {tolerance:g}); no u is returned",
            level=k,
            level_name=hierarchy.names[k],
            solver=solver,
            status="hard constraints violated",
        )
