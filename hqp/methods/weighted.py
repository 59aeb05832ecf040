r"""One QP with the levels flattened under weights (``method="weighted"``): the paper's Eq. (9).

Stacking every task (Eqs. 7-8) and weighting level :math:`i` by :math:`\alpha_i`
(``Level.alpha``) gives

.. math::

    \min_{u,w}\; \sum_i \alpha_i \Big(\tfrac12\|W_{A,i}^{1/2}(A_i u - b_i)\|^2
        + \tfrac12\|W_{G,i}^{1/2} w_i\|^2\Big) + \tfrac12\epsilon\|u\|^2
    \quad\text{s.t.}\quad G_i u - w_i \le h_i,\ \text{hard rows and bounds}.

With every task of the form :math:`u = v_i` this is the normalised weighted sum
:math:`u = \sum_i \alpha_i v_i / \sum_i \alpha_i` (the motor schema); with a
one-hot :math:`\alpha` it selects one task (the layered scheme).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..backends import QP
from ..linalg import solve_and_null_space, weighted_equality_rows
from ..problem import Hierarchy

Array = NDArray[np.float64]


def stacked_rows(hierarchy: Hierarchy) -> tuple[Array, Array]:
    r"""Equality rows of every level scaled by :math:`\sqrt{\alpha_i w}`."""
    blocks, rhs = [], []
    for level in hierarchy.levels:
        A, b = weighted_equality_rows(level)
        s = np.sqrt(level.alpha)
        blocks.append(A * s)
        rhs.append(b * s)
    return np.vstack(blocks), np.concatenate(rhs)


def solve_weighted_closed_form(hierarchy: Hierarchy, *, damping: float, rcond: float) -> Array:
    """Minimum-norm weighted least squares, for hierarchies without any inequality or hard row."""
    A, b = stacked_rows(hierarchy)
    u, _ = solve_and_null_space(A, b, damping=damping, rcond=rcond)
    return u


def weighted_qp(hierarchy: Hierarchy, epsilon: float) -> QP:
    """The single QP of the module docstring, in the variables ``x = (u, w_1, ..., w_K)``."""
    n = hierarchy.n
    A, b = stacked_rows(hierarchy)
    p_total = sum(level.p for level in hierarchy.levels)
    nx = n + p_total
    P = np.zeros((nx, nx))
    P[:n, :n] = A.T @ A
    P.flat[:: nx + 1] += epsilon
    q = np.zeros(nx)
    q[:n] = -(A.T @ b)
    rows, rhs = [], []
    col = n
    for level in hierarchy.levels:
        if not level.p:
            continue
        _, wg = level.weights()
        idx = np.arange(col, col + level.p)
        P[idx, idx] += level.alpha * (1.0 if wg is None else wg)
        block = np.zeros((level.p, nx))
        block[:, :n] = level.G
        block[:, idx] = -np.eye(level.p)
        rows.append(block)
        rhs.append(level.h)
        col += level.p
    if hierarchy.G is not None:
        block = np.zeros((hierarchy.G.shape[0], nx))
        block[:, :n] = hierarchy.G
        rows.append(block)
        rhs.append(hierarchy.h)
    lb = ub = None
    if hierarchy.has_bounds:
        lo = hierarchy.lb if hierarchy.lb is not None else np.full(n, -np.inf)
        hi = hierarchy.ub if hierarchy.ub is not None else np.full(n, np.inf)
        lb = np.concatenate((lo, np.full(p_total, -np.inf)))
        ub = np.concatenate((hi, np.full(p_total, np.inf)))
    G, h = (np.vstack(rows), np.concatenate(rhs)) if rows else (None, None)
    return QP(P, q, G, h, lb, ub, 0.5 * float(b.dot(b)))
