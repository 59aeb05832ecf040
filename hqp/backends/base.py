r"""The back-end interface: one dense convex QP in, a primal solution and a status out.

.. math::

    \min_x \tfrac12 x^T P x + q^T x + c \quad\text{s.t.}\quad g \le G x \le h,\; lb \le x \le ub .

The rows are two-sided, as DAQP, OSQP and ProxQP take them (a side may be infinite, and
``g`` absent means every row is ``G x <= h``); :meth:`QP.one_sided` gives them as
``G x <= h`` for the back-ends that take only that. Equality constraints never reach a
back-end: the cascade eliminates them by a null-space parameterisation, so back-ends that
reject dependent equality rows are safe. This layer knows nothing of levels, robots or files.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


class QP(NamedTuple):
    """Dense QP data. ``G``/``h`` (with ``g``, the rows' lower side) and ``lb``/``ub`` may be ``None`` (absent).

    ``c`` is the objective's constant: back-ends ignore it; the certificate
    (:mod:`hqp.methods.certificate`) measures a point's gap relative to the whole objective
    (a level's cost), so the cascade passes the part of the cost that no ``x`` changes.
    """

    P: Array
    q: Array
    G: Array | None = None
    h: Array | None = None
    lb: Array | None = None
    ub: Array | None = None
    c: float = 0.0
    g: Array | None = None

    @property
    def n(self) -> int:
        return self.q.shape[0]

    @property
    def rows(self) -> int:
        """The number of rows of ``G``."""
        return 0 if self.G is None else self.G.shape[0]

    def one_sided(self) -> OneSided:
        """The rows as ``G1 x <= h1``: ``G x <= h`` where ``h`` is finite, then ``-G x <= -g`` where ``g`` is."""
        if self.g is None:
            if self.G is None:
                return OneSided(np.zeros((0, self.n)), np.zeros(0), _NONE, _NONE)
            upper = np.flatnonzero(np.isfinite(self.h))
            if upper.shape[0] == self.h.shape[0]:
                return OneSided(self.G, self.h, upper, _NONE)
            return OneSided(self.G[upper], self.h[upper], upper, _NONE)
        upper = np.flatnonzero(np.isfinite(self.h))
        lower = np.flatnonzero(np.isfinite(self.g))
        return OneSided(
            np.vstack((self.G[upper], -self.G[lower])), np.concatenate((self.h[upper], -self.g[lower])), upper, lower
        )

    def violation(self, x: Array) -> float:
        """Largest constraint violation of ``x`` (0 when feasible, ``inf`` when ``x`` has NaN or inf)."""
        if not np.isfinite(x).all():
            return float("inf")
        v = 0.0
        if self.rows:
            Gx = self.G.dot(x)
            v = max(v, (Gx - self.h).max())
            if self.g is not None:
                v = max(v, (self.g - Gx).max())
        if self.lb is not None:
            v = max(v, (self.lb - x).max())
        if self.ub is not None:
            v = max(v, (x - self.ub).max())
        return float(v)


_NONE = np.zeros(0, dtype=np.intp)


class OneSided(NamedTuple):
    """A QP's rows as ``G x <= h`` (:meth:`QP.one_sided`): which rows of ``G`` gave ``upper`` and ``lower`` ones."""

    G: Array
    h: Array
    upper: Array
    lower: Array

    def signed(self, z: Array, rows: int) -> Array:
        """The multipliers of the one-sided rows (each >= 0), as one signed multiplier per two-sided row."""
        out = np.zeros(rows)
        k = self.upper.shape[0]
        np.add.at(out, self.upper, z[:k])
        np.subtract.at(out, self.lower, z[k:])
        return out


@dataclass(slots=True)
class QPResult:
    """What a back-end returned: ``x`` is ``None`` unless ``found``.

    ``z`` (one per row of ``G``) and ``z_box`` (one per variable) are the multipliers, when
    the back-end gives them, positive where an upper side acts and negative where a lower
    one does (qpsolvers' convention for the box); the engine certifies ``x`` with them.
    """

    x: Array | None
    found: bool
    status: str
    solve_time: float = 0.0
    iterations: int = 0
    z: Array | None = None
    z_box: Array | None = None


@dataclass(frozen=True)
class Preset:
    """Settings of one back-end at one accuracy, with the tolerance they deliver.

    Attributes:
        settings: keyword arguments passed to the back-end untouched.
        tolerance: constraint violation accepted from this back-end [same unit as
            the rows]; also the amount by which held inequality rows are relaxed.
        gap: the optimality gap a point is certified within, relative to ``1 + |cost|``
            (:mod:`hqp.methods.certificate`; the accuracy's, :data:`hqp.backends.presets.GAP`).

    """

    settings: dict[str, Any] = field(default_factory=dict)
    tolerance: float = 1e-9
    gap: float = 1e-7


class Backend:
    """A QP back-end with optional persistent workspaces, one per ``slot``.

    A ``slot`` is a stable key for "the same QP as last control step" (the level
    index in the cascade): back-ends that can update data and warm-start reuse
    the workspace stored under it when the dimensions match.
    """

    name: str = ""
    #: settings to ask again with when the back-end misses a QP, in order (each over its
    #: own settings): the recovery of :mod:`hqp.methods.attempts` tries them first
    retry_settings: tuple[dict[str, Any], ...] = ()

    def __init__(self, settings: dict[str, Any] | None = None) -> None:
        self.settings = dict(settings or {})

    def solve(self, qp: QP, slot: int = 0) -> QPResult:  # pragma: no cover - interface
        raise NotImplementedError

    def reset(self) -> None:
        """Forget every workspace (next solves start cold)."""

    def solve_or_fail(self, qp: QP, slot: int = 0) -> QPResult:
        """:meth:`solve`, an exception raised inside the back-end turned into a failed result.

        A setting the back-end does not know, a value it cannot take: the result's status
        names the exception, and the caller raises an error naming the level.
        """
        try:
            return self.solve(qp, slot)
        except Exception as exc:  # whatever a back-end raises becomes its status
            first_line = (str(exc).splitlines() or [""])[0][:200]
            return QPResult(None, False, f"{type(exc).__name__}: {first_line}")
