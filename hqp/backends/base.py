r"""The back-end interface: one dense convex QP in, a primal solution and a status out.

.. math::

    \min_x \tfrac12 x^T P x + q^T x \quad\text{s.t.}\quad G x \le h,\; lb \le x \le ub .

Equality constraints never reach a back-end: the cascade eliminates them by a
null-space parameterisation, so back-ends that reject dependent equality rows are
safe. This layer knows nothing of levels, robots or files.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


class QP(NamedTuple):
    """Dense QP data. ``G``/``h`` and ``lb``/``ub`` may be ``None`` (absent).

    A named tuple: made several times per control step, it costs a third of a frozen dataclass.
    """

    P: Array
    q: Array
    G: Array | None = None
    h: Array | None = None
    lb: Array | None = None
    ub: Array | None = None

    @property
    def n(self) -> int:
        return self.q.shape[0]

    def violation(self, x: Array) -> float:
        """Largest constraint violation of ``x`` (0 when feasible, ``inf`` when ``x`` has NaN or inf)."""
        if not np.isfinite(x).all():
            return float("inf")
        v = 0.0
        if self.G is not None and self.G.shape[0]:
            v = max(v, (self.G @ x - self.h).max())
        if self.lb is not None:
            v = max(v, (self.lb - x).max())
        if self.ub is not None:
            v = max(v, (x - self.ub).max())
        return float(v)


@dataclass(slots=True)
class QPResult:
    """What a back-end returned: ``x`` is ``None`` unless ``found``."""

    x: Array | None
    found: bool
    status: str
    solve_time: float = 0.0
    iterations: int = 0


@dataclass(frozen=True)
class Preset:
    """Settings of one back-end at one accuracy, with the tolerance they deliver.

    Attributes:
        settings: keyword arguments passed to the back-end untouched.
        tolerance: constraint violation accepted from this back-end [same unit as
            the rows]; also the amount by which held inequality rows are relaxed.

    """

    settings: dict[str, Any] = field(default_factory=dict)
    tolerance: float = 1e-9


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
