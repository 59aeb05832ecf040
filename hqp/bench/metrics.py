"""Metrics of the benchmark: lexicographic success against a reference, and the shifted geometric mean."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..backends.presets import GAP

#: relative cost tolerance of "at the lexicographic optimum" per accuracy preset: what the engine certifies
TOLERANCE = GAP
#: shift of the shifted geometric mean of times [s]: on the scale of a control-loop QP (10 us)
TIME_SHIFT = 1e-5


def level_errors(costs: ArrayLike, reference: ArrayLike) -> np.ndarray:
    """``(cost_k - ref_k) / (1 + |ref_k|)`` per level: positive means worse than the reference."""
    c, r = np.asarray(costs, float), np.asarray(reference, float)
    return (c - r) / (1.0 + np.abs(r))


def lexicographic_success(costs: ArrayLike, reference: ArrayLike, tol: float) -> tuple[bool, float]:
    """Whether ``costs`` is the lexicographic optimum within ``tol``, and the error that decided.

    Levels are compared in priority order; the first one that differs by more than
    ``tol`` decides: worse than the reference is a failure. Better than the reference
    at a level means the reference gave up something above or was inaccurate, and the
    levels after it can no longer be compared: it counts as a success (the hard
    constraints are checked separately).
    """
    err = level_errors(costs, reference)
    for e in err:
        if e > tol:
            return False, float(e)
        if e < -tol:
            return True, float(e)
    return True, float(np.max(np.abs(err), initial=0.0))


def shifted_geometric_mean(values: ArrayLike, shift: float) -> float:
    r""":math:`\exp(\operatorname{mean}\log(x_i + s)) - s`; ``shift`` must be on the metric's scale."""
    x = np.asarray(values, float)
    if x.size == 0:
        return float("nan")
    return float(np.exp(np.mean(np.log(x + shift))) - shift)
