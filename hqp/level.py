r"""One priority level of a hierarchy: equality rows, inequality rows, weights.

A level asks, in order of preference and without giving up any higher level,

.. math::

    A u = b \quad\text{(least squares)}, \qquad G u \le h \quad\text{(least violation)},

and its cost is

.. math::

    f(u) = \tfrac12 \| W_A^{1/2} (A u - b) \|^2
         + \tfrac12 \| W_G^{1/2} \max(0,\, G u - h) \|^2 ,

with :math:`W = \operatorname{diag}(w)` the per-row weights (``row_weights``,
equality rows first, then inequality rows): how the level's rows — its tasks — are
traded against each other. A level also has a scalar weight :math:`\alpha`
(``alpha``), which only the ``"weighted"`` method reads: it compares levels with
each other (the paper's Eq. 9). Inside a hierarchy solved by priority, only the
ratios of row weights inside one level matter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import sparse

from .errors import InputError

Array = NDArray[np.float64]


def _label(name: str | None) -> str:
    return f"level {name!r}" if name else "level"


def _matrix(value: ArrayLike | None, what: str, label: str) -> Array | None:
    """A checked float matrix; a ``scipy.sparse`` matrix (any format) is made dense, once, here.

    The dense methods work on dense arrays; the sparse cascade reads :meth:`Level.sparse`,
    which keeps a sparse input as it came (in CSR).
    """
    if value is None:
        return None
    if sparse.issparse(value):  # its stored entries checked, then one dense copy (no second copy, no rescan)
        stored = value if value.format in ("csr", "csc", "coo", "bsr", "dia") else value.tocsr()  # lil, dok: lists
        data = np.asarray(stored.data)
        if data.dtype.kind not in "biuf":
            raise InputError(f"{label}: {what} must be a numeric matrix, got {value.dtype} entries")
        if not np.isfinite(data).all():
            raise InputError(f"{label}: {what} contains NaN or inf")
        if value.ndim != 2:
            raise InputError(f"{label}: {what} must be 2-D (rows x n), got shape {value.shape}")
        return np.ascontiguousarray(value.toarray(), dtype=np.float64)
    _numeric(value, what, label)
    try:
        arr = np.array(value, dtype=np.float64, order="C")  # one memory layout: the same bits for any input
    except (TypeError, ValueError) as exc:
        raise InputError(f"{label}: {what} must be a numeric matrix, got {type(value).__name__}") from exc
    if arr.ndim == 1:  # one row, as qpsolvers accepts it
        arr = arr.reshape(1, -1)
    if arr.ndim != 2:
        raise InputError(f"{label}: {what} must be 2-D (rows x n), got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise InputError(f"{label}: {what} contains NaN or inf")
    return arr


#: up to this many entries an array is summed and searched in Python floats: a numpy reduction (1-2 us) costs
#: more than its work there (a control step's levels, made every step)
_FEW = 64


def _finite_sum(arr: Array) -> bool:
    """Whether the sum of ``arr``'s entries is finite (every entry is then finite; a NaN or inf makes it not)."""
    if arr.size <= _FEW and type(arr) is np.ndarray:
        return math.isfinite(sum(arr.ravel().tolist()))
    return math.isfinite(float(arr.sum()))


def _all_finite_few(*arrays: object) -> bool:
    """Whether these arrays, all dense and :data:`_FEW` entries or fewer, have a finite sum; ``False`` otherwise."""
    total = 0.0
    for arr in arrays:
        if type(arr) is not np.ndarray or arr.size > _FEW:
            return False
        total += sum(arr.ravel().tolist())
    return math.isfinite(total)


def _largest_entry(rows: list[list[float]], weights: list[float] | None) -> float:
    """The largest ``|entry|`` of the rows, each row's scaled by the square root of its weight (``None``: 1)."""
    if weights is None:
        return max(max(map(abs, row)) for row in rows)
    return max(max(map(abs, row)) * math.sqrt(w) for row, w in zip(rows, weights))


def _row_maxima(rows: sparse.csr_matrix) -> Array:
    """Each row's largest stored magnitude (0 for a row with none), from the CSR arrays in one pass."""
    out = np.zeros(rows.shape[0])
    counts = np.diff(rows.indptr)
    filled = counts > 0
    if filled.any():
        out[filled] = np.maximum.reduceat(np.abs(rows.data), rows.indptr[:-1][filled])
    return out


def _numeric(value: ArrayLike, what: str, label: str) -> None:
    """Refuse what would turn into numbers silently: a masked array (its mask dropped), dates, text, objects."""
    if isinstance(value, np.ma.MaskedArray):
        raise InputError(f"{label}: {what} is a masked array: fill its masked entries (or drop their rows) first")
    kind = np.asarray(value).dtype.kind if isinstance(value, np.ndarray) else None
    if kind is not None and kind not in "biuf":
        raise InputError(f"{label}: {what} must be numbers, got an array of dtype {np.asarray(value).dtype}")


def _vector(value: ArrayLike | None, what: str, label: str) -> Array | None:
    if value is None:
        return None
    _numeric(value, what, label)
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{label}: {what} must be a numeric vector, got {type(value).__name__}") from exc
    if arr.ndim > 2 or (arr.ndim == 2 and arr.shape[1] != 1):
        raise InputError(f"{label}: {what} must be a vector (or a column), got shape {arr.shape}")
    arr = arr.reshape(-1)
    if not np.isfinite(arr).all():
        raise InputError(f"{label}: {what} contains NaN or inf")
    return arr


@dataclass(frozen=True, eq=False)
class Level:
    r"""Rows of one priority level: ``A u = b`` and ``G u <= h``.

    Args:
        A: equality-row matrix, shape ``(m, n)`` (a 1-D array is one row).
        b: right-hand side, shape ``(m,)``.
        G: inequality-row matrix, shape ``(p, n)``.
        h: inequality bound, shape ``(p,)``.
        alpha: :math:`\alpha \ge 0`, the level's weight against the other levels in
            the ``"weighted"`` method (Eq. 9); the priority methods ignore it.
        row_weights: one weight :math:`\ge 0` per row (``m + p`` values, equality rows
            first), how the rows of this level are traded against each other; ``None``
            weighs every row 1. A row of weight 0 is switched off.
        name: label used in reports and error messages.

    Arrays are copied to ``float64`` and checked once here (shapes, NaN/inf), so
    :func:`hqp.solve` does not check them again on the control loop's hot path.

    """

    A: ArrayLike | None = None
    b: ArrayLike | None = None
    G: ArrayLike | None = None
    h: ArrayLike | None = None
    alpha: float = 1.0
    row_weights: ArrayLike | None = None
    name: str | None = None
    n: int = field(init=False)
    #: number of equality rows
    m: int = field(init=False)
    #: number of inequality rows
    p: int = field(init=False)

    def __post_init__(self) -> None:
        label = _label(self.name)
        given = tuple(sparse.csr_matrix(x, dtype=np.float64) if sparse.issparse(x) else None for x in (self.A, self.G))
        A = _matrix(self.A, "A", label)
        b = _vector(self.b, "b", label)
        G = _matrix(self.G, "G", label)
        h = _vector(self.h, "h", label)
        if (A is None) != (b is None):
            raise InputError(f"{label}: A and b must be given together (got only {'A' if b is None else 'b'})")
        if (G is None) != (h is None):
            raise InputError(f"{label}: G and h must be given together (got only {'G' if h is None else 'h'})")
        if A is None and G is None:
            raise InputError(f"{label}: has no rows; give A, b and/or G, h")
        if A is not None and A.shape[0] != b.shape[0]:
            raise InputError(f"{label}: A has {A.shape[0]} rows but b has {b.shape[0]} entries")
        if G is not None and G.shape[0] != h.shape[0]:
            raise InputError(f"{label}: G has {G.shape[0]} rows but h has {h.shape[0]} entries")
        if A is not None and G is not None and A.shape[1] != G.shape[1]:
            raise InputError(f"{label}: A has {A.shape[1]} columns but G has {G.shape[1]}")
        n = A.shape[1] if A is not None else G.shape[1]
        if n == 0:
            raise InputError(f"{label}: matrices have zero columns")
        for what, arr in (("A", A), ("b", b), ("G", G), ("h", h)):
            _within_range(arr, what, label)
        m = 0 if A is None else A.shape[0]
        p = 0 if G is None else G.shape[0]
        set_ = object.__setattr__
        set_(self, "alpha", _alpha(self.alpha, label))
        set_(self, "row_weights", _row_weights(self.row_weights, m + p, label))
        set_(self, "A", A if A is not None else np.zeros((0, n)))
        set_(self, "b", b if b is not None else np.zeros(0))
        set_(self, "G", G if G is not None else np.zeros((0, n)))
        set_(self, "h", h if h is not None else np.zeros(0))
        set_(self, "n", n)
        set_(self, "m", m)
        set_(self, "p", p)
        if any(x is not None for x in given):
            self.__dict__["_sparse"] = given

    @classmethod
    def from_arrays(
        cls,
        A: Array,
        b: Array,
        G: Array,
        h: Array,
        *,
        alpha: float = 1.0,
        row_weights: Array | None = None,
        name: str | None = None,
        check: bool = True,
    ) -> Level:
        """A level from arrays its caller built and owns: no copy, no shape check.

        For a control loop's hot path (:class:`hqp.Controller` uses it): ``A`` ``(m, n)``,
        ``b`` ``(m,)``, ``G`` ``(p, n)``, ``h`` ``(p,)``, float64, zero rows where absent,
        ``row_weights`` of ``m + p`` values >= 0 or ``None``. Only NaN and infinities are
        looked for (a task can produce them; ``check=False`` when the caller has), anything
        else is the caller's promise.
        """
        if check and not _all_finite_few(A, b, G, h):  # one test of the four first; each, to name it, only then
            for what, arr in (("A", A), ("b", b), ("G", G), ("h", h)):
                if type(arr) is not np.ndarray and sparse.issparse(arr):  # (`type` first: issparse costs 0.7 us)
                    arr = arr.data  # a sparse matrix's stored entries
                # a finite sum means finite entries (one NaN or inf makes it NaN or inf): one cheap
                # test first, the exact one only when it fails (or a sum overflowed)
                if arr.size and not _finite_sum(arr) and not np.isfinite(arr).all():
                    raise InputError(f"{_label(name)}: {what} contains NaN or inf")
        level = object.__new__(cls)
        level.__dict__.update(
            A=A,
            b=b,
            G=G,
            h=h,
            alpha=alpha,
            row_weights=row_weights,
            name=name,
            n=A.shape[1],
            m=A.shape[0],
            p=G.shape[0],
        )
        is_sparse = not (type(A) is np.ndarray and type(G) is np.ndarray) and (sparse.issparse(A) or sparse.issparse(G))
        level.__dict__["_is_sparse"] = is_sparse  # (Level.is_sparse, known here)
        if is_sparse:  # read as they came (sparse(), row_size), not converted again
            level.__dict__["_sparse"] = tuple(
                (M if M.format == "csr" else M.tocsr()) if sparse.issparse(M) else None for M in (A, G)
            )
        return level

    @property
    def is_sparse(self) -> bool:
        """Whether ``A`` or ``G`` is a scipy sparse matrix (a dense method makes it dense; counted once)."""
        flag = self.__dict__.get("_is_sparse")
        if flag is None:
            flag = self.__dict__["_is_sparse"] = sparse.issparse(self.A) or sparse.issparse(self.G)
        return flag

    def sparse(self) -> tuple[sparse.csr_matrix, sparse.csr_matrix]:
        """``(A, G)`` in CSR: a sparse input as it came, else the dense rows converted once (cached)."""
        given = self.__dict__.get("_sparse", (None, None))
        if given[0] is not None and given[1] is not None:
            return given
        out = (
            given[0] if given[0] is not None else sparse.csr_matrix(self.A),
            given[1] if given[1] is not None else sparse.csr_matrix(self.G),
        )
        self.__dict__["_sparse"] = out
        return out

    @property
    def nonzeros(self) -> int:
        """Stored nonzeros of ``A`` and ``G`` (a sparse input's own count; a dense one's counted once)."""
        count = self.__dict__.get("_nonzeros")
        if count is None:
            given = self.__dict__.get("_sparse", (None, None))
            count = sum(
                g.nnz if g is not None else int(np.count_nonzero(dense)) for g, dense in zip(given, (self.A, self.G))
            )
            self.__dict__["_nonzeros"] = count
        return count

    @property
    def row_size(self) -> float:
        """The largest magnitude of the rows' entries, the equality rows' weights applied (counted once).

        A sparse input's stored entries are read, not its dense copy.
        """
        size = self.__dict__.get("_row_size")
        if size is None:
            given = self.__dict__.get("_sparse", (None, None))
            wa, _ = self.weights()
            size = 0.0
            for rows, stored, w in ((self.A, given[0], wa), (self.G, given[1], None)):
                if not rows.size:
                    continue
                if stored is None and rows.size <= _FEW and type(rows) is np.ndarray:  # a control step's rows
                    flat = rows.tolist()
                    if math.isfinite(sum(map(sum, flat))):  # (a NaN: numpy's max below, which keeps it)
                        size = max(size, _largest_entry(flat, None if w is None else w.tolist()))
                        continue
                per_row = _row_maxima(stored) if stored is not None else np.abs(rows).max(axis=1)
                size = max(size, float(np.max(per_row if w is None else per_row * np.sqrt(w))))
            self.__dict__["_row_size"] = size
        return size

    def weights(self) -> tuple[Array | None, Array | None]:
        """Per-row weights ``(w_A, w_G)``, or ``None`` where every row weighs 1."""
        if self.row_weights is None:
            return None, None
        return self.row_weights[: self.m], self.row_weights[self.m :]

    def cost(self, u: Array) -> float:
        """Level cost :math:`f(u)` of the module docstring (unscaled by ``weight``)."""
        res, viol = self.residuals(u)
        wa, wg = self.weights()
        ca = res @ res if wa is None else res @ (wa * res)
        cg = viol @ viol if wg is None else viol @ (wg * viol)
        return 0.5 * float(ca + cg)

    def residuals(self, u: Array) -> tuple[Array, Array]:
        """``(A u - b, max(0, G u - h))`` at ``u``."""
        res = self.A @ u - self.b  # type: ignore[operator]
        viol = np.maximum(self.G @ u - self.h, 0.0)  # type: ignore[operator]
        return res, viol


#: the largest magnitude of a level's entries: their squares (the QPs' Hessians) stay far from overflow
MAX_ENTRY = 1e50
#: the smallest magnitude of a matrix's largest entry: below, its squares underflow toward zero
MIN_ENTRY = 1e-50


def _within_range(arr: Array | None, what: str, label: str) -> None:
    """Refuse entries whose products would overflow or vanish (``u`` would come out as zeros or NaN)."""
    if arr is None or not arr.size:
        return
    top = float(np.max(np.abs(arr)))
    if top > MAX_ENTRY:
        raise InputError(
            f"{label}: {what} has entries up to {top:.3g}, beyond {MAX_ENTRY:g}: scale the level's rows (A with b, "
            "G with h): its answer does not change, and their products stay within floating point"
        )
    if what in ("A", "G") and 0.0 < top < MIN_ENTRY:
        raise InputError(
            f"{label}: {what} has entries of at most {top:.3g}, below {MIN_ENTRY:g}: scale the level's rows up "
            "(A with b, G with h): its answer does not change, and their products do not vanish"
        )


def _alpha(value: object, label: str) -> float:
    try:
        alpha = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{label}: alpha must be a number >= 0, got {type(value).__name__}") from None
    if not np.isfinite(alpha) or alpha < 0:
        raise InputError(f"{label}: alpha must be a finite number >= 0, got {alpha}")
    return alpha


def _row_weights(value: ArrayLike | None, rows: int, label: str) -> Array | None:
    if value is None:
        return None
    w = _vector(value, "row_weights", label)
    if w.shape[0] != rows:
        raise InputError(
            f"{label}: row_weights has {w.shape[0]} entries, expected one per row "
            f"({rows}: equality rows then inequality rows)"
        )
    if (w < 0).any():
        raise InputError(f"{label}: every row weight must be finite and >= 0")
    return w
