r"""Every robot's own hierarchy at once: the robots' hierarchies side by side, one block-diagonal hierarchy.

Robot :math:`i`'s hierarchy (:mod:`hqp.sim.decentralised`) has rows in its own inputs
:math:`u_i` only. Put side by side, level by level, they are one hierarchy over
:math:`u = (u_1, \dots, u_N)` whose every row touches one robot: its level costs are
sums of the robots' costs and its constraints are the robots' own, so its lexicographic
optimum is each robot's optimum, side by side. The sparse cascade
(:mod:`hqp.methods.sparse_cascade`) solves it with one sparse QP per level for the whole
team instead of :math:`N` small cascades in Python.

The rows are built for all robots at once (numpy over robots, a k-d tree for the pairs),
for the tasks of a flock: a circle's clearance (:class:`~hqp.tasks.Clearance` of a
:class:`~hqp.geometry.Circle`, a mission's ``obstacle_clearance`` of a point obstacle:
:math:`-\hat n^T J_i u_i \le \lambda(\sigma - d)` while :math:`\sigma` is within its
activation's distance), the halves of the pair clearance rows
(:class:`~hqp.tasks.shares.NeighbourClearance`) and the tracking rows
(:class:`~hqp.tasks.shares.TrackVelocity`): the same rows each robot's tasks give
(``tests/test_decentralised.py`` compares the two ways step by step). A state with any other task is solved
robot by robot (:func:`batch_refusal` says why).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from ..errors import InputError
from ..geometry import Circle
from ..level import Level
from ..problem import Hierarchy, check_bounds
from ..solution import Solution, Status
from ..solver import HierarchySolver
from ..tasks import Clearance, ObstacleClearance, Task
from ..tasks.obstacle import _scalar_gain
from ..tasks.shares import NeighbourClearance, TrackVelocity

Array = NDArray[np.float64]

#: from this many robots a team's hierarchies are solved at once when they can be: the flock's median step
#: robot by robot / at once was 1.3 / 2.3 ms at 4 robots, 2.7 / 2.7 at 10, 3.7 / 2.0 at 20 (2026-12-17)
BATCH_FROM = 16

Tasks = list[list[tuple[str, list[Task | None]]]]


def _first(tasks: list[Task | None]) -> Task | None:
    return next((t for t in tasks if t is not None), None)


def batch_refusal(levels: Tasks, method: str) -> str:
    """Why the robots' hierarchies of a state cannot be solved at once (``""``: they can)."""
    if method != "hqp":
        return f"method {method} (the batch is method hqp's sparse cascade)"
    for level in levels:
        for name, tasks in level:
            task = _first(tasks)  # every robot's object is a copy of one task
            if isinstance(task, Clearance) and type(task) in (Clearance, ObstacleClearance):
                act = task.activation
                if not isinstance(task.geometry, Circle):
                    return f"task {name!r}: its obstacle is a {type(task.geometry).__name__}, not a circle"
                if task.geometry.velocity is not None:
                    return f"task {name!r}: its obstacle moves"
                if act is not None and (act.approaching or act.release is not None):
                    return f"task {name!r}: its activation reads the motion below or has a release distance"
            elif task is not None and not isinstance(task, (NeighbourClearance, TrackVelocity)):
                return f"task {name!r} is a {type(task).__name__}, which the batch does not build"
    return ""


class _Rows:
    """One level's rows for the whole team, gathered per robot: each a row vector of that robot's inputs."""

    def __init__(self, n_i: int) -> None:
        self.n_i = n_i
        self.robots: list[Array] = []
        self.vectors: list[Array] = []
        self.rhs: list[Array] = []

    def add(self, robots: Array, vectors: Array, rhs: Array) -> None:
        if robots.shape[0]:
            self.robots.append(robots)
            self.vectors.append(vectors)
            self.rhs.append(rhs)

    def matrix(self, n: int, name: str, empty: sparse.csr_matrix) -> tuple[sparse.csr_matrix, Array]:
        """The rows as a CSR matrix over the team's ``n`` inputs, and their right-hand side (checked finite).

        ``empty``: the ``(0, n)`` matrix, made once (scipy's constructor is some 40 us).
        """
        if not self.robots:
            return empty, np.zeros(0)
        robots, vectors = np.concatenate(self.robots), np.concatenate(self.vectors)
        if not (np.isfinite(vectors).all() and all(np.isfinite(r).all() for r in self.rhs)):
            raise InputError(f"level {name!r}: its rows contain NaN or inf (a robot's state or a task's numbers)")
        k = robots.shape[0]
        cols = robots[:, None] * self.n_i + np.arange(self.n_i)[None, :]
        indptr = np.arange(0, k * self.n_i + 1, self.n_i)
        return sparse.csr_matrix((vectors.ravel(), cols.ravel(), indptr), shape=(k, n)), np.concatenate(self.rhs)


class Batch:
    """A state's robots' hierarchies (``levels``: per level, per task, each robot's object), solved at once."""

    def __init__(self, levels: Tasks, lb: Array, ub: Array) -> None:
        self.levels = levels
        self.bounds = check_bounds(lb, ub, lb.shape[0])  # once: the step only makes the levels
        # no dense fallback (recover=False): a level the sparse back-ends miss fails the step, which the mission's
        # on_solver_failure then decides (stop, hold, zero: counted); the dense cascade of 2N variables is no rescue
        self.solver = HierarchySolver("hqp", structure="sparse", recover=False)
        self.solver.prepare(lb.shape[0])  # the sparse back-ends loaded with the control, not in the first step
        self._empty = sparse.csr_matrix((0, lb.shape[0]))  # a level without rows of one kind: never written to

        self._members = {
            name: np.array([i for i, t in enumerate(tasks) if t is not None], dtype=np.intp)
            for level in levels
            for name, tasks in level
        }

    def solve(self, P: Array, J: Array) -> tuple[Solution, set[str]]:
        """The team's ``u`` (each robot's inputs side by side) and the tasks that had rows.

        ``P``: the robots' control points (N, 2) [m]; ``J``: their Jacobians (N, 2, n_i), one robot kind.
        """
        _check_finite(P, J)
        n_i = J.shape[2]
        n = n_i * P.shape[0]
        out, active = [], set()
        for level in self.levels:
            eq, ineq, names = _Rows(n_i), _Rows(n_i), []
            for name, tasks in level:
                task, members = _first(tasks), self._members[name]
                if task is None:
                    continue
                before = (len(eq.robots), len(ineq.robots))
                if isinstance(task, TrackVelocity):
                    velocity = np.array([tasks[i].velocity for i in members], dtype=np.float64)
                    eq.add(np.repeat(members, 2), J[members].reshape(-1, n_i), velocity.reshape(-1))
                elif isinstance(task, NeighbourClearance):
                    _pairs(task, members, P, J, ineq)
                else:
                    _obstacle(task, members, P, J, ineq)
                if (len(eq.robots), len(ineq.robots)) != before:
                    names.append(name)
            if names:
                label = " + ".join(names)
                A, b = eq.matrix(n, label, self._empty)
                G, h = ineq.matrix(n, label, self._empty)
                out.append(Level.from_arrays(A, b, G, h, name=label, check=False))
                active.update(names)
        if not out:
            return Solution._closed_form(np.zeros(n), "hqp", (), [], 0.0, solver="none", status=Status.NO_TASK), active
        return self.solver.solve_hierarchy(Hierarchy(tuple(out), n, self.bounds, None, None, None)), active


def _check_finite(P: Array, J: Array) -> None:
    """Every robot's control point and its Jacobian finite, else an error naming the first robot that is not."""
    bad = ~(np.isfinite(P).all(axis=1) & np.isfinite(J).all(axis=(1, 2)))
    if bad.any():
        raise InputError(f"robot {int(np.argmax(bad))}: its control point or its Jacobian is not finite (NaN or inf)")


def _obstacle(task: Any, members: Array, P: Array, J: Array, rows: _Rows) -> None:
    r"""A point obstacle's clearance row on each robot within its activation's distance (its task's :meth:`rows`)."""
    geometry = task.geometry
    r = P[members] - np.asarray(geometry.center, dtype=np.float64)
    d = np.hypot(r[:, 0], r[:, 1])
    sigma = d - geometry.radius
    act = task.activation
    keep = np.ones(members.shape[0], dtype=bool) if act is None or act.within is None else sigma < act.within
    if not keep.any():
        return
    r, d, sigma, robots = r[keep], d[keep], sigma[keep], members[keep]
    normal = r / d[:, None]
    rows.add(robots, -np.einsum("ki,kij->kj", normal, J[robots]), _scalar_gain(task) * (sigma - task.safe_distance))


def _pairs(task: NeighbourClearance, members: Array, P: Array, J: Array, rows: _Rows) -> None:
    r"""Each close pair's two halves (:class:`~hqp.tasks.shares.NeighbourClearance`), one for each of its robots."""
    if members.shape[0] < 2:
        return
    from scipy.spatial import cKDTree  # here, not at import: a run without a team never loads scipy.spatial

    pairs = cKDTree(P[members]).query_pairs(task.detection_distance, output_type="ndarray")
    if not pairs.shape[0]:
        return
    a, b = members[pairs[:, 0]], members[pairs[:, 1]]
    diff = P[a] - P[b]
    sigma = np.hypot(diff[:, 0], diff[:, 1])
    keep = sigma < task.detection_distance
    a, b, diff, sigma = a[keep], b[keep], diff[keep], sigma[keep]
    rhat = diff / np.maximum(sigma, 1e-300)[:, None]
    away = -rhat
    coincident = sigma <= 1e-12
    rhat[coincident] = away[coincident] = (1.0, 0.0)  # as each robot's task has it
    h = task.share * float(task.gain) * (sigma - task.safe_distance)
    rows.add(a, -np.einsum("ki,kij->kj", rhat, J[a]), h)
    rows.add(b, -np.einsum("ki,kij->kj", away, J[b]), h)
