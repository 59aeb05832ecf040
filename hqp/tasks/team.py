r"""Tasks of a team: NSB "with reference to a generic platoon" (the paper, Sect. 3).

A team of :math:`N` robots is controlled through the stack of their control points,
:math:`p = (p_1, \dots, p_N) \in \mathbb{R}^{2N}`, with :math:`\dot p = J_p u` for the
team's input :math:`u \in \mathbb{R}^n` (each robot's own inputs, side by side:
:math:`J_p` is block-diagonal). A :class:`TeamState` carries :math:`p` and
:math:`J_p`. Every team task is :math:`\sigma = f(p)` with
:math:`J_\sigma = \partial f / \partial p` (``m x 2N``); its rows are those of Eq. (5),
:math:`A = J_\sigma J_p`, :math:`b = \dot\sigma_d + \Lambda(\sigma_d - \sigma)`. With
:math:`E_i` the ``2 x 2N`` selector of robot :math:`i` and :math:`S` the robots a
task acts on (``robots``; ``None``: the whole team, :math:`|S| = N_S`):

* :class:`Barycenter` — :math:`\sigma_b = \frac1{N_S}\sum_{i\in S} p_i`,
  :math:`J_b = \frac1{N_S}\sum_{i \in S} E_i`; the team to a goal;
* :class:`Formation` — :math:`\sigma_i = p_i - \sigma_b` for :math:`i \in S`,
  :math:`J_i = E_i - J_b`, to the desired offsets (centred on their mean: a shape
  about the barycenter). Its :math:`2N_S` rows have rank :math:`2N_S - 2`: they
  sum to zero, leaving the barycenter to the levels below;
* :class:`EdgeFormation` — :math:`\sigma_{ij} = p_i - p_j \to d_{ij}` on a graph's
  edges, :math:`J_{ij} = E_i - E_j`: a formation for large teams, each row touching
  two robots;
* :class:`Spread` — :math:`\sigma_v = \frac1{N_S}\sum_{i\in S}\|p_i - \sigma_b\|^2`
  [m²], :math:`J_v = \frac2{N_S}\sum_{i \in S}(p_i - \sigma_b)^T E_i` (the barycenter's
  own variation cancels: :math:`\sum_i (p_i - \sigma_b) = 0`);
* :class:`RobotAvoidance` (NSB) and :class:`RobotClearance` (set-based) — per pair
  closer than ``detection_distance``, :math:`\sigma_{ij} = \|p_i - p_j\|`,
  :math:`J_{ij} = \hat r_{ij}^T (E_i - E_j)`, :math:`\hat r_{ij} = (p_i - p_j)/\sigma_{ij}`,
  kept at ``safe_distance``;
* :class:`EachRobot` — any single-point task (obstacle avoidance, move-to-goal, ...)
  applied to every robot of :math:`S`, its rows stacked.

Per-row activation. The paper's obstacle rule — in only when closer than the
detection distance **and** the level below drives toward it — is a rule per
*row* in a team: each pair, each robot's obstacle. A task whose ``approaching`` is
true reads :math:`v_{\text{below}}`, the motion the rest of the stack would give
without its level (a :class:`hqp.Controller` hands it over, see
:mod:`hqp.tasks.activation`), and keeps a row :math:`a` only while
:math:`a\,v_{\text{below}} < 0`. Without a controller (:func:`hqp.tasks.stack`) all
rows within the detection distance are in.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from ..geometry import PointSet
from .base import _NO_RHS, PointState, Rows, Task, TaskValue, _no_rows, _per_row
from .obstacle import _Obstacle

Array = NDArray[np.float64]


class TeamState(NamedTuple):
    r"""A team at one instant: its control points and how the team's input moves them.

    Its fields:

    - ``positions``: :math:`p_i` [m], shape ``(N, 2)``;
    - ``jacobian``: :math:`J_p` with :math:`\dot p = J_p u` for the stacked
      :math:`p = (p_1, \dots, p_N)`, shape ``(2N, n)``;
    - ``headings``: :math:`\theta_i` [rad], shape ``(N,)`` (zeros when not given);
    - ``heading_jacobian``: :math:`\dot\theta = J_\theta u`, shape ``(N, n)`` or ``None``;
    - ``blocks``: each robot's own block of :math:`J_p`, ``(N, 2, w)``, where the constructor
      made :math:`J_p` block-diagonal from them (:meth:`from_arrays`, :meth:`holonomic`), else
      ``None``: :func:`robot_blocks` then need not scan :math:`J_p` for them (a count over
      4 million entries at 1000 robots, six times a step).
    """

    positions: Array
    jacobian: Array
    headings: Array | None = None
    heading_jacobian: Array | None = None
    blocks: Array | None = None

    @classmethod
    def of(cls, control_points: Sequence[Any], states: Sequence[ArrayLike]) -> TeamState:
        """From each robot's control point and state: the robots' inputs side by side in ``u``."""
        if len(control_points) != len(states):
            raise InputError(f"team: {len(control_points)} control points for {len(states)} states")
        points = [PointState.of(cp, s) for cp, s in zip(control_points, states)]
        return cls.from_points(points)

    @classmethod
    def from_points(cls, points: Sequence[PointState]) -> TeamState:
        """Robots' :class:`PointState` s, each with its own inputs: a block-diagonal :math:`J_p`."""
        sizes = [p.n for p in points]
        headings = [p.heading_jacobian for p in points]
        positions = np.array([p.position for p in points], dtype=np.float64).reshape(len(points), 2)
        angles = np.array([p.heading for p in points], dtype=np.float64)
        if len(points) > 1 and min(sizes) == max(sizes) and all(h is not None for h in headings):
            jacobians = np.array([p.jacobian for p in points], dtype=np.float64)
            return cls.from_arrays(positions, jacobians, angles, np.array(headings, dtype=np.float64))
        n, N = sum(sizes), len(points)
        J, Jt, col = np.zeros((2 * N, n)), np.zeros((N, n)), 0
        for i, (p, size) in enumerate(zip(points, sizes)):
            J[2 * i : 2 * i + 2, col : col + size] = p.jacobian
            if p.heading_jacobian is not None:
                Jt[i, col : col + size] = p.heading_jacobian
            col += size
        return cls(positions, J, angles, Jt)

    @classmethod
    def from_arrays(cls, positions: Array, jacobians: Array, headings: Array, heading_jacobians: Array) -> TeamState:
        """Robots of one kind, from arrays: a block-diagonal :math:`J_p`, every block written at once.

        ``positions`` (N, 2) [m], ``jacobians`` (N, 2, w), ``headings`` (N,) [rad],
        ``heading_jacobians`` (N, w). (A loop over 1000 robots was 10 ms a step.)
        """
        N, _, w = jacobians.shape
        idx = np.arange(N)
        J = np.zeros((2 * N, N * w))
        Jt = np.zeros((N, N * w))
        J.reshape(N, 2, N, w)[idx, :, idx, :] = jacobians
        Jt.reshape(N, N, w)[idx, idx, :] = heading_jacobians.reshape(N, w)
        return cls(positions, J, headings, Jt, J.reshape(N, 2, N, w)[idx, :, idx, :])

    @classmethod
    def holonomic(cls, positions: ArrayLike) -> TeamState:
        """Points whose inputs are their velocities: :math:`J_p = I_{2N}`."""
        p = np.asarray(positions, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2:
            raise InputError(f"team: positions must have shape (N, 2), got {p.shape}")
        N = p.shape[0]
        return cls(p, np.eye(2 * N), blocks=np.broadcast_to(np.eye(2), (N, 2, 2)).copy())

    @property
    def n(self) -> int:
        return self.jacobian.shape[1]

    @property
    def size(self) -> int:
        """:math:`N`, the number of robots."""
        return self.positions.shape[0]

    def robot(self, i: int) -> PointState:
        """Robot ``i`` as a point of its own: its rows of :math:`J_p` act on the whole team's ``u``."""
        heading = 0.0 if self.headings is None else float(self.headings[i])
        hj = None if self.heading_jacobian is None else self.heading_jacobian[i]
        return PointState(self.positions[i], self.jacobian[2 * i : 2 * i + 2], heading, hj)


@dataclass
class TeamTask(Task[TeamState]):
    """A task on the team's stacked control points (module docstring); ``robots``: the subset, ``None`` all."""

    robots: Sequence[int] | None = field(default=None, kw_only=True)

    def members(self, team: TeamState) -> Array:
        """The indices of the robots this task acts on (checked against the team)."""
        if self.robots is None:
            return np.arange(team.size)
        idx = np.asarray(self.robots, dtype=np.int64).reshape(-1)
        if idx.size == 0 or idx.min() < 0 or idx.max() >= team.size or np.unique(idx).size != idx.size:
            raise InputError(
                f"task {self.label!r}: robots must be distinct indices in 0..{team.size - 1}, got {list(self.robots)}"
            )
        return idx

    def rows(self, team: TeamState) -> Rows:
        r""":math:`A = J_\sigma J_p`, :math:`b = \dot\sigma_d + \Lambda(\sigma_d - \sigma)` (Eq. 5)."""
        sigma, J, err, dot = self.evaluate(team).arrays(columns=2 * team.size)
        A = through_points(J, team)
        b = dot + _per_row(self.gain, sigma.shape[0], "gain", self.label) * err
        return Rows(A, b, _no_rows(team.n), _NO_RHS)

    def signal(self, team: TeamState) -> tuple[float, Array]:
        sigma, J, _, _ = self.evaluate(team).arrays(columns=2 * team.size)
        if sigma.shape[0] != 1:
            raise InputError(
                f"task {self.label!r}: an activation needs a scalar task variable, it has {sigma.shape[0]}"
            )
        return float(sigma[0]), through_points(J[:1], team)[0]


def pattern(shape: str, size: int, spacing: float, center: ArrayLike = (0.0, 0.0)) -> Array:
    r"""``size`` points [m] in a ``shape``, centred on ``center``, shape ``(size, 2)``.

    * ``polygon`` — a regular polygon of side ``spacing``, a side at the bottom:
      vertex :math:`k` at angle :math:`-\pi/2 - \pi/N + 2\pi k/N` on the circle of radius
      :math:`s / (2\sin(\pi/N))` (4 points: a square, counter-clockwise from bottom left);
    * ``line`` — abreast along :math:`y`, ``spacing`` apart, bottom first;
    * ``grid`` — rows of :math:`\lceil\sqrt N\rceil` points ``spacing`` apart, filled
      from the bottom left, the whole grid centred (a last row that is not full too).
    """
    N = int(size)
    if N < 1 or not spacing > 0:
        raise InputError(f"pattern: needs size >= 1 and spacing > 0, got {size} and {spacing}")
    if shape == "polygon":
        if N < 3:
            raise InputError(f"pattern: a polygon needs at least 3 points, got {N}")
        angle = -np.pi / 2 - np.pi / N + 2 * np.pi * np.arange(N) / N
        p = spacing / (2 * np.sin(np.pi / N)) * np.column_stack((np.cos(angle), np.sin(angle)))
    elif shape == "line":
        p = np.column_stack((np.zeros(N), spacing * (np.arange(N) - (N - 1) / 2)))
    elif shape == "grid":
        cols = int(np.ceil(np.sqrt(N)))
        k = np.arange(N)
        p = spacing * np.column_stack((k % cols, k // cols)).astype(np.float64)
        p -= p.mean(axis=0)
    else:
        raise InputError(f"pattern: shape must be polygon, line or grid, got {shape!r}")
    return p + np.asarray(center, dtype=np.float64)


def _no_activation(task: Task) -> None:
    """A task with per-row rules decides its rows itself: an ``activation`` on it would be ignored."""
    if task.activation is not None:
        raise InputError(
            f"task {task.label!r}: its rows are kept one by one (within, approaching); it takes no activation"
        )


def _selector_rows(members: Array, N: int, weight: float = 1.0) -> Array:
    r""":math:`w \sum_{i \in S} E_i`, shape ``(2, 2N)``."""
    J = np.zeros((2, 2 * N))
    members = np.asarray(members, dtype=np.intp)
    J[0, 2 * members] = J[1, 2 * members + 1] = weight
    return J


@dataclass
class Barycenter(TeamTask):
    """The barycenter of the robots to ``goal`` [m] (moving at ``goal_velocity`` [m/s])."""

    goal: ArrayLike = (0.0, 0.0)
    goal_velocity: ArrayLike | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        self.goal = np.asarray(self.goal, dtype=np.float64)

    def evaluate(self, team: TeamState) -> TaskValue:
        S = self.members(team)
        return TaskValue(
            sigma=team.positions[S].mean(axis=0),
            jacobian=_selector_rows(S, team.size, 1.0 / S.size),
            sigma_d=self.goal,
            sigma_d_dot=self.goal_velocity,
        )


@dataclass
class Formation(TeamTask):
    """Each robot at its ``offsets`` row [m] from the barycenter (offsets centred on their mean)."""

    offsets: ArrayLike = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        d = np.asarray(self.offsets, dtype=np.float64)
        if d.ndim != 2 or d.shape[1] != 2 or d.shape[0] < 2:
            raise InputError(f"task {self.label!r}: offsets must have shape (N, 2) with N >= 2, got {d.shape}")
        self.offsets = d - d.mean(axis=0)  # a shape about the barycenter: its own mean is zero

    def evaluate(self, team: TeamState) -> TaskValue:
        S = self.members(team)
        d = np.asarray(self.offsets)
        if d.shape[0] != S.size:
            raise InputError(f"task {self.label!r}: {d.shape[0]} offsets for {S.size} robots")
        N = team.size
        Jb = _selector_rows(S, N, 1.0 / S.size)
        J = np.zeros((2 * S.size, 2 * N))
        for k, i in enumerate(S):
            J[2 * k : 2 * k + 2] = -Jb
            J[2 * k, 2 * i] += 1.0
            J[2 * k + 1, 2 * i + 1] += 1.0
        sigma = (team.positions[S] - team.positions[S].mean(axis=0)).reshape(-1)
        return TaskValue(sigma=sigma, jacobian=J, sigma_d=d.reshape(-1))

    def fulfilled(self, team: TeamState, tolerance: float) -> bool:
        """Every robot within ``tolerance`` [m] of its place (else formation would subsume for good)."""
        value = self.evaluate(team)
        error = (np.asarray(value.sigma) - np.asarray(value.sigma_d)).reshape(-1, 2)
        return bool(np.all(np.linalg.norm(error, axis=1) <= tolerance))


@dataclass
class EdgeFormation(TeamTask):
    r"""On each edge ``(i, j, (dx, dy))``: :math:`p_i - p_j \to (dx, dy)` [m]."""

    edges: Sequence[tuple[int, int, ArrayLike]] = ()

    def evaluate(self, team: TeamState) -> TaskValue:
        N = team.size
        if not self.edges:
            raise InputError(f"task {self.label!r}: no edges")
        J = np.zeros((2 * len(self.edges), 2 * N))
        sigma = np.empty(2 * len(self.edges))
        target = np.empty(2 * len(self.edges))
        for k, (i, j, d) in enumerate(self.edges):
            if not (0 <= i < N and 0 <= j < N) or i == j:
                raise InputError(f"task {self.label!r}: edge {k} ({i}, {j}) needs two robots in 0..{N - 1}")
            J[2 * k, 2 * i] = J[2 * k + 1, 2 * i + 1] = 1.0
            J[2 * k, 2 * j] = J[2 * k + 1, 2 * j + 1] = -1.0
            sigma[2 * k : 2 * k + 2] = team.positions[i] - team.positions[j]
            target[2 * k : 2 * k + 2] = np.asarray(d, dtype=np.float64)
        return TaskValue(sigma=sigma, jacobian=J, sigma_d=target)


@dataclass
class Spread(TeamTask):
    """The robots' mean squared distance from their barycenter to ``variance`` [m²] (a compact team)."""

    variance: float = 0.0

    non_negative_fields = ("variance",)

    def evaluate(self, team: TeamState) -> TaskValue:
        S = self.members(team)
        r = team.positions[S] - team.positions[S].mean(axis=0)
        J = np.zeros((1, 2 * team.size))
        J[0].reshape(-1, 2)[S] = 2.0 * r / S.size  # robot i's two columns: (p_i - sigma_b) 2 / N_S
        return TaskValue(sigma=[float(np.sum(r * r)) / S.size], jacobian=J, sigma_d=[self.variance])


#: from this many robots, the close pairs are found by a k-d tree (below, all pairs are cheaper)
TREE_FROM = 64


def prepare_pair_search(tasks: Sequence[Task], n: int) -> None:
    """Import now the k-d tree (scipy.spatial, 170 ms) ``tasks``' pair tasks search with from :data:`TREE_FROM` robots.

    For a controller of ``n`` inputs, at its construction: the first step then pays no
    import. ``n >= TREE_FROM`` is the test (a robot has at least one input): a team of
    fewer robots imports it too early, never too late.
    """
    if n >= TREE_FROM and any(isinstance(task, _PairTask) for task in tasks):
        import scipy.spatial  # noqa: F401


@functools.lru_cache(maxsize=8)
def _all_pairs(N: int) -> tuple[Array, Array]:
    """``np.triu_indices(N, 1)``, read-only, made once per team size (65 µs a call, every pair task every step)."""
    a, b = np.triu_indices(N, k=1)
    a.setflags(write=False)
    b.setflags(write=False)
    return a, b


def _candidate_pairs(p: Array, reach: float) -> tuple[Array, Array]:
    """Index arrays ``(a, b)``, ``a < b``, in row-major order: every pair of ``p`` within ``reach`` [m], and maybe more.

    A k-d tree (scipy's cKDTree) from :data:`TREE_FROM` points, all pairs below it.
    """
    N = p.shape[0]
    if N < TREE_FROM or not np.isfinite(p).all():  # NaN: all pairs, so that the rows carry it to the level's check
        return _all_pairs(N)
    from scipy.spatial import cKDTree  # here, not at import: a run without a team never loads scipy.spatial

    pairs = cKDTree(p).query_pairs(reach * (1 + 1e-9) + 1e-12, output_type="ndarray")  # a hair wider: round-off
    if not pairs.shape[0]:
        return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    return pairs[:, 0], pairs[:, 1]


def _pair_rows(team: TeamState, pairs: list[tuple[int, int]], directions: Array) -> Array:
    r"""Each pair's :math:`d_{ij}^T (E_i - E_j) J_p` for its direction :math:`d_{ij}` (k x 2): its rate under ``u``."""
    if not pairs:
        return np.empty((0, team.n))
    a, b = np.array(pairs, dtype=np.intp).T
    J = team.jacobian.reshape(team.size, 2, team.n)  # robot i's two rows of J_p: J[i]
    d = np.asarray(directions, dtype=np.float64)
    rows = np.empty((len(pairs), team.n))
    # one (1 x 2) @ (2 x n) product per pair, stacked: numpy's matmul, as the pair-by-pair loop did; PAIR_CHUNK
    # pairs at a time, so that J_i - J_j stays in cache (1000 robots: 54 ms for 3700 pairs, 819 ms at once)
    for s in range(0, len(pairs), PAIR_CHUNK):
        e = s + PAIR_CHUNK
        rows[s:e] = np.matmul(d[s:e, None, :], J[a[s:e]] - J[b[s:e]])[:, 0, :]
    return rows


#: pairs whose rows :func:`_pair_rows` makes in one product
PAIR_CHUNK = 64

#: from this many inputs a team's pair clearance rows are made sparse (the sparse cascade's
#: size, ``hqp.solver.SPARSE_FROM``): each touches two robots' inputs of thousands
SPARSE_PAIRS_FROM = 100


def robot_blocks(team: TeamState) -> Array | None:
    r"""Each robot's own block of :math:`J_p`, ``(N, 2, w)``, when :math:`J_p` is block-diagonal with equal blocks.

    Robot :math:`i`'s points then move with its own :math:`w` inputs only, columns
    :math:`i w \dots (i+1) w - 1` (a team made by :meth:`TeamState.from_points` of one
    robot kind, or :meth:`TeamState.holonomic`). ``None`` otherwise.
    """
    if team.blocks is not None and team.size:  # made block-diagonal from them: nothing to scan
        return team.blocks
    N, n = team.size, team.n
    if not N or n % N:
        return None
    w = n // N
    J = team.jacobian.reshape(N, 2, N, w)
    idx = np.arange(N)
    blocks = J[idx, :, idx, :]  # (N, 2, w)
    if np.count_nonzero(blocks) != np.count_nonzero(team.jacobian):
        return None  # a robot's point moves with another's inputs (a count over J: ~2 ms at 1000 robots)
    return blocks


def through_points(J: Array, team: TeamState) -> Array:
    r""":math:`J J_p`, a task's Jacobian on the points ``(m, 2N)`` times the points' on the inputs.

    On a team of :data:`SPARSE_PAIRS_FROM` inputs or more whose robots move with their own
    inputs (:func:`robot_blocks`) by the blocks, robot by robot: :math:`(J J_p)_i = J_{:,i} J_i`,
    one stacked product, the same numbers to rounding (the whole product adds only zeros
    more; a formation of 1000 robots: 120 ms instead of 720 ms; a barycenter's two rows
    0.3 ms instead of 6.7 ms).
    """
    if team.n >= SPARSE_PAIRS_FROM:
        blocks = robot_blocks(team)
        if blocks is not None:
            m, (N, _, w) = J.shape[0], blocks.shape
            return np.matmul(J.reshape(m, N, 2).transpose(1, 0, 2), blocks).transpose(1, 0, 2).reshape(m, N * w)
    return J @ team.jacobian


def _sparse_pair_rows(team: TeamState, a: Array, b: Array, directions: Array) -> Any | None:
    r""":func:`_pair_rows` of the pairs ``(a[k], b[k])``, CSR: :math:`d^T J_a` and :math:`-d^T J_b` on their inputs.

    ``None`` when :math:`J_p` is not block-diagonal (:func:`robot_blocks`). The entries are
    the dense rows' nonzeros (elementwise products and a sum: no BLAS kernel of another shape).
    """
    from scipy import sparse

    blocks = robot_blocks(team)
    if blocks is None:
        return None
    w = blocks.shape[2]
    k = a.shape[0]
    d = np.asarray(directions, dtype=np.float64).reshape(k, 2)
    ra = d[:, 0, None] * blocks[a, 0] + d[:, 1, None] * blocks[a, 1]  # (k, w): d^T J_a
    rb = -(d[:, 0, None] * blocks[b, 0] + d[:, 1, None] * blocks[b, 1])
    first = a < b  # each row's columns in increasing order: the lower robot's block first
    lo, hi = np.where(first, a, b), np.where(first, b, a)
    data = np.where(first[:, None], np.hstack((ra, rb)), np.hstack((rb, ra)))
    span = np.arange(w)
    cols = np.hstack((lo[:, None] * w + span, hi[:, None] * w + span))
    indptr = np.arange(0, 2 * w * k + 1, 2 * w)
    rows = sparse.csr_matrix((data.ravel(), cols.ravel(), indptr), shape=(k, team.n))
    rows.eliminate_zeros()  # where a robot's point does not move with an input
    return rows


def closing(rows: Array, motions: Array) -> Array:
    """Which of ``rows`` (rates ``row @ v``) a motion makes negative: one motion ``(n,)``, or any of ``(m, n)``.

    For a single row ``(n,)``, a bool.
    """
    rate = rows @ np.asarray(motions).T
    if np.ndim(motions) == 1:
        return rate < 0.0
    return (rate < 0.0).any(axis=-1)


@dataclass
class _PairTask(TeamTask):
    r"""The pairs of :math:`S` closer than ``detection_distance``, with the per-row rule of the module docstring.

    With ``radii`` (per robot [m]) a pair's distance is that of its bodies,
    :math:`\sigma_{ij} = \|p_i - p_j\| - r_i - r_j`: one safe and one detection
    distance then fit robots of every size (without, a team of mixed sizes takes the
    largest pair's distance for every pair, and small robots are kept apart as if large).
    With ``beyond`` [m] only the pairs at :math:`\sigma_{ij} \ge` ``beyond`` are this
    task's: the closer ones are another's, at a higher priority (the closest first).
    """

    #: rows read the level below (a Controller passes v_below to rows_below)
    reads_below: ClassVar[bool] = True
    #: its rows may be a CSR matrix on a large team (:meth:`pairs`): the set-based task's, which only the
    #: sparse cascade reads at that size (the NSB ones enter Eq. (6)'s dense pseudo-inverses)
    sparse_rows: ClassVar[bool] = False

    safe_distance: float = 0.06
    detection_distance: float = 0.10
    approaching: bool = True
    radii: ArrayLike | None = None
    beyond: float = -math.inf

    positive_fields = ("safe_distance", "detection_distance")

    def __post_init__(self) -> None:
        super().__post_init__()
        _no_activation(self)
        if not 0 < self.safe_distance <= self.detection_distance:
            raise InputError(
                f"task {self.label!r}: needs 0 < safe_distance <= detection_distance, got "
                f"{self.safe_distance} and {self.detection_distance}"
            )
        if self.radii is not None:
            r = np.asarray(self.radii, dtype=np.float64).reshape(-1)
            if not (np.isfinite(r).all() and (r >= 0).all()):
                raise InputError(f"task {self.label!r}: radii must be finite numbers >= 0 [m], got {r.tolist()}")
            self.radii = r

    def _close_arrays(self, team: TeamState) -> tuple[Array, Array, Array, Array]:
        r"""``(i, j, distances, directions)``: the close pairs' robots, :math:`\sigma_{ij}`, :math:`\hat r_{ij}`."""
        S = self.members(team)
        p = team.positions[S]
        a, b = _candidate_pairs(p, self.detection_distance + (0.0 if self.radii is None else 2 * self.radii[S].max()))
        diff = p[a] - p[b]
        centres = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        gap = centres if self.radii is None else centres - self.radii[S][a] - self.radii[S][b]
        keep = (gap < self.detection_distance) & (gap >= self.beyond)
        a, b, diff, centres, sig = a[keep], b[keep], diff[keep], centres[keep], gap[keep]
        rhat = diff / np.maximum(centres, 1e-300)[:, None]
        rhat[centres <= 1e-12] = (1.0, 0.0)  # coincident: push along x
        return S[a], S[b], sig, rhat

    def _close(self, team: TeamState) -> tuple[list[tuple[int, int]], Array, Array]:
        r"""``(pairs, distances, directions)``: the close pairs, :math:`\sigma_{ij}`, :math:`\hat r_{ij}` (k x 2)."""
        i, j, sig, rhat = self._close_arrays(team)
        return list(zip(i.tolist(), j.tolist())), sig, rhat

    def pairs(self, team: TeamState) -> tuple[list[tuple[int, int]], Array, Array]:
        r"""``(pairs, distances, rows)``: the close pairs, :math:`\sigma_{ij}`, :math:`\hat r_{ij}^T (E_i-E_j) J_p`.

        The rows are a CSR matrix for a task that takes them so (``sparse_rows``) on a team of
        :data:`SPARSE_PAIRS_FROM` inputs or more whose robots move with their own inputs.
        """
        i, j, sig, rows = self._rows_and_distances(team)
        return list(zip(i.tolist(), j.tolist())), sig, rows

    def _rows_and_distances(self, team: TeamState) -> tuple[Array, Array, Array, Any]:
        """:meth:`pairs` with the pairs as index arrays (no list of a large team's thousands of tuples)."""
        i, j, sig, rhat = self._close_arrays(team)
        if self.sparse_rows and team.n >= SPARSE_PAIRS_FROM:
            rows = _sparse_pair_rows(team, i, j, rhat)
            if rows is not None:
                return i, j, sig, rows
        return i, j, sig, _pair_rows(team, list(zip(i.tolist(), j.tolist())), rhat)

    def evaluate(self, team: TeamState) -> TaskValue:
        pairs, sig, rhat = self._close(team)
        J = np.zeros((len(pairs), 2 * team.size))
        for k, (i, j) in enumerate(pairs):
            J[k, 2 * i : 2 * i + 2], J[k, 2 * j : 2 * j + 2] = rhat[k], -rhat[k]
        return TaskValue(sigma=sig, jacobian=J, sigma_d=np.full(len(pairs), self.safe_distance))

    def rows(self, team: TeamState) -> Rows:
        return self.rows_below(team, None)

    def rows_below(self, team: TeamState, below: Array | None) -> Rows:
        """The rows in: every close pair, or (``approaching`` and ``below`` given) those it brings closer.

        ``below``: the motion below, ``(n,)``, or several, ``(m, n)``: a pair is in when any closes it.
        """
        _, _, sig, rows = self._rows_and_distances(team)
        if self.approaching and below is not None and rows.shape[0]:
            keep = closing(rows, below)
            sig, rows = sig[keep], rows[keep]
        return self._rows_of(team, sig, rows)

    def _rows_of(self, team: TeamState, sig: Array, rows: Array) -> Rows:
        raise NotImplementedError


@dataclass
class RobotAvoidance(_PairTask):
    r"""NSB inter-robot avoidance, per close pair: :math:`\hat r_{ij}^T(\dot p_i - \dot p_j) = \lambda(d-\sigma_{ij})`.

    (:math:`d` = ``safe_distance`` [m], :math:`\lambda` = ``gain`` [1/s].)
    """

    def _rows_of(self, team: TeamState, sig: Array, rows: Array) -> Rows:
        lam = _per_row(self.gain, sig.shape[0], "gain", self.label)
        return Rows(rows, lam * (self.safe_distance - sig), _no_rows(team.n), _NO_RHS)

    def fulfilled(self, team: TeamState, tolerance: float) -> bool:
        """Every close pair outside the safe distance less ``tolerance`` [m]."""
        _, _, distances, _ = self._close_arrays(team)
        return bool(np.all(distances >= self.safe_distance - tolerance))


@dataclass
class RobotPassing(_PairTask):
    r"""Close pairs pass each other on the right: :math:`\hat t_{ij}^T(\dot p_i - \dot p_j) = s`.

    :math:`\hat t_{ij}` is :math:`\hat r_{ij}` turned by +90° (:math:`\hat r_{ij}` points
    from :math:`j` to :math:`i`), so each robot of the pair veers to its own right, as
    seen going toward the other, at a relative speed ``speed`` :math:`s` [m/s] — the
    rule of the road. Under a pair-avoidance level and over the goals, it breaks the symmetric
    jams a pure projection cannot (robots of a circle swap meet head-on at the centre,
    every avoidance row cancels every goal, and all stop): the pairs circulate like a
    roundabout. Its rows are in for the pairs the motion below brings closer (the
    goals'), as the avoidance rows are, and only head-on: their relative motion below
    within ``head_on`` (the tangent of its angle) of straight at each other. Pairs that
    already pass (a dense crowd's neighbours, side by side) are left to the rows above,
    where a rule for every close pair turned a 100-robot swap into gridlock.
    """

    speed: float = 0.3
    head_on: float = 1.0

    def _rows_of(self, team: TeamState, sig: Array, rows: Array) -> Rows:
        return Rows(rows, np.full(sig.shape[0], float(self.speed)), _no_rows(team.n), _NO_RHS)

    def rows_below(self, team: TeamState, below: Array | None) -> Rows:
        r"""The :math:`\hat t` rows of the pairs the motion below brings head-on (judged on :math:`\hat r`)."""
        pairs, sig, rhat = self._close(team)
        tangent = _pair_rows(team, pairs, np.column_stack([-rhat[:, 1], rhat[:, 0]]))  # r turned by +90 deg
        if self.approaching and below is not None and tangent.shape[0]:
            motions = np.atleast_2d(below)
            radial = _pair_rows(team, pairs, rhat) @ motions.T  # (pairs, motions): < 0 closes
            across = np.abs(tangent @ motions.T)
            keep = ((radial < 0.0) & (across <= self.head_on * -radial)).any(axis=1)
            sig, tangent = sig[keep], tangent[keep]
        return self._rows_of(team, sig, tangent)


@dataclass
class RobotClearance(_PairTask):
    r"""Set-based inter-robot avoidance, per close pair: :math:`\sigma_{ij} \ge d`.

    Its rows: :math:`-a_{ij} u \le \lambda(\sigma_{ij} - d)`, with :math:`a_{ij}` the pair's row.
    """

    approaching: bool = False  # an inequality row does nothing until it binds: keep every close pair
    sparse_rows: ClassVar[bool] = True

    def _rows_of(self, team: TeamState, sig: Array, rows: Array) -> Rows:
        lam = _per_row(self.gain, sig.shape[0], "gain", self.label)
        return Rows(_no_rows(team.n), _NO_RHS, -rows, lam * (sig - self.safe_distance))


@dataclass
class EachRobot(TeamTask):
    """``task`` (a single-point task) on every robot of ``robots``: its rows, one robot after the other.

    Each robot's rows are in only while that robot's σ (the task's
    :meth:`~hqp.tasks.Task.signal`) is below ``within`` and, with ``approaching``, the
    level below drives it lower: the paper's obstacle rule, per robot. Both default
    to the task's own :class:`~hqp.tasks.Activation` (``ObstacleAvoidance``: its
    detection distance, approaching); the hysteresis (``release``) is not applied.
    """

    reads_below: ClassVar[bool] = True

    task: Task | None = None
    within: float | None = None
    approaching: bool | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        _no_activation(self)
        if not isinstance(self.task, Task) or isinstance(self.task, TeamTask):
            raise InputError(f"EachRobot: task must be a single-point hqp.tasks.Task, got {type(self.task).__name__}")
        act = self.task.activation  # by default the task's own rule, applied per robot
        if self.within is None and act is not None:
            self.within = act.within
        if self.approaching is None:
            self.approaching = act.approaching if act is not None else False
        if self.approaching and self.within is None:
            raise InputError("EachRobot: approaching needs within (the distance the rule starts at)")

    @property
    def label(self) -> str:
        return self.name or f"{self.task.label} (each robot)"

    def evaluate(self, team: TeamState) -> TaskValue:
        raise InputError(f"task {self.label!r}: its rows are its robots' (use rows())")

    def rows(self, team: TeamState) -> Rows:
        return self.rows_below(team, None)

    def fulfilled(self, team: TeamState, tolerance: float) -> bool:
        """The task fulfilled for every robot it is given to."""
        return all(self.task.fulfilled(team.robot(int(i)), tolerance) for i in self.members(team))

    def _within_reach(self, team: TeamState) -> Array:
        """The members the distance rule may keep: for an obstacle, those its geometry finds near, all at once.

        A wide net (a nanometre over ``within``): each robot is then judged exactly, one by one.
        """
        members = self.members(team)
        if self.within is None or not isinstance(self.task, _Obstacle) or members.shape[0] < 8:
            return members
        sigma = self.task.geometry.distances(team.positions[members])
        # ~(>=): a robot whose distance is NaN stays in, to be judged (and its NaN named) one by one
        return members[~(sigma >= self.within + 1e-9 * (1.0 + abs(self.within)))]

    def rows_below(self, team: TeamState, below: Array | None) -> Rows:
        """Each robot's rows of ``task`` (those the rule keeps), stacked."""
        parts = []
        for i in self._within_reach(team):
            point = team.robot(int(i))
            if self.within is not None:
                if self.task.signal_value(point) >= self.within:  # out of reach: no rate needed
                    continue
                if self.approaching and below is not None:
                    rate = self.task.signal(point)[1] @ np.asarray(below).T + self.task.drift(point)
                    if not (np.asarray(rate) < 0.0).any():  # neither the motion below nor the world closes it
                        continue
            parts.append(self.task.rows(point))
        if not parts:
            no = _no_rows(team.n)
            return Rows(no, _NO_RHS, no, _NO_RHS)
        A, b, G, h = (np.concatenate(column) for column in zip(*parts))
        return Rows(A, b, G, h)


@dataclass
class PointsClearance(TeamTask):
    r"""Set-based clearance of each robot from points it senses (a LiDAR's returns): :math:`\|p_i - q\| \ge d_i`.

    ``points[i]`` are robot ``i``'s points [m], ``(k, 2)``, in the world frame (replace
    them every step); each point closer than ``within`` [m] gives robot ``i`` the row
    :math:`-\hat r^T E_i J_p u \le \lambda(\|p_i - q\| - d_i)`, as
    :class:`~hqp.tasks.ObstacleClearance` for a point obstacle at :math:`q`.
    ``safe_distances[i]`` is :math:`d_i` [m]. :meth:`nearest_per_cluster` keeps one
    point per cluster of a scan (the nearest): the rows of one surface, not of every beam.
    """

    points: list = field(default_factory=list)
    safe_distances: ArrayLike = ()
    within: float = 0.5

    positive_fields = ("within",)

    def __post_init__(self) -> None:
        super().__post_init__()
        _no_activation(self)

    def rows(self, team: TeamState) -> Rows:
        G, h = self._near_rows(team)
        no = _no_rows(team.n)
        return Rows(no, _NO_RHS, G, h) if G.shape[0] else Rows(no, _NO_RHS, no, _NO_RHS)

    def _near_rows(self, team: TeamState) -> tuple[Array, Array]:
        r"""Every near point's row :math:`-\hat r^T E_i J_p` and its bound :math:`\lambda(\sigma - d_i)`."""
        d_safe = np.broadcast_to(np.asarray(self.safe_distances, dtype=np.float64), (team.size,))
        rows, rhs = [], []
        lam = float(_per_row(self.gain, 1, "gain", self.label)[0])
        for i in range(min(team.size, len(self.points))):
            dist, unit = PointSet(self.points[i]).signed_distances(team.positions[i])
            near = dist < self.within
            if not near.any():
                continue
            rows.append(-unit[near] @ team.jacobian[2 * i : 2 * i + 2])
            rhs.append(lam * (dist[near] - d_safe[i]))
        if not rows:
            return _no_rows(team.n), _NO_RHS
        return np.vstack(rows), np.concatenate(rhs)

    def evaluate(self, team: TeamState) -> TaskValue:
        raise InputError(f"task {self.label!r}: its rows are per sensed point (use rows())")

    @staticmethod
    def nearest_per_cluster(points: ArrayLike, origin: ArrayLike, gap: float = 0.1) -> Array:
        """Of scan-ordered ``points`` (k, 2) [m], the nearest to ``origin`` per run of neighbours (``PointSet``)."""
        return PointSet(points).nearest_per_cluster(origin, gap).points


@dataclass
class PointsAvoidance(PointsClearance):
    r"""The NSB form of :class:`PointsClearance`: per near point :math:`\hat r^T E_i J_p u = \lambda(d_i - \sigma)`.

    A point's row is in only while the motion below brings the robot closer to it
    (the paper's rule, per point, as :class:`RobotAvoidance` per pair).
    """

    reads_below: ClassVar[bool] = True

    def rows(self, team: TeamState) -> Rows:
        return self.rows_below(team, None)

    def rows_below(self, team: TeamState, below: Array | None) -> Rows:
        G, h = self._near_rows(team)  # G = -(r^T E_i J_p), h = lambda (sigma - d)
        if below is not None and G.shape[0]:
            keep = closing(-G, below)  # G = -rate
            G, h = G[keep], h[keep]
        no = _no_rows(team.n)
        return Rows(-G, -h, no, _NO_RHS) if G.shape[0] else Rows(no, _NO_RHS, no, _NO_RHS)
