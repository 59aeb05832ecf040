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

**Margins.** A held, hard or bound row that is active at :math:`u_{k-1}` (or met
only within the back-end's tolerance) is given a margin :math:`\tau` =
:data:`MARGIN` (10⁻¹⁰), so :math:`z = 0` stays feasible; a row whose projection on
:math:`Z` vanishes cannot change any more and is left out of the QP. When a
back-end still misses a level, :mod:`hqp.methods.attempts` recovers (a wider
margin, other back-ends) and the solution records it. :math:`\epsilon = \lambda^2 +
\epsilon_0` is the damping plus a tiny regularisation that makes every QP strictly
convex. When :math:`Z` has no column left, the lower levels cannot move :math:`u`
and the cascade stops.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..backends import QP
from ..errors import SolverError
from ..level import Level
from ..linalg import null_space, weighted_equality_rows
from ..problem import Hierarchy
from ..solution import Recovery
from .attempts import Attempts

Array = NDArray[np.float64]

#: margin given to rows active at the previous level's solution [row units]: small
#: enough not to change what the levels below achieve, large enough to spare the
#: back-ends a point exactly on many rows at once
MARGIN = 1e-10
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
    hold_margin: float  #: the largest margin given to held rows (0 when none were held)


class _Rows(NamedTuple):
    """Inequality rows ``G u <= h`` with unit rows ``G``, so that margins and pruning are distances [m of u]."""

    G: Array
    h: Array


def solve_cascade(hierarchy: Hierarchy, attempts: Attempts, *, epsilon: float, rcond: float) -> CascadeResult:
    """Run the cascade of the module docstring on a validated hierarchy.

    Raises :class:`hqp.InfeasibleError` when the hard constraints admit no ``u`` and
    :class:`hqp.SolverError` when every attempt at a level failed.
    """
    n = hierarchy.n
    levels = hierarchy.levels
    u = np.zeros(n)
    Z: Array | None = None  # None: the identity, nothing fixed yet
    held: _Rows | None = None  # inequality rows held from the levels above
    hard = _unit_rows(hierarchy.G, hierarchy.h) if hierarchy.G is not None else None
    optimised = [False] * len(levels)
    solvers: list[str | None] = [None] * len(levels)
    recovered: list[Recovery] = []
    solve_time, iterations, hold_margin, accepted = 0.0, 0, 0.0, 0.0
    tolerance = attempts.preset.tolerance
    for k, level in enumerate(levels):
        if Z is not None and Z.shape[1] == 0:
            break  # no freedom left: the levels below cannot move u
        build = _LevelQP(level, u, Z, held, hard, hierarchy, epsilon, first=k == 0)
        outcome = attempts.solve(
            build,
            slot=k,
            relaxable=build.n_held > 0,
            check_feasible=_raise_if_infeasible(hierarchy) if k == 0 else None,
        )
        solve_time += outcome.solve_time
        iterations += outcome.iterations
        answer = outcome.answer
        if answer is None:
            name = hierarchy.names[k]
            raise SolverError(
                f"level {k} ({name!r}): no back-end solved it (tried: {'; '.join(outcome.failed)}); no u is returned",
                level=k,
                level_name=name,
                solver=attempts.backend.name,
                status=outcome.failed[0].split(": ", 1)[-1],
                attempts=tuple(outcome.failed),
            )
        if answer.failed:
            recovered.append(Recovery(k, hierarchy.names[k], tuple(answer.failed), answer.label))
        if build.n_held:
            hold_margin = max(hold_margin, MARGIN if answer.relaxed is None else answer.relaxed)
        tolerance = max(tolerance, answer.tolerance)
        accepted = max(accepted, answer.accepted)
        optimised[k], solvers[k] = True, answer.path
        z = answer.x[: build.nz]
        u = u + (z if Z is None else Z @ z)
        if k + 1 < len(levels):
            Z, held = _hold(level, u, Z, held, answer.tolerance, rcond)
    _check_hard(hierarchy, u, tolerance, attempts.backend.name, optimised, accepted)
    return CascadeResult(u, optimised, tuple(solvers), tuple(recovered), solve_time, iterations, hold_margin)


_NO_RHS = np.zeros(0)


class _LevelQP:
    """One level's QP in ``x = (z, w)``, built when called with the held rows' margin (``None``: :data:`MARGIN`).

    The rows other than the level's own are, in order: the held rows (``n_held`` of
    them, the only ones a wider margin applies to), the hard rows and, once ``Z`` is
    not the identity, the finite bounds; each in z-space with its right-hand side at
    ``u``, those whose projection vanished left out.
    """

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
        A, b = weighted_equality_rows(level)
        p = level.p
        nz = u.shape[0] if Z is None else Z.shape[1]
        M = A if Z is None else A @ Z
        r = b if first else b - A @ u
        if p:
            nx = nz + p
            P = np.zeros((nx, nx))
            P[:nz, :nz] = M.T @ M
            _, wg = level.weights()
            P.ravel()[nz * (nx + 1) :: nx + 1] = 1.0 if wg is None else wg
            q = np.zeros(nx)
            q[:nz] = -(M.T @ r)
        else:  # the common case: the products are the QP, no copies
            nx = nz
            P = M.T @ M
            q = -(M.T @ r)
        P.ravel()[:: nx + 1] += epsilon
        self.P, self.q, self.nz, self.p, self.first = P, q, nz, p, first

        if p:
            self.own_G = level.G if Z is None else level.G @ Z
            self.own_h = level.h if first else level.h - level.G @ u
        G: list[Array] = []
        h: list[Array] = []
        for rows in (held, hard):
            if rows is not None:
                G.append(rows.G if Z is None else rows.G @ Z)
                h.append(rows.h if first else rows.h - rows.G @ u)
        self.n_held = 0 if held is None else held.h.shape[0]
        self.box: tuple[Array, Array] | None = None
        if hierarchy.has_bounds:
            if Z is None:  # native box bounds on z
                self.box = (hierarchy.lb_or_inf - u, hierarchy.ub_or_inf - u)
            else:  # the finite bounds as unit rows in u, projected on Z
                up, down = hierarchy.finite_bounds
                if up is None:
                    G += [Z, -Z]
                    h += [hierarchy.ub - u, u - hierarchy.lb]
                else:
                    G += [Z[up], -Z[down]]
                    h += [hierarchy.ub_or_inf[up] - u[up], u[down] - hierarchy.lb_or_inf[down]]
        if len(G) > 1:
            G, h = np.concatenate(G), np.concatenate(h)
        elif G:
            G, h = G[0], h[0]
        else:
            G, h = np.zeros((0, nz)), _NO_RHS
        if Z is not None and G.shape[0]:
            # a unit row whose projection on Z vanished cannot move any more: it was met at the
            # level that fixed it, and kept it would hand the back-end a row 0 <= margin
            keep = (G * G).sum(axis=1) > PRUNE * PRUNE
            if not keep.all():
                self.n_held = int(keep[: self.n_held].sum())
                G, h = G[keep], h[keep]
        self.others_G, self.others_h = G, h

    def __call__(self, margin: float | None) -> QP:
        nz, p = self.nz, self.p
        h = self.others_h
        if not self.first:
            # rows active at u (or met within the tolerance the level above was accepted at)
            # get a margin, so that z = 0 is feasible; held rows get the wider one when asked
            h = np.maximum(h, MARGIN)
            if margin is not None and self.n_held:
                h[: self.n_held] = np.maximum(h[: self.n_held], margin)
        lb = ub = None
        if self.box is not None:
            lb, ub = self.box
            if not self.first:
                lb, ub = np.minimum(lb, -MARGIN), np.maximum(ub, MARGIN)
            if p:  # the slacks are free
                lb = np.concatenate((lb, np.full(p, -np.inf)))
                ub = np.concatenate((ub, np.full(p, np.inf)))
        if not p:
            if not h.shape[0]:
                return QP(self.P, self.q, None, None, lb, ub)
            return QP(self.P, self.q, self.others_G, h, lb, ub)
        rows = p + h.shape[0]
        G = np.zeros((rows, nz + p))
        G[:p, :nz] = self.own_G
        G[:p, nz:] = -np.eye(p)
        if h.shape[0]:
            G[p:, :nz] = self.others_G
        return QP(self.P, self.q, G, np.concatenate((self.own_h, h)), lb, ub)


def _hold(level: Level, u: Array, Z: Array | None, held: _Rows | None, tolerance: float, rcond: float):
    """What the level fixes for the levels below (module docstring): a smaller ``Z``, more held rows."""
    A, _ = weighted_equality_rows(level)
    fixed = A
    if level.p:
        G, h = level.G, level.h
        v = G @ u - h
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
        norms = np.sqrt((fixed * fixed).sum(axis=1))
        if not norms.all():  # rows of weight 0 fix nothing
            fixed, norms = fixed[norms > 0], norms[norms > 0]
        # unit rows: the rank test is against 1, whatever the rows' scales
        F = fixed / norms[:, None] if Z is None else (fixed / norms[:, None]) @ Z
        if F.shape[0]:
            null = null_space(F, rcond=rcond, scale=1.0)
            Z = null if Z is None else Z @ null
    return Z, held


def _unit_rows(G: Array, h: Array) -> _Rows:
    """``G u <= h`` with each row scaled to unit norm (zero rows kept as they are)."""
    norms = np.sqrt((G * G).sum(axis=1))
    norms[norms == 0] = 1.0
    return _Rows(G / norms[:, None], h / norms)


def _raise_if_infeasible(hierarchy: Hierarchy):
    def check() -> None:
        conflict = hierarchy.hard_conflict()
        if conflict is not None:
            raise conflict

    return check


def hard_violation(hierarchy: Hierarchy, u: Array) -> float:
    """Largest violation of the bounds and hard rows at ``u`` (0 when they hold)."""
    v = 0.0
    if hierarchy.lb is not None:
        v = max(v, float((hierarchy.lb - u).max()))
    if hierarchy.ub is not None:
        v = max(v, float((u - hierarchy.ub).max()))
    if hierarchy.G is not None:
        v = max(v, float((hierarchy.G @ u - hierarchy.h).max(initial=0.0)))
    return v


def _check_hard(
    hierarchy: Hierarchy, u: Array, tolerance: float, solver: str, optimised: list[bool], accepted: float = 0.0
) -> None:
    """The safety net: every level's QP held the hard rows, so the final ``u`` must too.

    Within what the levels' QP points were accepted at (``accepted``: the tolerance
    relative to the sizes of each QP's rows, which the hard rows are among), or the
    tolerance relative to the hard rows' own sizes, whichever is larger.
    """
    viol = hard_violation(hierarchy, u)
    if viol <= tolerance:
        return
    scale = 1.0
    for arr in (hierarchy.lb, hierarchy.ub, hierarchy.h):
        if arr is not None and arr.size:
            fin = arr[np.isfinite(arr)]
            scale = max(scale, 1.0 + float(np.max(np.abs(fin), initial=0.0)))
    if viol > max(tolerance * scale, accepted) + MARGIN * sum(optimised):
        k = max(i for i, done in enumerate(optimised) if done)
        raise SolverError(
            f"level {k}: the cascade left the hard constraints violated by {viol:.3g} "
            f"(tolerance {tolerance:g}); no u is returned",
            level=k,
            level_name=hierarchy.names[k],
            solver=solver,
            status="hard constraints violated",
        )
