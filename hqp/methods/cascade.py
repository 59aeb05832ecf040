r"""The hierarchical QP, solved level by level (``method="hqp"``).

Level :math:`k` solves, over the correction :math:`z` and the slacks :math:`w` of
its own inequality rows,

.. math::

    \min_{z,w}\; \tfrac12\|W_A^{1/2}(A_k (u_{k-1} + Z z) - b_k)\|^2 + \tfrac12 \|W_G^{1/2} w\|^2
                 + \tfrac12 \epsilon (\|z\|^2 + \|w\|^2)

    \text{s.t.}\quad G_k (u_{k-1} + Z z) - w \le h_k,\qquad
    G_j (u_{k-1} + Z z) \le h_j + w_j^\star + \tau \;\; (j < k),\qquad
    \text{hard rows and bounds on } u_{k-1} + Z z,

where :math:`Z` is an orthonormal basis of the null space of every equality row
above (so those rows keep exactly the values they reached — no equality
constraint is ever handed to a back-end, which makes dependent rows harmless and
shrinks the later QPs), :math:`w_j^\star = \max(0, G_j u_j - h_j)` the slack level
:math:`j` settled on, :math:`\tau` a margin of :data:`MARGIN` (10⁻¹⁰) given to the
held and hard rows active at :math:`u_{k-1}` (so :math:`z = 0` stays feasible), and
:math:`\epsilon = \lambda^2 + \epsilon_0` the damping plus a tiny regularisation
that makes every QP strictly convex (quadprog and DAQP need it). When :math:`Z`
has no column left, the lower levels cannot move :math:`u` and the cascade stops.

The arithmetic around the back-end calls is compiled
(:mod:`hqp.methods.cascade_kernels`); this module drives it, calls the back-end and
turns the kernels' status codes into errors.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..backends import QP, Backend
from ..backends.daqp_native import NativeDaqp
from ..errors import InfeasibleError, InputError, SolverError
from ..level import Level
from ..problem import Hierarchy
from . import cascade_kernels as kern

Array = NDArray[np.float64]

#: margin given to rows active at the previous level's solution [row units]: small
#: enough not to change what the levels below achieve (a margin of 1e-8 moved
#: lower-level costs by 1e-6 on the test hierarchies), large enough to spare the
#: active-set back-ends the degenerate vertex that many rows active at z = 0 form
MARGIN = 1e-10


class CascadeResult(NamedTuple):
    """``u``, which levels were optimised, the back-end's time [s] and iterations, rows held."""

    u: Array
    optimised: list[bool]
    solve_time: float
    iterations: int
    held_rows: bool  #: whether inequality rows were held (relaxed by the tolerance) below their level


class _Layout:
    """Views of one QP's dimensions into the workspace's ``qbuf``, for the back-ends."""

    __slots__ = ("qp",)

    def __init__(self, qbuf: Array, nx: int, rows: int, nbox: int) -> None:
        o_f = nx * nx
        o_a = o_f + nx
        o_up = o_a + rows * nx
        o_lo = o_up + nbox + rows
        H = qbuf[:o_f].reshape(nx, nx)
        f = qbuf[o_f:o_a]
        A = qbuf[o_a:o_up].reshape(rows, nx)
        upper = qbuf[o_up:o_lo]
        lower = qbuf[o_lo : o_lo + nbox + rows]
        sense = np.zeros(nbox + rows, dtype=np.intc)
        self.qp = QP(
            H,
            f,
            A if rows else None,
            upper[nbox:] if rows else None,
            lower[:nbox] if nbox else None,
            upper[:nbox] if nbox else None,
            stacked=(H, f, A, upper, lower, sense),
        )


class CascadeWorkspace:
    """The kernels' state arrays, kept from one solve to the next and grown on demand.

    The QPs handed to back-ends are views into ``qbuf``: valid until the next level
    is built (a back-end that keeps data copies it, as OSQP and ProxQP do).
    """

    def __init__(self, *, epsilon: float, rcond: float, tolerance: float, native: NativeDaqp | None = None) -> None:
        self.fstate = np.zeros(64)
        self.istate = np.zeros(kern.I_SIZE, dtype=np.int64)
        self.qbuf = np.zeros(256)
        self.tolerance = tolerance
        self.fstate[kern.F_EPSILON], self.fstate[kern.F_RCOND] = epsilon, rcond
        self.fstate[kern.F_TOL], self.fstate[kern.F_MARGIN] = tolerance, MARGIN
        self._layouts: dict[int, _Layout] = {}
        #: DAQP's structs for the kernels that call it (None: the back-end is called from Python)
        self.words = None if native is None else native.words()

    def _grow_state(self, size: int) -> None:
        """Room for ``size`` values, keeping what is there (the held rows come last)."""
        new = np.zeros(max(size, 2 * self.fstate.shape[0]))
        new[: self.fstate.shape[0]] = self.fstate
        self.fstate = new

    def _grow_qp(self, size: int) -> None:
        self.qbuf = np.zeros(max(size, 2 * self.qbuf.shape[0]))
        self._layouts.clear()

    def grown(self, code: int, value: float) -> tuple[Array, Array, Array]:
        """Grow what a kernel's ``GROW_*`` code asks for; the state arrays to call again with."""
        if code == kern.GROW_STATE:
            self._grow_state(int(value))
        elif code == kern.GROW_QP:
            self._grow_qp(int(value))
        else:  # pragma: no cover - callers only pass GROW_* codes
            raise ValueError(f"not a grow code: {code}")
        return self.fstate, self.istate, self.qbuf

    def qp(self, key: int) -> QP:
        """The QP the kernels last built, of dimensions ``key`` (:func:`~hqp.methods.cascade_kernels.layout_key`)."""
        layout = self._layouts.get(key)
        if layout is None:
            mask = (1 << 21) - 1
            layout = self._layouts[key] = _Layout(self.qbuf, key >> 42, (key >> 21) & mask, key & mask)
        return layout.qp


def _name(levels: tuple[Level, ...], k: int) -> str:
    return levels[k].name or f"level {k}"


def _fail(levels: tuple[Level, ...], k: int, backend: Backend, status: str, why: str) -> SolverError:
    name = _name(levels, k)
    return SolverError(
        f"level {k} ({name!r}): back-end {backend.name!r} {why} (status: {status}); no u is returned",
        level=k,
        level_name=name,
        solver=backend.name,
        status=status,
    )


def solve_cascade(
    levels: tuple[Level, ...],
    lb: Array,
    ub: Array,
    G: Array,
    h: Array,
    backend: Backend,
    work: CascadeWorkspace,
    problem: Callable[[], Hierarchy],
) -> CascadeResult:
    """Run the cascade of the module docstring with ``backend``.

    ``lb``/``ub`` have one entry per input (infinite where unbounded), ``G``/``h``
    are the hard rows (zero rows when there are none); the bounds' values are
    checked here, by the first kernel. ``problem()`` builds the fully validated
    hierarchy, asked for only on the rare paths: it raises the precise message for
    bad bounds, and tells infeasible hard constraints from a back-end's failure.
    Raises :class:`InputError`, :class:`InfeasibleError` or :class:`SolverError`.
    Calls the back-end through :meth:`Backend.solve`; see :func:`solve_cascade_daqp`
    for DAQP called from the kernels.
    """
    n_levels = len(levels)
    tolerance = work.tolerance
    u = np.empty(lb.shape[0])
    level = levels[0]
    args = (lb, ub, G, h, n_levels, level.packed, level.m)
    code, value, key = kern.first_step(*args, work.fstate, work.istate, work.qbuf)
    while code == kern.GROW_STATE or code == kern.GROW_QP:  # first calls with a new size only
        work.grown(code, value)
        code, value, key = kern.first_step(*args, work.fstate, work.istate, work.qbuf)
    if code == kern.BAD_BOUNDS:
        problem()  # raises the message naming the bound
        raise InputError(f"bounds: invalid entry at index {int(value)}")  # pragma: no cover - safety net
    solve = 0.0
    iterations = 0
    optimised = [False] * n_levels
    k = 0
    while True:
        res = backend.solve_or_fail(work.qp(key), slot=k)
        solve += res.solve_time
        iterations += res.iterations
        if not res.found:
            if k == 0 and not problem().hard_constraints_feasible():
                raise InfeasibleError(
                    "the hard constraints (bounds and G u <= h) admit no u "
                    f"(back-end {backend.name!r} reported {res.status!r} at level 0)"
                )
            raise _fail(levels, k, backend, res.status, "found no solution")
        optimised[k] = True
        x = res.x
        if k + 1 == n_levels:
            code, value = kern.last_step(x, level.packed, level.m, work.fstate, work.istate, work.qbuf, u)
            done = True  # the last level holds nothing: no GROW_STATE
        else:
            nxt = levels[k + 1]
            code, value, key = kern.next_step(
                x, level.packed, level.m, nxt.packed, nxt.m, work.fstate, work.istate, work.qbuf
            )
            if code <= kern.GROW_STATE:
                code, value, key = _grown(code, value, work, x, level, nxt)
            done = code == kern.EMPTY  # no freedom left: the levels below cannot move u
            if done:
                code, value = kern.finish(work.fstate, work.istate, u)
        _raise_for(code, value, levels, k, backend, tolerance, problem)
        if done:
            return CascadeResult(u, optimised, solve, iterations, work.istate[kern.I_NHELD] > 0)
        k += 1
        level = levels[k]


def solve_cascade_daqp(
    levels: tuple[Level, ...],
    lb: Array,
    ub: Array,
    G: Array,
    h: Array,
    backend: Backend,
    work: CascadeWorkspace,
    problem: Callable[[], Hierarchy],
) -> CascadeResult:
    """:func:`solve_cascade` with DAQP called from the kernels: one compiled call per level.

    Needs a workspace made with ``native`` (:mod:`hqp.backends.daqp_native`). The
    solve time reported is DAQP's own (its setup and solve, as it measures them).
    """
    n_levels = len(levels)
    last = n_levels - 1
    u = np.empty(lb.shape[0])
    fstate, istate, qbuf, words = work.fstate, work.istate, work.qbuf, work.words
    level = levels[0]
    code, value = kern.daqp_first(
        lb, ub, G, h, n_levels, level.packed, level.m, last == 0, fstate, istate, qbuf, words, u
    )
    while code == kern.GROW_STATE or code == kern.GROW_QP:  # a new size: grow, run again
        fstate, istate, qbuf = work.grown(code, value)
        code, value = kern.daqp_first(
            lb, ub, G, h, n_levels, level.packed, level.m, last == 0, fstate, istate, qbuf, words, u
        )
    k = 0
    while code == kern.OK and k < last:
        k += 1
        level = levels[k]
        code, value = kern.daqp_next(level.packed, level.m, k == last, fstate, istate, qbuf, words, u)
        while code == kern.GROW_STATE or code == kern.GROW_QP:
            fstate, istate, qbuf = work.grown(code, value)
            code, value = kern.daqp_next(level.packed, level.m, k == last, fstate, istate, qbuf, words, u)
    if code == kern.OK:  # the common case: every level optimised
        optimised = [True] * n_levels
    else:
        if code == kern.EMPTY:  # no freedom left: the levels below cannot move u
            code, value = kern.finish(fstate, istate, u)
        optimised = [j < k or (j == k and code != kern.SOLVER_FAILED) for j in range(n_levels)]
        _raise_for(code, value, levels, k, backend, work.tolerance, problem)
    return CascadeResult(u, optimised, fstate[kern.F_SOLVE_TIME], int(istate[kern.I_ITER]), istate[kern.I_NHELD] > 0)


def _raise_for(
    code: int,
    value: float,
    levels: tuple[Level, ...],
    k: int,
    backend: Backend,
    tolerance: float,
    problem: Callable[[], Hierarchy],
) -> None:
    """Raise the error a kernel's code stands for at level ``k`` (none for OK and EMPTY)."""
    if code == kern.BAD_BOUNDS:
        problem()  # raises the message naming the bound
        raise InputError(f"bounds: invalid entry at index {int(value)}")  # pragma: no cover - safety net
    if code == kern.SOLVER_FAILED:
        flag = int(value)
        status = backend._STATUS.get(flag, f"exit flag {flag}")
        if k == 0 and not problem().hard_constraints_feasible():
            raise InfeasibleError(
                "the hard constraints (bounds and G u <= h) admit no u "
                f"(back-end {backend.name!r} reported {status!r} at level 0)"
            )
        raise _fail(levels, k, backend, status, "found no solution")
    if code == kern.VIOLATED:
        why = f"returned a point violating its constraints by {value:.3g} (tolerance {tolerance:g})"
        raise _fail(levels, k, backend, "optimal", why)
    if code == kern.NOT_FINITE:
        raise _fail(levels, k, backend, "optimal", f"returned a point with NaN or inf (entry {int(value)})")
    if code == kern.HARD_VIOLATED:
        why = f"left the hard constraints violated by {value:.3g} (tolerance {tolerance:g})"
        raise _fail(levels, k, backend, "hard constraints violated", why)
    if code != kern.OK and code != kern.EMPTY:  # never a u the kernels did not finish
        raise SolverError(
            f"level {k}: internal error (kernel code {code}); no u is returned",
            level=k,
            level_name=_name(levels, k),
            solver=backend.name,
            status=f"code {code}",
        )


def _grown(
    code: int, value: float, work: CascadeWorkspace, x: Array, level: Level, nxt: Level
) -> tuple[int, float, int]:
    """Grow the arrays a kernel found too small and redo its step (rare: first calls only)."""
    key = 0
    while code == kern.GROW_STATE:  # nothing was changed: take x in again
        work.grown(code, value)
        code, value, key = kern.next_step(
            x, level.packed, level.m, nxt.packed, nxt.m, work.fstate, work.istate, work.qbuf
        )
    while code == kern.GROW_QP:  # x was taken in: build the next QP again
        work.grown(code, value)
        code, value, key = kern.rebuild(nxt.packed, nxt.m, work.fstate, work.istate, work.qbuf)
    return code, value, key
