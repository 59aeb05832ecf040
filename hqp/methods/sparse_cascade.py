r"""The hierarchical QP for large sparse problems: the levels above held as constraints, not as a null space.

The dense cascade (:mod:`hqp.methods.cascade`) projects each level into the null
space of those above, an orthonormal basis :math:`Z` of size :math:`n \times (n - r)`:
every later QP is dense, and its cost grows as :math:`n^3`. A team's rows are sparse
(an obstacle row touches one robot, a pair or a formation edge two, only the
barycenter all), and so is the whole problem once the higher levels' optima are kept
as rows instead. Level :math:`k` solves, over :math:`x = (u, w, r)`,

.. math::

    \min\; \tfrac12 r^T W_A r + \tfrac12 w^T W_G w + \tfrac12\epsilon\|u\|^2
    \quad\text{s.t.}\quad A_k u - r = b_k,\quad G_k u - w \le h_k,

    A_j u = A_j u^\star_j,\quad G_j u \le h_j + w^\star_j + \tau \;\;(j < k),
    \qquad lb \le u \le ub,\quad G u \le h,

with :math:`u^\star_j, w^\star_j` the optimum of level :math:`j`. The residuals
:math:`r` as variables keep the Hessian diagonal (the barycenter's two dense rows do
not fill :math:`A^T A`); the held rows are the levels' own, as sparse as they came.
What a level fixes is what the dense cascade fixes (its residual vector is unique,
see there), so both give the same lexicographic optimum; :math:`\tau` is a margin of
the back-end's tolerance that keeps :math:`u^\star_{k-1}` feasible. The QPs go to a
sparse interior-point back-end through qpsolvers (PIQP, else Clarabel), in CSC.

Each level's answer is checked (bounds, hard rows, held rows within the tolerance);
a level the back-end misses is solved by the next sparse back-end, and when none
answers the caller falls back to the dense cascade, recording it.

A level of inequality rows only that is not met at the point from above is first *held
as met*: its rows go to the next level's QP as constraints :math:`G_k u \le h_k + \tau`.
When that QP's point meets them, the level's optimum is :math:`w = 0` (no point costs it
less) and what it holds below is what its own solve would hold: one QP fewer
(:data:`~hqp.methods.cascade.MET_BELOW`). When the next level's first back-end finds no
such point, they are dropped and the level is solved on its own; :class:`Speculation`
remembers it for the solver's next solves.
"""

from __future__ import annotations

import importlib.util
import math
import time
from collections.abc import Sequence
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from ..errors import SolverError
from ..problem import Hierarchy
from ..solution import Recovery
from .cascade import MET, MET_BELOW, CascadeResult, not_finite_cause, rows_met

Array = NDArray[np.float64]

#: back-ends that take sparse matrices and solve to high accuracy, in the order tried
SPARSE_SOLVERS = ("piqp", "clarabel")
#: the accuracy asked of them (their primal and dual feasibility, absolute)
TOLERANCE = 1e-9


def available() -> list[str]:
    """The installed back-ends of :data:`SPARSE_SOLVERS` (found once per process, not imported)."""
    return list(_available())


@cache
def _available() -> tuple[str, ...]:
    return tuple(s for s in SPARSE_SOLVERS if importlib.util.find_spec(s) is not None)


def prepare() -> None:
    """Import now what the first sparse solve imports: qpsolvers (100-200 ms: it imports every back-end it finds)."""
    import qpsolvers  # noqa: F401


def _settings(solver: str) -> dict:
    if solver == "piqp":
        return {"eps_abs": TOLERANCE, "eps_rel": 0.0}
    if solver == "clarabel":
        return {"tol_feas": TOLERANCE, "tol_gap_abs": TOLERANCE, "tol_gap_rel": 0.0}
    return {}


def _solve_qp(problem: Any, solvers: Sequence[str]) -> tuple[Array | None, str, list[str]]:
    """The first back-end's answer that ``problem`` (a ``qpsolvers.Problem``) accepts: ``(x, solver, misses)``."""
    import qpsolvers

    misses = []
    for name in solvers:
        try:
            sol = qpsolvers.solve_problem(problem, solver=name, **_settings(name))
        except Exception as exc:  # a back-end's own failure is a miss, reported with its message
            misses.append(f"{name} (sparse): {type(exc).__name__}: {exc}")
            continue
        if sol.found and sol.x is not None and np.all(np.isfinite(sol.x)):
            return sol.x, name, misses
        misses.append(f"{name} (sparse): no solution found")
    return None, "", misses


def solve_sparse_cascade(
    hierarchy: Hierarchy, solvers: Sequence[str], *, epsilon: float, speculation: Speculation | None = None
) -> CascadeResult:
    """Every level of ``hierarchy`` in turn (module docstring); raises :class:`SolverError` when one is missed.

    ``solvers``: sparse back-ends tried in order at each level (names of qpsolvers); ``speculation``: which
    levels to hold as met, learnt over earlier solves (a persistent solver's; ``None``: every one that may be).
    """
    speculation = Speculation() if speculation is None else speculation
    n = hierarchy.n
    lb = hierarchy.lb if hierarchy.lb is not None else np.full(n, -np.inf)
    ub = hierarchy.ub if hierarchy.ub is not None else np.full(n, np.inf)
    hard_G = sparse.csr_matrix(hierarchy.G) if hierarchy.G is not None else None
    held = _Held()
    used: list[str | None] = [None] * len(hierarchy.levels)
    optimised = [False] * len(hierarchy.levels)
    u = np.zeros(n)
    start = time.perf_counter()
    last = len(hierarchy.levels) - 1
    recovered: list[Recovery] = []
    pending: list[int] = []  # inequality levels held as met, to be confirmed by the next solve (module docstring)
    mark = held.mark()
    plain = -1  # a level whose speculation failed: solved on its own
    not_met_below: list[int] = []  # each such level, said in the result
    k = 0
    while k <= last:
        level = hierarchy.levels[k]
        A, G = level.sparse()
        if not pending and k < last and _met(level, G, u, lb, ub, hard_G, hierarchy.h, first=k == 0):
            # every row met at the point above: w = 0 is optimal, and what the level holds for the
            # levels below (G u <= h, widened by tau) does not depend on the point; no QP is needed
            used[k], optimised[k] = MET, True
            held.hold(level, A, G, u)
            k += 1
            continue
        if k < last and k != plain and _speculable(level) and (pending or speculation.allowed(k)):
            if not pending:
                mark = held.mark()
            pending.append(k)
            held.hold_met(level, G)
            k += 1
            continue
        problem = _level_problem(level, A, G, hierarchy, hard_G, lb, ub, held, epsilon, scale=_scale(level, A, G, u))
        x, name, misses = _solve_qp(problem, solvers[:1] if pending else solvers)
        viol = (
            math.nan
            if x is None
            else float(np.max([_bounds_violation(x[:n], lb, ub, hard_G, hierarchy.h), held.violation(x[:n])]))
        )
        held_met = x is not None and viol <= _allowed(x[:n])  # every bound, hard and held row met (a NaN is not)
        if pending and not held_met:  # the levels held as met may not be: each solved in turn, from the first
            speculation.missed(pending[0])
            not_met_below.append(pending[0])
            held.restore(mark)
            k = plain = pending[0]
            pending = []
            continue
        if x is None:
            raise SolverError(
                f"level {k} ({hierarchy.names[k]!r}): {not_finite_cause(level)}no sparse back-end solved it "
                f"(tried: {'; '.join(misses)})",
                level=k,
                level_name=hierarchy.names[k],
                solver=",".join(solvers),
                status="not solved",
                attempts=tuple(misses),
            )
        u = x[:n]
        if not held_met:
            raise SolverError(
                f"level {k} ({hierarchy.names[k]!r}): {name} (sparse) left the constraints violated by {viol:.3g}",
                level=k,
                level_name=hierarchy.names[k],
                solver=name,
                status="constraints violated",
            )
        for j in pending:  # the point met their rows (within the held margin): w = 0 was their optimum
            used[j], optimised[j] = MET_BELOW, True
        if pending:
            speculation.met(pending[0])
        pending = []
        used[k], optimised[k] = f"{name} (sparse)", True
        if misses:  # a back-end before it missed this level: said, as the dense cascade's recovery is
            recovered.append(Recovery(k, hierarchy.names[k], tuple(misses), f"{name} (sparse)"))
        if k < last:
            held.hold(level, A, G, u)
        k += 1
    elapsed = time.perf_counter() - start
    return CascadeResult(
        u, optimised, tuple(used), tuple(recovered), elapsed, 0, 10 * TOLERANCE, (), tuple(not_met_below)
    )


class Speculation:
    """Which levels the sparse cascade holds as met (module docstring), learnt over a solver's solves.

    A control loop's hierarchy changes little from one step to the next: a level whose rows
    the level below could not meet is solved on its own for the next 2, 4, ... 64 solves
    (doubling with each miss in a row), then held as met again. A wrong guess costs time,
    never the answer.
    """

    LONGEST = 64

    def __init__(self) -> None:
        self._left: dict[int, int] = {}  # level -> solves it is still solved on its own
        self._misses: dict[int, int] = {}  # level -> misses in a row

    def allowed(self, level: int) -> bool:
        """Whether to hold ``level`` as met in this solve (counts one solve of its wait down)."""
        left = self._left.get(level, 0)
        if left:
            self._left[level] = left - 1
            return False
        return True

    def missed(self, level: int) -> None:
        misses = self._misses.get(level, 0) + 1
        self._misses[level] = misses
        self._left[level] = min(self.LONGEST, 2**misses)

    def met(self, level: int) -> None:
        self._misses.pop(level, None)


def _allowed(u: Array) -> float:
    """The largest violation of the bounds, hard and held rows an answer ``u`` may show."""
    return 100 * TOLERANCE * (1.0 + float(np.abs(u).max(initial=0.0)))


def _speculable(level: Any) -> bool:
    """A level of inequality rows only, each on (weight > 0): held as met, it holds ``G u <= h`` (module docstring)."""
    if level.m or not level.p:
        return False
    _, wg = level.weights()
    return wg is None or bool((wg > 0).all())


def _met(level: Any, G, u: Array, lb: Array, ub: Array, hard_G, hard_h, *, first: bool) -> bool:
    """A level of inequality rows only, each met at ``u`` (``u = 0`` at the first level, which must meet the rest)."""
    if not rows_met(level, G @ u):
        return False
    return not first or _bounds_violation(u, lb, ub, hard_G, hard_h) == 0.0


class _Held:
    """The rows of the levels above, held at what they reached: equalities ``A u = A u*``, inequalities widened."""

    def __init__(self) -> None:
        self.A: list[sparse.csr_matrix] = []
        self.b: list[Array] = []
        self.G: list[sparse.csr_matrix] = []
        self.h: list[Array] = []

    def hold(self, level: Any, A: sparse.csr_matrix, G: sparse.csr_matrix, u: Array) -> None:
        if level.m:
            self.A.append(A)
            self.b.append(A @ u)
        if level.p:
            # met rows stay met; a violated row may not get worse
            self._hold_rows(G, level.h, np.maximum(level.h, G @ u))

    def hold_met(self, level: Any, G: sparse.csr_matrix) -> None:
        """A level's inequality rows held as met: ``G u <= h``, what :meth:`hold` holds at ``w = 0``."""
        self._hold_rows(G, level.h, level.h)

    def _hold_rows(self, G: sparse.csr_matrix, h: Array, reached: Array) -> None:
        """``G u <= reached`` widened by tau (of ``h``'s size), which keeps the point that reached it feasible."""
        self.G.append(G)
        self.h.append(reached + 10 * TOLERANCE * (1.0 + np.abs(h)))

    def mark(self) -> tuple[int, int]:
        return len(self.A), len(self.G)

    def restore(self, mark: tuple[int, int]) -> None:
        """The rows held before :meth:`mark` was taken, and no others."""
        del self.A[mark[0] :], self.b[mark[0] :], self.G[mark[1] :], self.h[mark[1] :]

    def violation(self, u: Array) -> float:
        """The largest violation of the held rows at ``u`` (NaN when a row holds one: never taken as met)."""
        worst = [0.0]
        worst += [np.max(np.abs(Aj @ u - bj), initial=0.0) for Aj, bj in zip(self.A, self.b)]
        worst += [np.max(Gj @ u - hj, initial=0.0) for Gj, hj in zip(self.G, self.h)]
        return float(np.max(worst))  # numpy's max keeps a NaN, Python's max() may drop it


def _scale(level: Any, A, G, u: Array) -> float:
    r"""What the level's objective is divided by: its cost at the point from above, when that exceeds 1.

    The back-ends stop on *absolute* residuals (:data:`TOLERANCE`): a level whose cost is
    :math:`10^5` (a barycenter asked to move faster than the bounds let it) is then solved
    to a relative :math:`10^{-14}`, which PIQP reaches in 51 interior-point iterations
    instead of 10 (1000 robots: 300 ms instead of 70). Dividing the objective by a
    positive number changes neither its minimiser nor the constraints; the cost at the
    point above bounds the optimum, so the scaled optimum is at most 1.
    """
    wa, wg = level.weights()
    cost = 0.0
    if level.m:
        r = A @ u - level.b
        cost += float(r.dot(r) if wa is None else (wa * r).dot(r))
    if level.p:
        v = np.maximum(G @ u - level.h, 0.0)
        cost += float(v.dot(v) if wg is None else (wg * v).dot(v))
    return max(1.0, 0.5 * cost) if math.isfinite(cost) else 1.0


def _level_problem(
    level: Any, A, G, hierarchy: Hierarchy, hard_G, lb: Array, ub: Array, held: _Held, epsilon: float, scale: float
):
    """A level's QP over ``x = (u, w, r)``: its rows with their slacks, the rows held from above, the hard rows.

    Its objective divided by ``scale`` (:func:`_scale`).
    """
    import qpsolvers

    n, m, p = hierarchy.n, level.m, level.p
    wa, wg = level.weights()
    diag = np.concatenate(
        (np.full(n, epsilon), np.ones(p) if wg is None else wg + epsilon, np.ones(m) if wa is None else wa)
    )
    N = n + p + m
    eq, ineq = _Rows(N), _Rows(N)
    if m:
        eq.add(A, level.b, identity=(n + p, -1.0))  # A u - r = b
    for Aj, bj in zip(held.A, held.b):
        eq.add(Aj, bj)
    if p:
        ineq.add(G, level.h, identity=(n, -1.0))  # G u - w <= h
    for Gj, hj in zip(held.G, held.h):
        ineq.add(Gj, hj)
    if hard_G is not None:
        ineq.add(hard_G, hierarchy.h)
    return qpsolvers.Problem(
        _diagonal(diag / scale),
        np.zeros(N),
        *ineq.matrix(),
        *eq.matrix(),
        np.concatenate((lb, np.full(p + m, -np.inf))),
        np.concatenate((ub, np.full(p + m, np.inf))),
    )


def _diagonal(values: Array) -> sparse.csc_matrix:
    """``diag(values)`` in CSC, from its arrays (``scipy.sparse.diags`` goes through DIA and CSR)."""
    k = values.shape[0]
    return sparse.csc_matrix((values, np.arange(k), np.arange(k + 1)), shape=(k, k))


class _Rows:
    """Row blocks ``[M | 0 | s I]`` of a level's QP, stacked as CSR arrays and made one CSC matrix.

    Built from the blocks' own CSR arrays (no triplets, no sort): scipy's constructors
    checked and converted every block on each level of each solve (a third of the
    sparse cascade's time at 100 robots).
    """

    def __init__(self, columns: int) -> None:
        self.columns = columns
        self.data: list[Array] = []
        self.indices: list[Array] = []
        self.lengths: list[Array] = []  # entries per row
        self.rhs: list[Array] = []
        self.count = 0

    def add(self, M: sparse.csr_matrix, rhs: Array, identity: tuple[int, float] | None = None) -> None:
        """``M`` on the first columns (u), and ``sign * I`` from column ``start`` when ``identity = (start, sign)``."""
        M = sparse.csr_matrix(M) if M.format != "csr" else M
        if not M.has_canonical_format:  # a caller's CSR may repeat an entry or leave a row unsorted
            M = M.copy()
            M.sum_duplicates()
        k = M.shape[0]
        data, indices, lengths = M.data, M.indices, np.diff(M.indptr)
        if identity is not None:  # each row's identity entry after its own (its column is past u's: still sorted)
            start, sign = identity
            at = M.indptr[1:] + np.arange(k)  # row i's entry: after its own, and after the i entries put before it
            own = np.ones(M.nnz + k, dtype=bool)
            own[at] = False
            data, indices = np.empty(M.nnz + k), np.empty(M.nnz + k, dtype=M.indices.dtype)
            data[own], data[at] = M.data, sign
            indices[own], indices[at] = M.indices, np.arange(start, start + k)
            lengths = lengths + 1
        self.data.append(data)
        self.indices.append(indices)
        self.lengths.append(lengths)
        self.rhs.append(np.asarray(rhs, dtype=np.float64))
        self.count += k

    def matrix(self) -> tuple[sparse.csc_matrix | None, Array | None]:
        if not self.count:
            return None, None
        indptr = np.zeros(self.count + 1, dtype=np.int64)
        np.cumsum(np.concatenate(self.lengths), out=indptr[1:])
        data, indices = np.concatenate(self.data), np.concatenate(self.indices).astype(np.int64, copy=False)
        rows = sparse.csr_matrix((data, indices, indptr), shape=(self.count, self.columns))
        return rows.tocsc(), np.concatenate(self.rhs)


def _bounds_violation(u: Array, lb: Array, ub: Array, hard_G, hard_h) -> float:
    """The largest violation at ``u`` of the bounds and the hard rows (NaN kept, as :meth:`_Held.violation`)."""
    worst = [np.max(lb - u, initial=0.0), np.max(u - ub, initial=0.0)]
    if hard_G is not None:
        worst.append(np.max(hard_G @ u - hard_h, initial=0.0))
    return float(np.max(worst))
