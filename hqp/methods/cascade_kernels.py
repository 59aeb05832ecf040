r"""The cascade's arithmetic, compiled (numba): build a level's QP, take its solution in, check.

The cascade (:mod:`hqp.methods.cascade`) alternates between these kernels and a
back-end call. On the paper's 2-variable problems a back-end solves a level in a
few microseconds, while each numpy call costs one to five: written with numpy, the
~60 small operations around the two QPs cost ten times the QPs themselves. Here
they cost one compiled call per level.

State lives in three flat arrays owned by the caller, so a call passes a handful of
pointers and allocates nothing that crosses back into Python:

* ``fstate`` (float): settings, then ``u`` (n), ``Z`` (n x nz, row-major), ``lb``,
  ``ub`` (n each), the hard rows ``G`` (r x n) and ``h`` (r), then the inequality
  rows held from the levels above (up to the capacity left, n + 1 values a row);
* ``istate`` (int): dimensions and flags (see the ``I_*`` indices);
* ``qbuf`` (float): the current level's QP in the stacked layout DAQP takes, box
  bounds first: ``H`` (nx x nx), ``f`` (nx), ``A`` (rows x nx), ``upper`` and
  ``lower`` (nbox + rows each), one after the other; then room for DAQP's
  ``x`` (nx) and its ``sense`` flags (int32, zero).

A level's rows come *packed* (see :meth:`hqp.Level.packed`): row ``i`` is
``[a_i | b_i | 0]`` for the (weight-scaled) equality rows, ``[g_i | h_i | w_i]``
for the inequality rows, ``w_i`` the weight of the row's slack.

Every kernel returns a status code (``OK``, ``EMPTY`` or one of the negative codes
below) and a float (the violation found, or the capacity needed); those that build
a QP also return its :func:`layout_key`. The Python side turns codes into errors
and grows the arrays when asked to.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..backends.daqp_native import W_RESULT, daqp_call

# status codes
OK = 0
EMPTY = 1  #: the levels above left no freedom: later levels are skipped
VIOLATED = -1  #: the back-end's x violates its QP's rows by more than the tolerance
HARD_VIOLATED = -2  #: u violates the hard constraints at the end
BAD_BOUNDS = -3  #: lb/ub contain NaN, the wrong infinity, or lb > ub
GROW_STATE = -4  #: fstate too small for the held rows: value = size needed
GROW_QP = -5  #: qbuf too small for this level's QP: value = size needed
SOLVER_FAILED = -6  #: DAQP (called from here) found no solution: value = its exit flag
NOT_FINITE = -7  #: the back-end's x has a NaN or an infinity: value = its index

# fstate: settings first
F_EPSILON, F_RCOND, F_TOL, F_MARGIN, F_HARD_SCALE, F_SOLVE_TIME = 0, 1, 2, 3, 4, 5
F_HEAD = 8
# istate
I_N, I_NZ, I_ZID, I_NHELD, I_R, I_HAS_LB, I_HAS_UB, I_LEVELS = 0, 1, 2, 3, 4, 5, 6, 7
I_NX, I_ROWS, I_NBOX, I_K, I_ITER = 8, 9, 10, 11, 12
I_SIZE = 13


@njit(cache=True)
def state_size(n, r, held_rows):
    """Length of ``fstate`` for ``n`` inputs, ``r`` hard rows and ``held_rows`` held rows."""
    return F_HEAD + n + n * n + 2 * n + r * n + r + held_rows * (n + 1)


#: products with fewer multiplications than this are looped here: calling BLAS costs
#: more than the arithmetic on the paper's 2-variable problems
SMALL_PRODUCT = 4096


@njit(cache=True)
def _mm(X, Y):
    """``X @ Y`` for matrices: BLAS when large, a loop when small or when a dimension is zero."""
    m, k = X.shape
    n = Y.shape[1]
    if m * k * n > SMALL_PRODUCT:
        return np.ascontiguousarray(X) @ np.ascontiguousarray(Y)
    out = np.zeros((m, n))
    for i in range(m):
        for j in range(k):
            a = X[i, j]
            if a != 0.0:
                for c in range(n):
                    out[i, c] += a * Y[j, c]
    return out


@njit(cache=True)
def _mv(X, y):
    """``X @ y`` for a matrix and a vector, also when a dimension is zero."""
    out = np.zeros(X.shape[0])
    for i in range(X.shape[0]):
        s = 0.0
        for j in range(X.shape[1]):
            s += X[i, j] * y[j]
        out[i] = s
    return out


@njit(cache=True)
def qp_size(nx, rows, nbox):
    """Length of ``qbuf`` a QP of these dimensions takes, with DAQP's ``x`` and ``sense``."""
    return nx * nx + nx + rows * nx + 2 * (nbox + rows) + nx + (nbox + rows + 1) // 2


@njit(cache=True)
def layout_key(nx, rows, nbox):
    """One integer naming a QP's dimensions (each below 2**21), returned by the builds."""
    return (nx << 42) | (rows << 21) | nbox


@njit(cache=True)
def _offsets(n, r):
    o_u = F_HEAD
    o_z = o_u + n
    o_lb = o_z + n * n
    o_ub = o_lb + n
    o_g = o_ub + n
    o_h = o_g + r * n
    o_held = o_h + r
    return o_u, o_z, o_lb, o_ub, o_g, o_h, o_held


@njit(cache=True)
def _get_z(fstate, istate):
    """``Z`` as an (n x nz) array (a copy; Z is small or the products dominate)."""
    n, nz = istate[I_N], istate[I_NZ]
    o_z = F_HEAD + n
    Z = np.empty((n, nz))
    for i in range(n):
        for j in range(nz):
            Z[i, j] = fstate[o_z + i * nz + j]
    return Z


@njit(cache=True)
def _null_space(M, scale, rcond):
    r"""Orthonormal basis of :math:`\mathcal N(M)`; rank judged against ``max(scale, s_max)``.

    One row takes a Householder reflection: with :math:`w = \hat m + \operatorname{sign}(\hat m_1) e_1`,
    :math:`I - 2ww^T/w^Tw` maps :math:`\hat m` to :math:`\mp e_1`, so its other columns span
    the null space. More rows take an SVD.
    """
    m, nz = M.shape
    if m == 1:
        norm = 0.0
        for j in range(nz):
            norm += M[0, j] * M[0, j]
        norm = np.sqrt(norm)
        ref = max(norm, scale)
        if norm <= rcond * ref:
            return np.eye(nz)
        w = M[0].copy() / norm
        w[0] += 1.0 if w[0] >= 0 else -1.0
        c = 2.0 / np.dot(w, w)
        out = np.empty((nz, nz - 1))
        for i in range(nz):
            for j in range(1, nz):
                out[i, j - 1] = (1.0 if i == j else 0.0) - c * w[i] * w[j]
        return out
    _, s, vt = np.linalg.svd(M)
    rank = 0
    if s.size and max(scale, s[0]) > 0.0:
        ref = max(scale, s[0])
        for v in s:
            if v > rcond * ref:
                rank += 1
    return np.ascontiguousarray(vt[rank:].T)


@njit(cache=True)
def _frobenius(A):
    s = 0.0
    for v in A.ravel():
        s += v * v
    return np.sqrt(s)


@njit(cache=True)
def _setup(lb, ub, hard_G, hard_h, fstate, istate):
    """Copy the hard constraints in, reset ``u`` and ``Z``; check the bounds."""
    n = lb.shape[0]
    r = hard_G.shape[0]
    if fstate.shape[0] < state_size(n, r, 0):
        return GROW_STATE, float(state_size(n, r, 0))
    o_u, _, o_lb, o_ub, o_g, o_h, _ = _offsets(n, r)
    has_lb = has_ub = 0
    scale = 1.0
    for i in range(n):
        lo, hi = lb[i], ub[i]
        # NaN fails both comparisons; lb = +inf or ub = -inf fail the first
        if not (lo < np.inf and hi > -np.inf and lo <= hi):
            return BAD_BOUNDS, float(i)
        if lo > -np.inf:
            has_lb = 1
            scale = max(scale, 1.0 + abs(lo))
        if hi < np.inf:
            has_ub = 1
            scale = max(scale, 1.0 + abs(hi))
        fstate[o_u + i] = 0.0
        fstate[o_lb + i] = lo
        fstate[o_ub + i] = hi
    for i in range(r):
        for j in range(n):
            fstate[o_g + i * n + j] = hard_G[i, j]
        fstate[o_h + i] = hard_h[i]
        scale = max(scale, 1.0 + abs(hard_h[i]))
    fstate[F_HARD_SCALE] = scale
    istate[I_N] = n
    istate[I_NZ] = n
    istate[I_ZID] = 1
    istate[I_NHELD] = 0
    istate[I_R] = r
    istate[I_HAS_LB] = has_lb
    istate[I_HAS_UB] = has_ub
    istate[I_K] = 0
    return OK, 0.0


@njit(cache=True)
def _build(packed, m, fstate, istate, qbuf):
    """Write the QP of the level whose rows are ``packed`` (``m`` equality rows) into ``qbuf``.

    Variables ``x = (z, w)``: the correction ``u = u0 + Z z`` and one slack per
    inequality row of the level. See the module docstring of
    :mod:`hqp.methods.cascade` for the problem.
    """
    n, nz, zid, nheld, r = istate[I_N], istate[I_NZ], istate[I_ZID], istate[I_NHELD], istate[I_R]
    has_lb, has_ub = istate[I_HAS_LB], istate[I_HAS_UB]
    first = istate[I_K] == 0  # u = 0 and nothing to hold: no products with u, no margin
    eps, margin = fstate[F_EPSILON], fstate[F_MARGIN]
    o_u, _, o_lb, o_ub, o_g, o_h, o_held = _offsets(n, r)
    p = packed.shape[0] - m
    nx = nz + p
    u = fstate[o_u : o_u + n].copy()
    lb = fstate[o_lb : o_lb + n]
    ub = fstate[o_ub : o_ub + n]

    n_bound_rows = 0
    if not zid:  # the bounds become rows in z
        for i in range(n):
            if has_ub and ub[i] < np.inf:
                n_bound_rows += 1
            if has_lb and lb[i] > -np.inf:
                n_bound_rows += 1
    rows = p + nheld + r + n_bound_rows
    nbox = nx if (zid and (has_lb or has_ub)) else 0
    need = qp_size(nx, rows, nbox)
    if need > qbuf.shape[0]:
        return GROW_QP, float(need), 0

    A = np.ascontiguousarray(packed[:m, :n])
    b = packed[:m, n].copy()
    Z = _get_z(fstate, istate) if not zid else np.empty((0, 0))
    M = A if zid else _mm(A, Z)
    res = b if first else b - _mv(A, u)  # the residual to correct

    # H = [M'M + eps I, 0; 0, diag(w) + eps I], f = [-M' res; 0]
    o_f = nx * nx
    MtM = _mm(M.T, M)
    Mtr = _mv(M.T, res)
    for i in range(nx):
        for j in range(nx):
            qbuf[i * nx + j] = MtM[i, j] if (i < nz and j < nz) else 0.0
        qbuf[i * nx + i] += eps
        qbuf[o_f + i] = -Mtr[i] if i < nz else 0.0
    for i in range(p):
        qbuf[(nz + i) * nx + nz + i] += packed[m + i, n + 1]

    # rows in u-space: the level's own, the held ones, the hard ones, the bounds (z-space only)
    Gu = np.empty((rows, n))
    hu = np.empty(rows)
    for i in range(p):
        Gu[i] = packed[m + i, :n]
        hu[i] = packed[m + i, n]
    for i in range(nheld):
        for j in range(n):
            Gu[p + i, j] = fstate[o_held + i * (n + 1) + j]
        hu[p + i] = fstate[o_held + i * (n + 1) + n]
    for i in range(r):
        for j in range(n):
            Gu[p + nheld + i, j] = fstate[o_g + i * n + j]
        hu[p + nheld + i] = fstate[o_h + i]
    row = p + nheld + r
    if not zid:
        for i in range(n):
            if has_ub and ub[i] < np.inf:
                Gu[row] = 0.0
                Gu[row, i] = 1.0
                hu[row] = ub[i]
                row += 1
        for i in range(n):
            if has_lb and lb[i] > -np.inf:
                Gu[row] = 0.0
                Gu[row, i] = -1.0
                hu[row] = -lb[i]
                row += 1
    if not first:
        hu -= _mv(Gu, u)
        # a row active at u0, or violated within the back-end's tolerance (the level above
        # was checked against it), is relaxed to the margin: z = 0 stays feasible
        for i in range(p, rows):
            hu[i] = max(hu[i], margin)
    Gz = Gu if zid else _mm(Gu, Z)
    o_a = o_f + nx
    for i in range(rows):
        for j in range(nx):
            if j < nz:
                qbuf[o_a + i * nx + j] = Gz[i, j]
            else:
                qbuf[o_a + i * nx + j] = -1.0 if (i < p and j - nz == i) else 0.0

    # upper and lower: the box of (z, w) first, then the rows
    o_up = o_a + rows * nx
    o_lo = o_up + nbox + rows
    for i in range(nbox):
        if i < nz:
            lo, hi = lb[i] - u[i], ub[i] - u[i]
            if not first:
                lo, hi = min(lo, -margin), max(hi, margin)
        else:  # slacks are free
            lo, hi = -np.inf, np.inf
        qbuf[o_up + i] = hi
        qbuf[o_lo + i] = lo
    for i in range(rows):
        qbuf[o_up + nbox + i] = hu[i]
        qbuf[o_lo + nbox + i] = -np.inf
    istate[I_NX] = nx
    istate[I_ROWS] = rows
    istate[I_NBOX] = nbox
    return OK, 0.0, layout_key(nx, rows, nbox)


@njit(cache=True)
def _take(x, packed, m, last, fstate, istate, qbuf):
    """Check the back-end's ``x`` against the level's QP, move ``u``, hold the level.

    Holding: the level's inequality rows join the held rows with the slack they
    settled on; its equality rows shrink ``Z`` to the null space of ``A Z`` (neither
    is needed after the last level).
    """
    n, zid, nheld, r = istate[I_N], istate[I_ZID], istate[I_NHELD], istate[I_R]
    nx, rows, nbox = istate[I_NX], istate[I_ROWS], istate[I_NBOX]
    o_u, o_z, _, _, _, _, o_held = _offsets(n, r)
    p = packed.shape[0] - m
    tol = fstate[F_TOL]

    # the back-end's point against the QP it was given
    o_a = nx * nx + nx
    o_up = o_a + rows * nx
    o_lo = o_up + nbox + rows
    for j in range(nx):
        if not np.isfinite(x[j]):  # NaN would pass every comparison below
            return NOT_FINITE, float(j)
    viol = 0.0
    hmax = 0.0
    for i in range(rows):
        s = 0.0
        for j in range(nx):
            s += qbuf[o_a + i * nx + j] * x[j]
        hi = qbuf[o_up + nbox + i]
        viol = max(viol, s - hi)
        hmax = max(hmax, abs(hi))
    for i in range(nbox):
        viol = max(viol, qbuf[o_lo + i] - x[i], x[i] - qbuf[o_up + i])
    if viol > tol and viol > tol * (1.0 + hmax):
        return VIOLATED, viol

    hold = p > 0 and not last  # no level below the last one to hold its rows for
    if hold and nheld + p > (fstate.shape[0] - o_held) // (n + 1):
        return GROW_STATE, float(state_size(n, r, nheld + p))  # nothing changed yet: call again

    A = np.ascontiguousarray(packed[:m, :n])
    Z = _get_z(fstate, istate) if not zid else np.empty((0, 0))
    u = fstate[o_u : o_u + n]
    if zid:
        for i in range(n):
            u[i] += x[i]
    else:
        u += _mv(Z, x)

    if hold:
        for i in range(p):
            base = o_held + (nheld + i) * (n + 1)
            s = 0.0
            for j in range(n):
                g = packed[m + i, j]
                fstate[base + j] = g
                s += g * u[j]
            h = packed[m + i, n]
            fstate[base + n] = h + max(s - h, 0.0)  # the slack this level settled on
        istate[I_NHELD] = nheld + p

    if m and not last:
        M = A if zid else _mm(A, Z)
        null = _null_space(M, _frobenius(A), fstate[F_RCOND])
        Znew = null if zid else _mm(Z, null)
        k = Znew.shape[1]
        for i in range(n):
            for j in range(k):
                fstate[o_z + i * k + j] = Znew[i, j]
        istate[I_NZ] = k
        istate[I_ZID] = 0
    istate[I_K] += 1
    if istate[I_NZ] == 0:
        return EMPTY, 0.0
    return OK, 0.0


@njit(cache=True)
def _hard_check(fstate, istate, u_out):
    """Copy ``u`` out; the largest violation of the bounds and hard rows, against its tolerance."""
    n, r = istate[I_N], istate[I_R]
    o_u, _, o_lb, o_ub, o_g, o_h, _ = _offsets(n, r)
    viol = 0.0
    for i in range(n):
        ui = fstate[o_u + i]
        u_out[i] = ui
        viol = max(viol, fstate[o_lb + i] - ui, ui - fstate[o_ub + i])
    for i in range(r):
        s = 0.0
        for j in range(n):
            s += fstate[o_g + i * n + j] * fstate[o_u + j]
        viol = max(viol, s - fstate[o_h + i])
    tol = fstate[F_TOL]
    if viol > tol and viol > tol * fstate[F_HARD_SCALE] + fstate[F_MARGIN] * istate[I_LEVELS]:
        return HARD_VIOLATED, viol
    return OK, viol


@njit(cache=True)
def first_step(lb, ub, hard_G, hard_h, levels, packed, m, fstate, istate, qbuf):
    """Start a solve of ``levels`` levels: take the hard constraints, build level 0's QP."""
    code, value = _setup(lb, ub, hard_G, hard_h, fstate, istate)
    if code != OK:
        return code, value, 0
    istate[I_LEVELS] = levels
    return _build(packed, m, fstate, istate, qbuf)


@njit(cache=True)
def next_step(x, packed, m, next_packed, next_m, fstate, istate, qbuf):
    """Take level k's solution ``x`` in, then build level k + 1's QP."""
    code, value = _take(x, packed, m, False, fstate, istate, qbuf)
    if code != OK:
        return code, value, 0
    return _build(next_packed, next_m, fstate, istate, qbuf)


@njit(cache=True)
def last_step(x, packed, m, fstate, istate, qbuf, u_out):
    """Take the last optimised level's solution in and check the hard constraints."""
    code, value = _take(x, packed, m, True, fstate, istate, qbuf)
    if code < 0:
        return code, value
    return _hard_check(fstate, istate, u_out)


@njit(cache=True)
def finish(fstate, istate, u_out):
    """After an empty null space: check the hard constraints, copy ``u`` out."""
    return _hard_check(fstate, istate, u_out)


@njit(cache=True)
def rebuild(packed, m, fstate, istate, qbuf):
    """Build the current level's QP again (after ``qbuf`` was grown)."""
    return _build(packed, m, fstate, istate, qbuf)


# --- the cascade with DAQP called from the kernels ------------------------------


@njit(cache=True)
def _daqp_level(packed, m, last, fstate, istate, qbuf, words, u_out):
    """Build the current level's QP, solve it with DAQP, take its solution in."""
    code, value, _ = _build(packed, m, fstate, istate, qbuf)
    if code != OK:
        return code, value
    nx, rows, nbox = istate[I_NX], istate[I_ROWS], istate[I_NBOX]
    flag, iterations = daqp_call(qbuf, nx, rows, nbox, words)
    istate[I_ITER] += iterations
    seconds = words[W_RESULT + 6 : W_RESULT + 8].view(np.float64)  # DAQP's solve_time, setup_time
    fstate[F_SOLVE_TIME] += seconds[0] + seconds[1]
    if flag != 1 and flag != 4:  # 4: optimal, inexact; _take checks the point like any other
        return SOLVER_FAILED, float(flag)
    o_x = qp_size(nx, rows, nbox) - nx - (nbox + rows + 1) // 2
    code, value = _take(qbuf[o_x : o_x + nx], packed, m, last, fstate, istate, qbuf)
    if code < 0 or not last:
        return code, value
    return _hard_check(fstate, istate, u_out)


@njit(cache=True)
def daqp_first(lb, ub, hard_G, hard_h, levels, packed, m, last, fstate, istate, qbuf, words, u_out):
    """Start a solve and run level 0 with DAQP (see :func:`next_step` for the codes)."""
    code, value = _setup(lb, ub, hard_G, hard_h, fstate, istate)
    if code != OK:
        return code, value
    istate[I_LEVELS] = levels
    istate[I_ITER] = 0
    fstate[F_SOLVE_TIME] = 0.0
    return _daqp_level(packed, m, last, fstate, istate, qbuf, words, u_out)


@njit(cache=True)
def daqp_next(packed, m, last, fstate, istate, qbuf, words, u_out):
    """Run the next level with DAQP. On a ``GROW_*`` code nothing was changed: grow, call again."""
    return _daqp_level(packed, m, last, fstate, istate, qbuf, words, u_out)
