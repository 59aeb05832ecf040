r"""The closed-form methods: the paper's NSB composition and the strict lexicographic recursion.

**NSB** (Antonelli, Arrichiello, Chiaverini 2008, Eq. 6, chained for ``K`` levels):
each task velocity is computed alone, :math:`v_i = A_i^{\#} b_i`, and each lower
one is projected on the null space of the level *immediately above it*,

.. math::

    u = v_1 + N_1\big(v_2 + N_2(v_3 + \dots + N_{K-1} v_K)\big),
    \qquad N_i = I - A_i^{\#} A_i .

**Strict** (Siciliano–Slotine): each level is solved in the null space of *all*
levels above it, which gives the lexicographic least-squares optimum of minimum norm,

.. math::

    u_k = u_{k-1} + Z_{k-1} (A_k Z_{k-1})^{\#} (b_k - A_k u_{k-1}),
    \qquad Z_k = Z_{k-1}\,\operatorname{null}(A_k Z_{k-1}),

with :math:`u_0 = 0`, :math:`Z_0 = I`. The two coincide when every lower task
velocity already lies in the null space above (e.g. :math:`A_2 = I`, the paper's
move-to-goal) and differ otherwise.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..linalg import frobenius, pinv_step, solve_and_null_space, weighted_equality_rows
from ..problem import Hierarchy

Array = NDArray[np.float64]


def solve_nsb(hierarchy: Hierarchy, *, damping: float, rcond: float) -> tuple[Array, list[bool]]:
    """Eq. (6) of the paper, evaluated from the lowest level up; returns ``(u, optimised)``."""
    acc = np.zeros(hierarchy.n)
    for level in reversed(hierarchy.levels):
        A, b = weighted_equality_rows(level)
        if A.shape[0] == 0:
            continue  # a level without equality rows projects nothing away
        # v_i + N_i acc, with N_i acc = acc - A^# (A acc): no n x n projector, no A^# formed
        acc = pinv_step(A, b, acc, damping=damping, rcond=rcond)
    return acc, [True] * len(hierarchy.levels)


def solve_strict(hierarchy: Hierarchy, *, damping: float, rcond: float) -> tuple[Array, list[bool]]:
    """Null-space recursion of the module docstring; returns ``(u, optimised)``."""
    n = hierarchy.n
    u = np.zeros(n)
    Z: Array | None = None  # None stands for the identity (nothing fixed yet)
    optimised = []
    for k, level in enumerate(hierarchy.levels):
        if Z is not None and Z.shape[1] == 0:
            optimised.append(False)  # empty null space: this level cannot move u
            continue
        A, b = weighted_equality_rows(level)
        M = A if Z is None else A.dot(Z)  # .dot: cheaper than @ on a control step's small arrays
        r = b if k == 0 else b - A.dot(u)
        z, null = solve_and_null_space(M, r, damping=damping, rcond=rcond, scale=frobenius(A))
        if Z is None:
            u = z  # u was zero
            Z = null
        else:
            u = u + Z.dot(z)
            Z = Z.dot(null)
        optimised.append(True)
    return u, optimised


#: robots up to which the blocks are found on dense arrays (scipy.sparse's constructors and its connected
#: components cost 70-100 µs each: 700 µs a step for a 10-robot team)
DENSE_ROBOTS = 64


def coupled_blocks(matrices: Sequence[Any], groups: Array | None) -> Array | None:
    """A block label per input: the robots (``groups``, a label per input) a row of ``matrices`` joins are one block.

    A robot's inputs are always one block (its direction is kept); robots joined by a
    row, directly or in a chain, share one. ``None`` when there is one block (or no
    ``groups``: every input one robot's, the paper's one scale). Rows that decouple
    (robots far apart, no row between them) make the hierarchy a product of independent
    ones, and Eq. (6) is block-wise.
    """
    if groups is None:
        return None
    count = int(groups.max()) + 1 if groups.size else 0
    if count <= 1:
        return None
    parts = [A for A in matrices if A.shape[0]]
    if not parts:
        return groups
    if count <= DENSE_ROBOTS and all(type(A) is np.ndarray for A in parts):
        member = np.eye(count)[groups]  # inputs x robots: each input's robot
        by_robot = (np.vstack(parts) != 0.0) @ member  # rows x robots: how many of a robot's inputs each row has
        blocks = _components((by_robot.T @ by_robot) != 0.0)  # robots x robots: a row joins them
        found = int(blocks.max()) + 1
    else:  # a large or sparse team: the same products on the rows' pattern, sparse
        from scipy.sparse import csr_matrix, vstack
        from scipy.sparse.csgraph import connected_components

        touch = vstack([csr_matrix(A) for A in parts]).tocsr()
        touch.data = np.ones_like(touch.data)
        member = csr_matrix((np.ones(groups.size), (np.arange(groups.size), groups)), shape=(groups.size, count))
        by_robot = touch @ member
        found, blocks = connected_components(by_robot.T @ by_robot, directed=False)
    return None if found == 1 else blocks[groups]


def _components(joined: Array) -> Array:
    """Each robot's block, numbered from 0 by its least robot, from a robots x robots boolean ``joined``.

    A robot takes the least label among the robots it is joined to, and then that label's
    own label, until nothing changes: each label is then the least robot of its block.
    """
    count = joined.shape[0]
    joined = joined | np.eye(count, dtype=bool)  # a robot no row touches is a block of its own
    labels = np.arange(count)
    while True:
        least = np.where(joined, labels, count).min(axis=1)  # the least label among its robots (itself too)
        least = least[least]  # and that label's own (a label is never above its robot: labels only shrink)
        if np.array_equal(least, labels):
            return np.unique(labels, return_inverse=True)[1]
        labels = least


def saturate_blocks(u: Array, lb: Array | None, ub: Array | None, labels: Array | None) -> tuple[Array, float]:
    r"""``u`` scaled into its bounds block by block (:func:`coupled_blocks`), and the smallest factor.

    Each independent block keeps its own direction (the paper's saturation, per block):
    a robot that must turn hard is slowed, not the team's robots that no row ties to it.
    One block (``labels`` ``None``) is :func:`saturate`.
    """
    if labels is None:
        s = saturate(u, lb, ub)
        return (u if s == 1.0 else u * s), s
    scale = np.ones_like(u)
    for block in np.unique(labels):
        idx = np.flatnonzero(labels == block)
        scale[idx] = saturate(u[idx], None if lb is None else lb[idx], None if ub is None else ub[idx])
    return u * scale, float(scale.min())


def saturate(u: Array, lb: Array | None, ub: Array | None) -> float:
    r"""Largest :math:`s \in (0, 1]` with :math:`lb \le s\,u \le ub` (the paper's "saturation").

    Scaling keeps the direction of ``u`` and so the priorities' geometry; it needs
    ``lb <= 0 <= ub`` (``u = 0`` admissible), else :class:`~hqp.InputError`.
    """
    if u.shape[0] > _SCALAR_SIZE:
        return _saturate_arrays(u, lb, ub)
    s = 1.0  # a control point's few inputs: Python floats, a fifth of the masks' time
    x = u.tolist()
    if ub is not None:
        for xi, hi in zip(x, ub.tolist()):
            if hi < 0.0:
                raise InputError(_NEEDS_ZERO)
            if xi > hi:
                s = min(s, hi / xi)
    if lb is not None:
        for xi, lo in zip(x, lb.tolist()):
            if lo > 0.0:
                raise InputError(_NEEDS_ZERO)
            if xi < lo:
                s = min(s, lo / xi)
    return s


#: up to this many inputs, :func:`saturate` loops over Python floats
_SCALAR_SIZE = 16
_NEEDS_ZERO = "saturation by scaling needs lb <= 0 <= ub (u = 0 must be admissible); use method='hqp' for other bounds"


def _saturate_arrays(u: Array, lb: Array | None, ub: Array | None) -> float:
    """:func:`saturate` with boolean masks (a team's hundreds of inputs)."""
    if (lb is not None and (lb > 0).any()) or (ub is not None and (ub < 0).any()):
        raise InputError(_NEEDS_ZERO)
    s = 1.0
    if ub is not None:
        over = u > ub
        if over.any():
            s = min(s, float(np.min(ub[over] / u[over])))
    if lb is not None:
        under = u < lb
        if under.any():
            s = min(s, float(np.min(lb[under] / u[under])))
    return s
