"""A validated hierarchy: the levels, the hard constraints under them, the input size."""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import cache
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import sparse

from .errors import InfeasibleError, InputError
from .level import Level, _matrix, _vector

Array = NDArray[np.float64]


class Bounds(NamedTuple):
    """``lb <= u <= ub``, checked once (:func:`check_bounds`), with what the methods read of it.

    ``lower`` and ``upper`` hold ``-inf`` / ``+inf`` where a side is absent; ``finite`` is the
    pair of masks of the finite ``upper`` and ``lower`` entries, ``(None, None)`` when every
    entry is finite.
    """

    lb: Array | None
    ub: Array | None
    lower: Array
    upper: Array
    finite: tuple[Array | None, Array | None]


#: a level whose largest row entry (its weights applied) is within these is solved as it is
WELL_SCALED = (0.25, 4.0)


def row_scale(level: Level) -> float:
    """``2^-e``, with ``2^e`` about the level's largest row entry (weighted), when that is outside :data:`WELL_SCALED`.

    1 for a level of rows about one in size, as the tasks' Jacobians are (its QP then stays as it is).
    """
    scale = level.__dict__.get("_row_scale")  # (counted once a level, as its row size)
    if scale is None:
        top = level.row_size
        scale = 1.0 if top == 0.0 or WELL_SCALED[0] <= top <= WELL_SCALED[1] else math.ldexp(1.0, -math.frexp(top)[1])
        level.__dict__["_row_scale"] = scale
    return scale


class Hierarchy:
    """Levels (highest priority first) and the hard constraints that hold under all of them.

    Hard constraints are ``lb <= u <= ub`` (entries may be ``-inf`` / ``+inf``) and
    ``G u <= h``; they are never relaxed. Made by :func:`build_hierarchy`, which checks them.
    """

    __slots__ = ("G", "bounds", "groups", "h", "lb", "levels", "n", "ub")

    def __init__(
        self,
        levels: tuple[Level, ...],
        n: int,
        bounds: Bounds | None,
        G: Array | None,
        h: Array | None,
        groups: Array | None = None,
    ) -> None:
        self.levels, self.n, self.bounds, self.G, self.h = levels, n, bounds, G, h
        self.lb, self.ub = (None, None) if bounds is None else (bounds.lb, bounds.ub)
        #: a label per input: the inputs of one robot (always scaled together by nsb and strict's saturation);
        #: ``None``: all inputs one robot's
        self.groups = groups

    @property
    def names(self) -> tuple[str, ...]:
        """Each level's name, ``"level k"`` where it has none (for reports and messages)."""
        return tuple(level.name or f"level {k}" for k, level in enumerate(self.levels))

    def well_scaled(self) -> Hierarchy:
        """The hierarchy with each badly scaled level's rows multiplied by a power of two (:func:`row_scale`).

        A level's answer does not change when its rows (``A`` with ``b``, ``G`` with ``h``)
        are multiplied by one positive number; the QPs' regularisation and their back-ends'
        tolerances are absolute, so they mean the same at every level only when the rows
        are of about one size. A power of two changes no digit. Itself when no level needs it.
        """
        scales = self.row_scales()
        if scales is None:
            return self
        levels = tuple(
            level if s == 1.0 else _with_rows(level, level.A * s, level.b * s, level.G * s, level.h * s)
            for level, s in zip(self.levels, scales)
        )
        return Hierarchy(levels, self.n, self.bounds, self.G, self.h, self.groups)

    def row_scales(self) -> tuple[float, ...] | None:
        """Each level's :func:`row_scale`, the factors :meth:`well_scaled` applies; ``None`` when all are 1."""
        scales = None
        for k, level in enumerate(self.levels):  # a loop: a control step's levels are all scaled 1
            s = row_scale(level)
            if s != 1.0 and scales is None:
                scales = [1.0] * len(self.levels)
            if scales is not None:
                scales[k] = s
        return None if scales is None else tuple(scales)

    def dense(self) -> Hierarchy:
        """The hierarchy with every sparse row matrix made dense (for the dense methods); itself when none is."""
        if not any(level.is_sparse for level in self.levels):
            return self
        levels = tuple(_with_rows(level, _dense(level.A), level.b, _dense(level.G), level.h) for level in self.levels)
        return Hierarchy(levels, self.n, self.bounds, self.G, self.h, self.groups)

    @property
    def has_inequality_rows(self) -> bool:
        return any(level.p > 0 for level in self.levels)

    @property
    def has_bounds(self) -> bool:
        return self.bounds is not None

    @property
    def lb_or_inf(self) -> Array:
        return self.bounds.lower if self.bounds is not None else _infinite(self.n, -np.inf)

    @property
    def ub_or_inf(self) -> Array:
        return self.bounds.upper if self.bounds is not None else _infinite(self.n, np.inf)

    @property
    def finite_bounds(self) -> tuple[Array | None, Array | None]:
        """Masks of the finite ``ub`` and ``lb`` entries; ``(None, None)`` when every one is finite."""
        return self.bounds.finite if self.bounds is not None else (None, None)

    def hard_conflict(self) -> InfeasibleError | None:
        r"""``None`` if some ``u`` meets the bounds and ``G u <= h``; else the error, with its proof.

        Asked only after a back-end failed (back-ends report an empty set in many ways:
        infeasible, iteration limit, "not found"). The proof is the elastic LP

        .. math:: \min_{u, s} \mathbf 1^T s \quad\text{s.t.}\quad G u - s \le h,\; s \ge 0,\; lb \le u \le ub

        (solved by HiGHS through scipy): a positive optimum means no ``u`` exists, and its
        multipliers (a Farkas certificate) name the rows and bounds that conflict.
        """
        if self.G is None:
            return None  # lb <= ub was checked on input: the box alone is never empty
        from scipy.optimize import linprog

        n, r = self.n, self.G.shape[0]
        lo, hi = self.lb_or_inf, self.ub_or_inf
        bounds = [(None if a == -np.inf else a, None if b == np.inf else b) for a, b in zip(lo, hi)]
        bounds += [(0.0, None)] * r
        A = np.hstack([self.G, -np.eye(r)])
        cost = np.concatenate([np.zeros(n), np.ones(r)])
        res = linprog(cost, A_ub=A, b_ub=self.h, bounds=bounds, method="highs")
        scale = 1.0 + float(np.max(np.abs(self.h), initial=0.0))
        if res.status != 0 or res.fun <= 1e-9 * scale:
            return None
        tiny = 1e-9 * max(1.0, float(np.max(np.abs(res.ineqlin.marginals))))
        rows = tuple(int(i) for i in np.flatnonzero(np.abs(res.ineqlin.marginals) > tiny))
        lower = [f"lb[{i}]" for i in np.flatnonzero(np.abs(res.lower.marginals[:n]) > tiny)]
        upper = [f"ub[{i}]" for i in np.flatnonzero(np.abs(res.upper.marginals[:n]) > tiny)]
        bounds_in = tuple(lower + upper)
        what = f"row{'s' if len(rows) != 1 else ''} {', '.join(map(str, rows)) or '?'} of G u <= h"
        if bounds_in:
            what += f" and the bounds {', '.join(bounds_in)}"
        return InfeasibleError(
            f"the hard constraints admit no u: {what} cannot hold together "
            f"(the least total violation of those rows is {res.fun:.3g})",
            rows=rows,
            bounds=bounds_in,
            violation=float(res.fun),
        )


def _with_rows(level: Level, A, b: Array, G, h: Array) -> Level:
    """``level`` with other arrays for its rows (its weights, priority factor and name kept; nothing re-checked)."""
    return Level.from_arrays(A, b, G, h, alpha=level.alpha, row_weights=level.row_weights, name=level.name, check=False)


def _dense(M) -> Array:
    return M.toarray() if sparse.issparse(M) else M


def build_hierarchy(
    levels: Sequence[Level],
    *,
    lb: ArrayLike | None = None,
    ub: ArrayLike | None = None,
    G: ArrayLike | None = None,
    h: ArrayLike | None = None,
) -> Hierarchy:
    """Check that the levels fit together and with the hard constraints."""
    levels, n = check_levels(levels)
    G_, h_ = _hard_rows(G, h, n) if G is not None or h is not None else (None, None)
    return Hierarchy(levels, n, check_bounds(lb, ub, n), G_, h_)


def check_bounds(lb: ArrayLike | None, ub: ArrayLike | None, n: int) -> Bounds | None:
    """``lb <= u <= ub`` checked (sizes, NaN, the wrong infinity, ``lb <= ub``); ``None`` when absent or infinite."""
    lb_, lb_finite = _bound(lb, "lb", n, -np.inf)
    ub_, ub_finite = _bound(ub, "ub", n, np.inf)
    if lb_ is None and ub_ is None:
        return None
    lower = lb_ if lb_ is not None else _infinite(n, -np.inf)
    upper = ub_ if ub_ is not None else _infinite(n, np.inf)
    if lb_ is not None and ub_ is not None and _crossed(lb_, ub_):
        i = int(np.argmax(lb_ > ub_))
        raise InputError(f"bounds: lb[{i}] = {lb_[i]} is above ub[{i}] = {ub_[i]}")
    finite = (None, None) if lb_finite and ub_finite else (np.isfinite(upper), np.isfinite(lower))
    return Bounds(lb_, ub_, lower, upper, finite)


@cache
def _infinite(n: int, value: float) -> Array:
    """A shared, read-only vector of ``n`` infinities (an absent side of the box)."""
    out = np.full(n, value)
    out.setflags(write=False)
    return out


def check_levels(levels: Sequence[Level] | Level) -> tuple[tuple[Level, ...], int]:
    """The levels as a tuple and their number of columns; checks types and widths (no arrays)."""
    if isinstance(levels, Level):
        return (levels,), levels.n
    try:
        levels = tuple(levels)
    except TypeError:
        raise InputError(f"levels must be a list of hqp.Level, got {type(levels).__name__}") from None
    if not levels:
        raise InputError("levels is empty: give at least one hqp.Level")
    first = levels[0]
    if not isinstance(first, Level):
        raise InputError(f"level 0: expected hqp.Level, got {type(first).__name__}")
    n = first.n
    for k, level in enumerate(levels):
        if not isinstance(level, Level):
            raise InputError(f"level {k}: expected hqp.Level, got {type(level).__name__}")
        if level.n != n:
            name = level.name or f"level {k}"
            raise InputError(f"level {k} ({name!r}): rows have {level.n} columns, level 0 has {n}")
    return levels, n


def _hard_rows(G: ArrayLike | None, h: ArrayLike | None, n: int) -> tuple[Array | None, Array | None]:
    G_ = _matrix(G, "G", "hard constraints")
    h_ = _vector(h, "h", "hard constraints")
    if (G_ is None) != (h_ is None):
        raise InputError("hard constraints: G and h must be given together")
    if G_ is not None:
        if G_.shape[1] != n:
            raise InputError(f"hard constraints: G has {G_.shape[1]} columns, the levels have {n}")
        if G_.shape[0] != h_.shape[0]:
            raise InputError(f"hard constraints: G has {G_.shape[0]} rows but h has {h_.shape[0]} entries")
    return G_, h_


#: up to this many inputs the bounds are checked in Python floats: a numpy reduction's cost (1-3 us) is then its work
_FEW = 16


def _crossed(lb: Array, ub: Array) -> bool:
    """Whether some ``lb[i] > ub[i]``."""
    if lb.shape[0] <= _FEW:
        return any(lo > hi for lo, hi in zip(lb.tolist(), ub.tolist()))
    return bool((lb > ub).any())


def _bound(value: ArrayLike | None, what: str, n: int, infinite: float) -> tuple[Array | None, bool]:
    """Checked bound vector, ``None`` when absent or infinite everywhere; and whether every entry is finite."""
    if value is None:
        return None, False
    try:
        arr = value if type(value) is np.ndarray and value.dtype == np.float64 else np.asarray(value, dtype=np.float64)
        if arr.ndim != 1:
            arr = arr.reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"bounds: {what} must be a numeric vector, got {type(value).__name__}") from None
    if arr.size == 1 and n > 1:
        arr = np.full(n, arr[0])
    if arr.shape[0] != n:
        raise InputError(f"bounds: {what} has {arr.shape[0]} entries, expected {n}")
    # a finite sum: every entry finite (one NaN or inf makes it NaN or inf); Python's sum for a control
    # step's few inputs (a numpy reduction costs more there)
    if math.isfinite(sum(arr.tolist()) if n <= _FEW else float(arr.sum())):
        return arr, True
    # one comparison rejects NaN and the wrong infinity (lb = +inf, ub = -inf) together
    ok = (arr < np.inf) if infinite < 0 else (arr > -np.inf)
    if not ok.all():
        raise InputError(f"bounds: {what} contains NaN or {-infinite}")
    if (arr == infinite).all():
        return None, False  # no bound at all
    return arr, bool(np.isfinite(arr).all())  # a sum that overflowed: finite after all
