r"""Small dense linear algebra shared by the methods: weighted rows, pseudo-inverses, null spaces.

Everything goes through one SVD, :math:`M = U \Sigma V^T`, which yields at once the
(damped) pseudo-inverse and an orthonormal basis of the null space:

.. math::

    M^{\#} = V_r \operatorname{diag}\!\Big(\frac{s_i}{s_i^2 + \lambda^2}\Big) U_r^T,
    \qquad \mathcal N(M) = \operatorname{span} V_{r+1:n},

with :math:`r` the numerical rank (singular values above ``rcond * s_max``) and
:math:`\lambda` the damping (:math:`\lambda = 0` gives the Moore–Penrose inverse).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .level import Level

Array = NDArray[np.float64]

#: default relative threshold below which a singular value counts as zero
RCOND = 1e-10


def weighted_equality_rows(level: Level) -> tuple[Array, Array]:
    r"""Equality rows scaled by the square root of their weights: :math:`(W^{1/2}A, W^{1/2}b)`."""
    wa, _ = level.weights()
    if wa is None:
        return level.A, level.b  # type: ignore[return-value]
    s = np.sqrt(wa)
    return level.A * s[:, None], level.b * s  # type: ignore[operator]


def rank_of(s: Array, rcond: float, scale: float | None = None) -> int:
    """Numerical rank from singular values sorted in decreasing order.

    A singular value counts when it exceeds ``rcond * scale``; ``scale`` defaults
    to the largest singular value. Projected rows ``A Z`` must pass the norm of
    ``A`` as ``scale``: when ``A`` lies in the span of the rows above, every
    singular value of ``A Z`` is round-off, and a purely relative test would
    promote that noise to a direction.
    """
    if s.size == 0:
        return 0
    ref = s[0] if scale is None else max(scale, s[0])
    if ref == 0.0:
        return 0
    return int(np.count_nonzero(s > rcond * ref))


def solve_and_null_space(
    M: Array, r: Array, *, damping: float = 0.0, rcond: float = RCOND, scale: float | None = None
) -> tuple[Array, Array]:
    r"""Minimum-norm (damped) least-squares solution of :math:`M z = r` and a basis of :math:`\mathcal N(M)`.

    Returns ``(z, Z)`` with ``z = M^# r`` and ``Z`` of shape ``(n, n - rank)``,
    orthonormal columns. ``scale`` is the reference of the rank test (see :func:`rank_of`).
    """
    m, n = M.shape
    if m == 0:
        return np.zeros(n), np.eye(n)
    if m == 1 and n == 2:  # one row in the plane (every obstacle row of a mission), in Python floats
        a0, a1 = M[0].tolist()
        sigma = math.sqrt(a0 * a0 + a1 * a1)
        if not sigma > rcond * max(sigma, 0.0 if scale is None else scale):  # rank_of's test, rank 0
            return np.zeros(2), np.eye(2)
        k = float(r[0]) / (sigma * sigma + damping * damping)
        return np.array([a0 * k, a1 * k]), np.array([[-a1 / sigma], [a0 / sigma]])  # null space: the perpendicular
    if m == 1 or n == 1:  # one row or one column: a single singular value, closed forms
        v = M[0] if m == 1 else M[:, 0]
        sigma = math.sqrt(float(v @ v))
        if not sigma > rcond * max(sigma, 0.0 if scale is None else scale):  # rank_of's test, rank 0
            return np.zeros(n), np.eye(n)
        gain = 1.0 / (sigma * sigma + damping * damping)
        if m == 1:  # z = a r / (|a|^2 + lambda^2), null space of the row
            return v * (float(r[0]) * gain), null_space(M, rcond=0.0)
        return np.array([float(v @ r) * gain]), np.zeros((1, 0))  # z = m^T r / (...), no null space
    if n >= BLOCKS_FROM and m * n * min(m, n) >= BLOCKS_FROM**3:  # a team's level whose SVD is dear
        blocks = independent_blocks(M)
        if blocks is not None:
            return _by_blocks(M, r, blocks, damping, rcond, scale, null=True)  # type: ignore[return-value]
    U, s, Vt = np.linalg.svd(M, full_matrices=True)
    k = rank_of(s, rcond, scale)
    sk = s[:k]
    inv = 1.0 / sk if damping == 0.0 else sk / (sk * sk + damping * damping)
    z = Vt[:k].T @ ((U[:, :k].T @ r) * inv)
    return z, Vt[k:].T


def _by_blocks(
    M: Array,
    r: Array,
    blocks: list[tuple[Array, Array]],
    damping: float,
    rcond: float,
    scale: float | None,
    *,
    null: bool,
) -> tuple[Array, Array | None]:
    """:func:`solve_and_null_space` (``null``) or :func:`pinv_solve` block by block (:func:`independent_blocks`).

    Each block's SVD, the rank test against the whole ``M``'s largest singular value (or
    ``scale``); the null space is the blocks' together with the untouched columns' unit vectors.
    """
    n = M.shape[1]
    parts = [np.linalg.svd(M[np.ix_(rows, cols)], full_matrices=null) for rows, cols in blocks]
    ref = max((float(s[0]) for _, s, _ in parts if s.size), default=0.0)  # M's largest singular value
    ref = ref if scale is None else max(ref, scale)
    z = np.zeros(n)
    bases: list[tuple[Array, Array]] = []  # (columns, the block's null-space basis there)
    for (rows, cols), (U, s, Vt) in zip(blocks, parts):
        k = rank_of(s, rcond, ref)
        sk = s[:k]
        inv = 1.0 / sk if damping == 0.0 else sk / (sk * sk + damping * damping)
        z[cols] = Vt[:k].T @ (inv * (U[:, :k].T @ r[rows]))
        bases.append((cols, Vt[k:].T))
    if not null:
        return z, None
    free = np.ones(n, dtype=bool)
    for cols, _ in bases:
        free[cols] = False
    untouched = np.flatnonzero(free)
    Z = np.zeros((n, untouched.shape[0] + sum(basis.shape[1] for _, basis in bases)))
    Z[untouched, np.arange(untouched.shape[0])] = 1.0
    at = untouched.shape[0]
    for cols, basis in bases:
        Z[cols, at : at + basis.shape[1]] = basis
        at += basis.shape[1]
    return z, Z


def null_space(M: Array, *, rcond: float = RCOND, scale: float | None = None) -> Array:
    r"""Orthonormal basis of :math:`\mathcal N(M)`, shape ``(n, n - rank)`` (rank test as :func:`rank_of`).

    One row takes a Householder reflection (a third of an SVD's time on the paper's
    rows): with :math:`w = \hat m + \operatorname{sign}(\hat m_1) e_1`,
    :math:`I - 2ww^T/w^Tw` maps :math:`\hat m` to :math:`\mp e_1`, so its other columns
    span the null space. More rows take an SVD.
    """
    m, n = M.shape
    if m == 0:
        return np.eye(n)
    if m == 1:
        norm = math.sqrt(float(M[0] @ M[0]))
        if not norm > rcond * max(norm, 0.0 if scale is None else scale):  # rank_of's test, rank 0
            return np.eye(n)
        if n == 2:  # the plane: the perpendicular
            a0, a1 = M[0].tolist()
            return np.array([[-a1 / norm], [a0 / norm]])
        w = M[0] / norm
        w[0] += 1.0 if w[0] >= 0 else -1.0
        H = np.outer(w, w * (-2.0 / float(w @ w)))
        H.ravel()[:: n + 1] += 1.0
        return H[:, 1:]
    _, s, Vt = np.linalg.svd(M, full_matrices=True)
    return Vt[rank_of(s, rcond, scale) :].T


def restricted_basis(Z: Array | None, F: Array, *, rcond: float = RCOND, scale: float | None = None) -> Array:
    r""":math:`Z N`, :math:`N` an orthonormal basis of :math:`\mathcal N(F)`: the inputs left free by rows ``F``.

    ``F`` is ``(r, c)`` over the current free coordinates ``z`` (``u = u_0 + Z z``; ``Z``
    ``(n, c)`` with orthonormal columns, ``None`` for the identity). Several rows take a
    QR factorisation with column pivoting of :math:`F^T` (LAPACK's ``dgeqp3``):
    :math:`F^T P = Q R` with :math:`|R_{jj}|` non-increasing, the rank the number of
    :math:`|R_{jj}|` above ``rcond * max(scale, |R_00|)`` (:func:`rank_of`'s test, with
    :math:`R`'s diagonal for the singular values: both reveal the rank of unit rows),
    and :math:`Z Q` formed by applying :math:`Q`'s reflections to ``Z`` (``dormqr``),
    whose last ``c - rank`` columns are :math:`Z N` — O(n c r) and O(c r^2), where an
    SVD of ``F`` with all of :math:`V` and the product :math:`Z V_{r+1:c}` cost
    O(c^3 + n c^2) (2.5-3x this at c = 40-200, n = 50-200). One row keeps
    :func:`null_space`'s reflection (or the plane's perpendicular).
    """
    r, c = F.shape
    if r == 1 or r == 0:
        null = null_space(F, rcond=rcond, scale=scale)
        return null if Z is None else Z.dot(null)
    if not np.isfinite(F).all():  # an overflow in the rows: as the SVD that took these rows before
        raise np.linalg.LinAlgError("the rows to fix are not finite")
    from scipy.linalg import lapack

    qr, _, tau, _, info = lapack.dgeqp3(np.asfortranarray(F.T))
    if info != 0:  # only a wrong argument (dgeqp3 cannot fail otherwise)
        raise ValueError(f"LAPACK dgeqp3: argument {-info} invalid")
    d = np.abs(np.diagonal(qr))
    ref = float(d[0]) if scale is None else max(scale, float(d[0]))
    below = np.flatnonzero(~(d > rcond * ref)) if ref > 0.0 else np.zeros(1, dtype=np.intp)
    rank = int(below[0]) if below.size else d.size  # the leading pivots above the threshold
    if rank == 0:
        return np.eye(c) if Z is None else Z
    # Z Q (or Q itself): the reflections applied from the right; the work size n * 64, LAPACK's block size
    target = np.eye(c) if Z is None else np.asfortranarray(Z)
    ours = target is not Z  # a copy made here may be overwritten; the caller's Z (already Fortran-ordered) not
    reflections = qr[:, : tau.size]  # more rows than columns (r > c): c reflections, the first c columns
    ZQ, _, info = lapack.dormqr("R", "N", reflections, tau, target, max(1, target.shape[0]) * 64, overwrite_c=ours)
    if info != 0:
        raise ValueError(f"LAPACK dormqr: argument {-info} invalid")
    return ZQ[:, rank:]


def pinv_solve(M: Array, r: Array, *, damping: float = 0.0, rcond: float = RCOND) -> Array:
    r""":math:`M^{\#} r`, the minimum-norm (damped) least-squares solution, without forming :math:`M^{\#}`.

    The shapes of a control step take closed forms (a sixth of an SVD's time at this
    size, the same rank test): one row :math:`a^T` gives :math:`a\,r/(\|a\|^2 + \lambda^2)`;
    a well-conditioned undamped 2 x 2 block its inverse, its singular values from the
    determinant and the Frobenius norm. Everything else takes the SVD of :func:`pinv`.
    """
    m, n = M.shape
    if m == 0:
        return np.zeros(n)
    if m == 1:
        if n == 2:  # the plane, in Python floats
            a0, a1 = M[0].tolist()
            ss = a0 * a0 + a1 * a1
            if ss == 0.0:
                return np.zeros(2)
            k = float(r[0]) / (ss + damping * damping)
            return np.array([a0 * k, a1 * k])
        a = M[0]
        ss = float(a @ a)
        if ss == 0.0:
            return np.zeros(n)
        return a * (float(r[0]) / (ss + damping * damping))
    if m == 2 and n == 2 and damping == 0.0:
        (a, b), (c, d) = M.tolist()  # Python floats: cheaper than numpy scalars for this arithmetic
        if b == 0.0 and c == 0.0:  # diagonal (a holonomic point's J = I): singular values |a|, |d|
            aa, dd = abs(a), abs(d)
            if (aa > rcond * dd) if aa < dd else (dd > rcond * aa):  # the smaller above rcond times the larger
                r0, r1 = r.tolist()
                return np.array([r0 / a, r1 / d])
        det = a * d - b * c
        fro = a * a + b * b + c * c + d * d
        disc = math.sqrt(max(fro * fro - 4.0 * det * det, 0.0))
        s_max2 = 0.5 * (fro + disc)
        s_min2 = 2.0 * det * det / (fro + disc) if fro > 0.0 else 0.0  # = det^2 / s_max^2, no cancellation
        if s_max2 > 0.0 and s_min2 > (rcond * rcond) * s_max2:  # full rank by rank_of's test
            r0, r1 = r.tolist()
            return np.array([(d * r0 - b * r1) / det, (a * r1 - c * r0) / det])
    if n >= BLOCKS_FROM and m * n * min(m, n) >= BLOCKS_FROM**3:  # a team's level whose SVD is dear
        blocks = independent_blocks(M)
        if blocks is not None:
            return _by_blocks(M, r, blocks, damping, rcond, None, null=False)[0]
    # the SVD applied to r, the pseudo-inverse never formed (a team's level: hundreds of rows)
    U, s, Vt = np.linalg.svd(M, full_matrices=False)
    k = rank_of(s, rcond)
    sk = s[:k]
    inv = 1.0 / sk if damping == 0.0 else sk / (sk * sk + damping * damping)
    return Vt[:k].T @ (inv * (U[:, :k].T @ r))


#: from this many columns, :func:`pinv_solve` looks for independent blocks of rows first
BLOCKS_FROM = 32


def independent_blocks(M: Array) -> list[tuple[Array, Array]] | None:
    r"""``M``'s rows and columns split into blocks no entry joins: ``[(rows, columns), ...]``, or ``None``.

    Two rows are in one block when they share a column with a nonzero entry, directly
    or in a chain (connected components of the rows' and columns' bipartite graph);
    columns no row touches are in none. After permuting rows and columns ``M`` is
    block-diagonal, so its singular values are the blocks' together and
    :math:`M^{\#} r` is each block's :math:`M_b^{\#} r_b` on its columns, zero on the
    untouched ones. A team's level is often such: an obstacle's rows touch one robot
    each, a pair's two, a formation's x rows only the robots' x inputs (for holonomic
    points). A row of zeros is in no block (it adds nothing to :math:`M^{\#} r`). ``None``
    when one block holds every column, when there are more than :data:`MAX_BLOCKS`, or when
    the blocks' SVDs would not halve the whole one's work (nothing to gain).

    The components are scipy's (``connected_components`` of the rows' and columns' graph):
    their cost is the nonzeros', whatever the chains' length (label propagation, tried first,
    took a pass over ``M`` per link of a crowd's chain of pairs and made IR-SIM's 100-robot
    swap under ``nsb`` 20 % slower than the whole SVD).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    m, n = M.shape
    touched = M != 0
    nonzeros = int(np.count_nonzero(touched))
    if 2 * nonzeros > m * n:
        return None  # over half the entries filled: no split into two or more blocks (cheap to see)
    i, j = np.nonzero(touched)
    graph = coo_matrix((np.ones(nonzeros, dtype=np.int8), (i, m + j)), shape=(m + n, m + n))
    _, label = connected_components(graph, directed=False)
    row_label, col_label = label[:m], label[m:]
    found = np.unique(row_label[touched.any(axis=1)])  # a row of zeros is a component of its own, in no block
    used = touched.any(axis=0)
    if (found.shape[0] <= 1 and used.all()) or found.shape[0] > MAX_BLOCKS:
        return None  # one block; or many small ones (a crowd's pairs), whose SVDs one by one cost more in calls
    blocks = [(np.flatnonzero(row_label == b), np.flatnonzero(col_label == b)) for b in found]
    work = sum(r.shape[0] * c.shape[0] * min(r.shape[0], c.shape[0]) for r, c in blocks)
    return blocks if 2 * work <= m * n * min(m, n) else None  # an SVD's work: blocks must halve it


#: more independent blocks than this and :func:`independent_blocks` leaves the level whole (measured on
#: IR-SIM's 100-robot swap under nsb: block by block was 12-20 % slower there, its pairs in many small groups)
MAX_BLOCKS = 16


def pinv_step(M: Array, r: Array, u: Array, *, damping: float = 0.0, rcond: float = RCOND) -> Array:
    r""":math:`u + M^{\#}(r - M u)`: one step of Eq. (6)'s recursion, a level's correction of the input below it.

    One row in the plane (an obstacle's row over the goal) takes Python floats;
    everything else :func:`pinv_solve`.
    """
    if M.shape == (1, 2):
        (a0, a1), (u0, u1) = M[0].tolist(), u.tolist()
        ss = a0 * a0 + a1 * a1
        if ss == 0.0:
            return u
        k = (float(r[0]) - (a0 * u0 + a1 * u1)) / (ss + damping * damping)  # numpy's order of operations
        return np.array([u0 + a0 * k, u1 + a1 * k])
    return u + pinv_solve(M, r - M.dot(u), damping=damping, rcond=rcond)


def pinv(M: Array, *, damping: float = 0.0, rcond: float = RCOND) -> Array:
    r"""(Damped) pseudo-inverse :math:`M^{\#}` of the module docstring."""
    if M.shape[0] == 0:
        return np.zeros((M.shape[1], 0))
    U, s, Vt = np.linalg.svd(M, full_matrices=False)
    k = rank_of(s, rcond)
    sk = s[:k]
    inv = 1.0 / sk if damping == 0.0 else sk / (sk * sk + damping * damping)
    return (Vt[:k].T * inv) @ U[:, :k].T


def finite(u: Array) -> bool:
    """Whether every entry of ``u`` is finite (a sum of Python floats for a small ``u``: cheaper there).

    A sum that is not finite is looked at entry by entry: finite entries can overflow it.
    """
    if u.shape[0] <= 16 and math.isfinite(sum(u.tolist())):
        return True
    return bool(np.isfinite(u).all())


def frobenius(A: Array) -> float:
    """Frobenius norm, an upper bound of the largest singular value (cheaper than ``norm(A, 2)``).

    Entries so large (or small) that their squares overflow (or underflow) are scaled first.
    """
    square = float(np.vdot(A, A))
    if 1e-280 < square < 1e280:
        return math.sqrt(square)
    top = float(np.max(np.abs(A), initial=0.0))
    return 0.0 if top == 0.0 else top * math.sqrt(float(np.vdot(A / top, A / top)))
