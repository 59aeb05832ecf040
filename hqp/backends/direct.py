"""Direct paths to the hot back-ends: no per-call conversions, persistent workspaces.

qpsolvers rebuilds the problem and the solver on every call (15-40 us on a
2-variable QP, and a sparse conversion for OSQP); a control loop solves the same
structure every step, so these classes keep what can be kept.
"""

from __future__ import annotations

import os
import sys
import time
from contextlib import contextmanager
from functools import cache
from typing import Any, ClassVar

import numpy as np
from scipy import sparse

from .base import QP, Backend, OneSided, QPResult

#: DAQP and OSQP take "infinite" as a large number
BIG = 1e30
#: DAQP's exit flag for "optimal, found after cycling; may violate a row by more than
#: primal_tol" (DAQP_EXIT_OPTIMAL_INEXACT)
INEXACT = 4


def _bounds_or_inf(qp: QP) -> tuple[np.ndarray, np.ndarray]:
    n = qp.n
    lb = qp.lb if qp.lb is not None else np.full(n, -np.inf)
    ub = qp.ub if qp.ub is not None else np.full(n, np.inf)
    return lb, ub


@contextmanager
def silence_c_stdout():
    """Silence what C code prints on file descriptor 1.

    OSQP 1.1 prints "Polishing not needed" even with ``verbose=False``.
    """
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def daqp_arguments(qp: QP) -> tuple[np.ndarray, ...]:
    """``(H, f, A, bupper, blower, sense)`` for ``daqp.solve``: bounds first, as DAQP's simple bounds.

    DAQP takes infinite bounds as they are (checked in the test suite through the
    unbounded slacks of the cascade). Its wrapper asks for writable buffers: the bounds
    and the flags it gets are its own copies (the QP's may be the caller's, or shared).
    """
    n = qp.n
    has_box = qp.lb is not None or qp.ub is not None
    mg = qp.rows
    g = (qp.g if qp.g is not None else _minus_inf(mg)) if mg else None
    if has_box:
        lb, ub = _bounds_or_inf(qp)
        bu = np.concatenate((ub, qp.h)) if mg else ub.copy()
        bl = np.concatenate((lb, g)) if mg else lb.copy()
    else:
        bu = qp.h.copy() if mg else np.zeros(0)
        bl = g.copy() if mg else np.zeros(0)
    A = qp.G if mg else no_rows(n)
    return qp.P, qp.q, A, bu, bl, np.zeros(bu.shape[0], dtype=np.intc)


@cache
def _minus_inf(m: int) -> np.ndarray:
    out = np.full(m, -np.inf)
    out.setflags(write=False)  # only ever copied
    return out


@cache
def no_rows(n: int) -> np.ndarray:
    """DAQP's row matrix of a QP without rows, ``(0, n)``: one per size (empty: nothing for DAQP to write into)."""
    return np.zeros((0, n))


def quadprog_arguments(
    qp: QP, rows: OneSided | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """``(G, a, C, b)`` for ``quadprog.solve_qp`` (``min 1/2 x'Gx - a'x``, ``C' x >= b``).

    The columns of ``C``: the one-sided rows (:meth:`QP.one_sided`), then the finite lower
    bounds, then the finite upper bounds (:func:`quadprog_multipliers` reads them back).
    """
    n = qp.n
    blocks, rhs = [], []
    rows = qp.one_sided() if rows is None else rows
    if rows.h.shape[0]:
        blocks.append(-rows.G)
        rhs.append(-rows.h)
    for sign, bound in ((1.0, qp.lb), (-1.0, qp.ub)):
        if bound is not None:
            keep = np.isfinite(bound)
            signed = _signed_eye(n, sign)
            if keep.all():  # the common case: no boolean indexing
                blocks.append(signed)
                rhs.append(bound if sign > 0 else -bound)
            else:
                blocks.append(signed[keep])
                rhs.append(sign * bound[keep])
    if not blocks:  # quadprog rejects an empty (n, 0) matrix
        return qp.P, -qp.q, None, None
    return qp.P, -qp.q, np.vstack(blocks).T, np.concatenate(rhs)


def quadprog_multipliers(qp: QP, lagrangian: np.ndarray, rows: OneSided) -> tuple[np.ndarray, np.ndarray]:
    """``(z, z_box)`` from quadprog's multipliers, one >= 0 per column of :func:`quadprog_arguments`' ``C``."""
    k = rows.h.shape[0]
    z = rows.signed(lagrangian[:k], qp.rows)
    z_box = np.zeros(qp.n)
    for sign, bound in ((-1.0, qp.lb), (1.0, qp.ub)):  # x >= lb acts downwards, -x >= -ub upwards
        if bound is not None:
            keep = np.flatnonzero(np.isfinite(bound))
            z_box[keep] += sign * lagrangian[k : k + keep.shape[0]]
            k += keep.shape[0]
    return z, z_box


@cache
def _signed_eye(n: int, sign: float) -> np.ndarray:
    out = sign * np.eye(n)
    out.setflags(write=False)  # shared between calls
    return out


class DaqpBackend(Backend):
    """DAQP (dual active set) through ``daqp.solve``, its public one-call API.

    Stateless per call: the same QP gives the same point, bit for bit. ``daqp.Model``
    (DAQP's persistent workspace) was measured against it on the paper's 2-variable
    QPs and saves nothing there (``update`` + ``solve`` 5.1 us, ``daqp.solve`` 4.9 us;
    see docs/engine.md), so the simpler, path-independent call is kept.

    Exit flag 4 (optimal after cycling, possibly violating a row by more than
    ``primal_tol``) counts as found: the cascade checks every back-end's point
    against its own tolerance anyway, and recovers when it is violated.

    DAQP works on the dual, through a Cholesky factor of ``P``. The cascade's
    Hessians are ``M'M + 1e-10 I``, singular but for the regularisation, and on them
    DAQP may declare a feasible QP infeasible: 80 of the 538 levels of 150 random
    feasible hierarchies (``hqp.bench.problems.feasible_problem``, seeds 7000-7149; 68 of
    the hierarchies), 2026-12-21. It is then asked again with proximal iterations
    (``eps_prox = 1e-4``, DAQP's remedy for singular Hessians), which answer nearly all of
    them (the rest with a margin on the held rows); the first call stays without them,
    because their point is accurate in the level's cost but not in its flat directions
    (the commands of a mission moved by up to 2e-4 rad/s). The retry's proximal iterations stop at
    ``eta_prox = 1e-10``: at DAQP's default, 1e-6, 19 of its 125 points on 200 random
    feasible hierarchies fell short of the certificate and needed a polish (none now; the
    150 of another seed range solved in 0.6 of the time, the same worst level error).
    """

    name = "daqp"
    retry_settings = ({"eps_prox": 1e-4, "eta_prox": 1e-10},)
    _STATUS: ClassVar[dict[int, str]] = {
        1: "optimal",
        2: "optimal (soft)",
        4: "optimal (inexact)",
        -1: "infeasible",
        -2: "cycling",
        -3: "unbounded",
        -4: "iteration limit",
        -5: "nonconvex",
        -6: "initial point infeasible",
        -7: "time limit",
        -8: "setup failed",
    }

    @classmethod
    def status(cls, flag: int) -> str:
        """What DAQP's exit ``flag`` means, as a :class:`QPResult`'s ``status`` says it."""
        return cls._STATUS.get(flag, f"exit flag {flag}")

    def __init__(self, settings: dict[str, Any] | None = None) -> None:
        super().__init__(settings)
        import daqp

        #: ``daqp.solve`` itself (the small cascade calls it too: :mod:`hqp.methods.small_cascade`)
        self.daqp_solve = daqp.solve

    def solve(self, qp: QP, slot: int = 0) -> QPResult:
        H, f, A, bu, bl, sense = daqp_arguments(qp)
        t0 = time.perf_counter()
        x, _, flag, info = self.daqp_solve(H, f, A, bu, bl, sense, **self.settings)
        dt = time.perf_counter() - t0
        if flag == 1 or flag == INEXACT:  # inexact: the certificate judges x
            z, z_box = _split_multipliers(info["lam"], qp, qp.lb is not None or qp.ub is not None)
            return QPResult(x, True, self._STATUS[flag], dt, info["iterations"], z, z_box)
        return QPResult(None, False, self.status(flag), dt, info.get("iterations", 0))


def _split_multipliers(lam: np.ndarray, qp: QP, box_first: bool) -> tuple[np.ndarray, np.ndarray]:
    """``(z, z_box)`` from one signed vector over the box (first, when ``box_first``) and the rows ``G``.

    DAQP, ProxQP and OSQP give one multiplier per two-sided row, positive where the upper
    side acts, as the engine's convention is: the box's are ``z_box``, the rows' ``z``.
    """
    n = qp.n
    if box_first:
        return lam[n:], lam[:n]
    mg = qp.rows
    return lam[:mg], (lam[mg:] if lam.shape[0] > mg else np.zeros(n))


class QuadprogBackend(Backend):
    """quadprog (Goldfarb-Idnani dual active set); needs a positive-definite ``P``."""

    name = "quadprog"

    def __init__(self, settings: dict[str, Any] | None = None) -> None:
        super().__init__(settings)
        import quadprog

        self._solve_qp = quadprog.solve_qp

    def solve(self, qp: QP, slot: int = 0) -> QPResult:
        rows = qp.one_sided()
        P, a, C, b = quadprog_arguments(qp, rows)
        t0 = time.perf_counter()
        try:
            x, _, _, iters, lagrangian, _ = self._solve_qp(P, a, C, b, 0, **self.settings)
        except ValueError as exc:  # quadprog reports failure by raising
            return QPResult(None, False, str(exc), time.perf_counter() - t0)
        dt = time.perf_counter() - t0
        z, z_box = quadprog_multipliers(qp, lagrangian, rows)
        return QPResult(x, True, "optimal", dt, int(iters[0]), z, z_box)


class ProxqpBackend(Backend):
    """ProxQP (proxsuite), its sparse solver, one persistent workspace per slot, warm-started.

    The sparse solver, not the dense one, because the dense solver is not
    reproducible: on this machine's AVX-512 build both of its factorisations
    (``PrimalDualLDLT``, which ``Automatic`` picks, and ``PrimalLDLT``) return
    different bits for the same QP from one fresh workspace to the next — 10 of 40
    random QPs, the outcome following where its buffers land in memory, not the
    number of threads or the alignment of the inputs — and on an ill-conditioned
    level the difference decides between "solved" and "infeasible". The sparse
    solver gave the same bits every time; it costs 1.1x the dense one on the paper's
    2-variable QPs and 2-4x on dense QPs of 20-200 variables (docs/engine.md).

    The matrices are passed with a full sparsity pattern (every entry, zeros
    included), so a QP of the same dimensions can always be updated in place.
    proxsuite 0.8.0 crashes if the warm-start option is set between ``init()`` and
    the first ``solve()`` of a constrained problem: it is set after the first solve.
    """

    name = "proxqp"

    def __init__(self, settings: dict[str, Any] | None = None) -> None:
        super().__init__(settings)
        from proxsuite import proxqp

        self._proxqp = proxqp
        self._solved = proxqp.QPSolverOutput.PROXQP_SOLVED
        self._work: dict[int, tuple[tuple[int, int], Any, sparse.csc_matrix, sparse.csc_matrix]] = {}

    def reset(self) -> None:
        self._work.clear()

    def solve(self, qp: QP, slot: int = 0) -> QPResult:
        px = self._proxqp
        n = qp.n
        C, lo, hi = stacked_rows(qp, big=np.inf)
        key = (n, C.shape[0])
        t0 = time.perf_counter()
        entry = self._work.get(slot)
        if entry is None or entry[0] != key:
            P_csc = _full_csc(np.ones((n, n)))
            C_csc = _full_csc(np.ones(C.shape)) if C.size else None
            P_csc.data[:] = qp.P.T.reshape(-1)
            if C_csc is not None:
                C_csc.data[:] = C.T.reshape(-1)
            solver = px.sparse.QP(n, 0, C.shape[0])
            for name, value in self.settings.items():
                setattr(solver.settings, name, value)
            solver.init(P_csc, qp.q, None, None, C_csc, lo if C.size else None, hi if C.size else None)
            solver.solve()
            solver.settings.initial_guess = px.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            self._work[slot] = (key, solver, P_csc, C_csc)
        else:
            _, solver, P_csc, C_csc = entry
            P_csc.data[:] = qp.P.T.reshape(-1)
            if C_csc is not None:
                C_csc.data[:] = C.T.reshape(-1)
            solver.update(P_csc, qp.q, None, None, C_csc, lo if C.size else None, hi if C.size else None)
            solver.solve()
        dt = time.perf_counter() - t0
        res = solver.results
        info = res.info
        if info.status == self._solved:  # the status's name is made only on failure (1.4 us)
            z, z_box = _split_multipliers(res.z.copy(), qp, False)
            return QPResult(res.x.copy(), True, "PROXQP_SOLVED", dt, info.iter, z, z_box)
        return QPResult(None, False, str(info.status).split(".")[-1], dt, info.iter)


def stacked_rows(qp: QP, *, big: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(C, lower, upper)`` with ``lower <= C x <= upper``: the rows ``G``, then the box as identity rows.

    Infinite sides become ``+-big`` (OSQP and DAQP take "infinite" as a large number).
    """
    n = qp.n
    mg = qp.rows
    box = qp.lb is not None or qp.ub is not None
    rows = [qp.G] if mg else []
    lo = [np.full(mg, -big) if qp.g is None else np.maximum(qp.g, -big)] if mg else []
    hi = [np.minimum(qp.h, big)] if mg else []
    if box:
        lb, ub = _bounds_or_inf(qp)
        rows.append(np.eye(n))
        lo.append(np.maximum(lb, -big))
        hi.append(np.minimum(ub, big))
    if not rows:
        return np.zeros((0, n)), np.zeros(0), np.zeros(0)
    return np.vstack(rows), np.concatenate(lo), np.concatenate(hi)


def _full_csc(pattern: np.ndarray) -> sparse.csc_matrix:
    """A CSC matrix storing every entry of ``pattern``'s shape (its ``data`` is filled column by column)."""
    m, n = pattern.shape
    indptr = np.arange(0, m * n + 1, m, dtype=np.int32)
    indices = np.tile(np.arange(m, dtype=np.int32), n)
    return sparse.csc_matrix((np.ones(m * n), indices, indptr), shape=(m, n))


class OsqpBackend(Backend):
    """OSQP with one persistent workspace per slot: later calls only update values.

    The matrices are stored with a *full* sparsity pattern (every entry, zeros
    included), so a dense problem of the same dimensions can always be updated in
    place, and OSQP warm-starts from its previous iterate.
    """

    name = "osqp"

    def __init__(self, settings: dict[str, Any] | None = None) -> None:
        super().__init__(settings)
        import osqp

        self._osqp = osqp
        self._polishing = bool(self.settings.get("polishing", False))
        self._work: dict[int, tuple[tuple[int, int, bool], Any, np.ndarray, np.ndarray]] = {}

    def reset(self) -> None:
        self._work.clear()

    @staticmethod
    def _stack(qp: QP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return stacked_rows(qp, big=BIG)

    def solve(self, qp: QP, slot: int = 0) -> QPResult:
        n = qp.n
        A, lo, hi = self._stack(qp)
        key = (n, A.shape[0], True)
        # the upper triangle of P in CSC order (column by column): the lower triangle of P^T, row by row
        Px = qp.P.T[np.tril_indices(n)]
        Ax = A.T.reshape(-1)  # CSC of a full dense matrix: column after column
        t0 = time.perf_counter()
        entry = self._work.get(slot)
        if entry is None or entry[0] != key:
            solver = self._osqp.OSQP()
            P_csc = sparse.csc_matrix(np.triu(np.ones((n, n))))
            P_csc.data[:] = Px
            A_csc = sparse.csc_matrix(np.ones(A.shape)) if A.size else sparse.csc_matrix((0, n))
            if A.size:
                A_csc.data[:] = Ax
            solver.setup(P_csc, qp.q, A_csc, lo, hi, **self.settings)
            self._work[slot] = (key, solver, Px, Ax)
        else:
            solver = entry[1]
            solver.update(q=qp.q, l=lo, u=hi, Px=Px, Ax=Ax if A.size else None)
        # failures are reported through the status, as for every back-end
        if self._polishing:
            with silence_c_stdout():
                res = solver.solve(raise_error=False)
        else:
            res = solver.solve(raise_error=False)
        dt = time.perf_counter() - t0
        st = self._osqp.SolverStatus
        if res.info.status_val != st.OSQP_SOLVED:
            return QPResult(None, False, res.info.status, dt, int(res.info.iter))
        z, z_box = _split_multipliers(np.array(res.y), qp, False)
        return QPResult(np.array(res.x), True, res.info.status, dt, int(res.info.iter), z, z_box)
