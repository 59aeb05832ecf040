r"""One robot's part of a team's tasks: what a robot solving its own hierarchy puts in it.

A team's hierarchy couples its robots through two kinds of rows (:mod:`hqp.tasks.team`):

* **pair rows** — :math:`\hat r_{ij}^T(\dot p_i - \dot p_j)`, one per close pair. Each
  robot takes half of the pair's right-hand side on its own velocity, the reciprocal
  rule of ORCA: robot :math:`i` keeps :math:`\hat r_{ij}^T \dot p_i` at
  :math:`\tfrac12\lambda(d - \sigma_{ij})` (avoidance) or above
  :math:`-\tfrac12\lambda(\sigma_{ij} - d)` (clearance), robot :math:`j` the same with
  :math:`\hat r_{ji} = -\hat r_{ij}`; the two halves sum to the pair's row. The halves
  are the minimum-norm split of the row between two robots of the same point Jacobian.
  :class:`NeighbourAvoidance` and :class:`NeighbourClearance` hold a robot's halves for
  the neighbours it senses (``neighbours``, set every step).
* **team-wide rows** — the barycenter, the spread, a formation: each touches every
  robot. Split per robot, they would fix each robot's share of the row and the team
  could no longer translate (every robot would lose a degree of freedom to a row whose
  shares only need to *sum* right). Instead the team-wide levels are composed once, by
  Eq. (6) on the team's point velocities (:func:`team_velocity`) — an estimate every robot
  shares, as a consensus would give a real team — and each robot tracks its part,
  :math:`J_i u_i = \bar v_i` (:class:`TrackVelocity`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..linalg import pinv_solve, pinv_step
from .base import _NO_RHS, PointState, Rows, Task, TaskValue, _no_rows, _per_row
from .team import TeamState, TeamTask, closing

Array = NDArray[np.float64]

#: a robot's share of a pair row's right-hand side (the reciprocal rule: half each)
SHARE = 0.5


@dataclass
class _Neighbours(Task[PointState]):
    r"""The neighbours one robot senses, ``neighbours`` :math:`q_j` [m] ``(k, 2)``, and its share of each pair row.

    :math:`\sigma_j = \|p - q_j\|` [m], :math:`\hat r_j = (p - q_j)/\sigma_j`; only the
    neighbours within ``detection_distance`` have a row.
    """

    safe_distance: float = 0.06
    detection_distance: float = 0.10
    share: float = SHARE
    neighbours: Array = field(default_factory=lambda: np.zeros((0, 2)))

    positive_fields = ("safe_distance", "detection_distance", "share")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.safe_distance > self.detection_distance:
            raise InputError(
                f"task {self.label!r}: needs safe_distance <= detection_distance, got {self.safe_distance} and "
                f"{self.detection_distance}"
            )

    def _geometry(self, point: PointState) -> tuple[Array, Array]:
        r"""``(sigma, rhat)`` of the neighbours within the detection distance, ``(k,)`` [m] and ``(k, 2)``."""
        r = np.asarray(point.position, dtype=np.float64) - np.asarray(self.neighbours, dtype=np.float64).reshape(-1, 2)
        sigma = np.hypot(r[:, 0], r[:, 1])
        keep = sigma < self.detection_distance
        r, sigma = r[keep], sigma[keep]
        rhat = r / np.maximum(sigma, 1e-300)[:, None]
        rhat[sigma <= 1e-12] = (1.0, 0.0)  # coincident: push along x, as the team's pair rows do
        return sigma, rhat

    def _near(self, point: PointState) -> tuple[Array, Array]:
        r"""``(sigma, rows)``: the distances of the neighbours in and their rows :math:`\hat r_j^T J_p`."""
        sigma, rhat = self._geometry(point)
        return sigma, rhat @ point.jacobian

    def evaluate(self, point: PointState) -> TaskValue:
        sigma, rhat = self._geometry(point)
        return TaskValue(sigma=sigma, jacobian=rhat, sigma_d=np.full(sigma.shape[0], self.safe_distance))

    def fulfilled(self, point: PointState, tolerance: float) -> bool:
        sigma, _ = self._near(point)
        return bool(np.all(sigma >= self.safe_distance - tolerance))


@dataclass
class NeighbourAvoidance(_Neighbours):
    r"""A robot's half of NSB pair avoidance: :math:`\hat r_j^T J_p u = s\,\lambda(d - \sigma_j)` per neighbour in.

    With ``approaching``, a neighbour's row is in only while the motion below brings the
    robot closer to it (:math:`\hat r_j^T J_p v_{\text{below}} < 0`), the pair rule of
    :class:`~hqp.tasks.RobotAvoidance` with the neighbour taken to do its half.
    """

    reads_below: ClassVar[bool] = True
    approaching: bool = True

    def rows(self, point: PointState) -> Rows:
        return self.rows_below(point, None)

    def rows_below(self, point: PointState, below: Array | None) -> Rows:
        sigma, rows = self._near(point)
        if self.approaching and below is not None and rows.shape[0]:
            keep = np.atleast_1d(closing(rows, below))
            sigma, rows = sigma[keep], rows[keep]
        lam = _per_row(self.gain, sigma.shape[0], "gain", self.label)
        return Rows(rows, self.share * lam * (self.safe_distance - sigma), _no_rows(point.n), _NO_RHS)


@dataclass
class NeighbourClearance(_Neighbours):
    r"""A robot's half of set-based pair clearance: :math:`-\hat r_j^T J_p u \le s\,\lambda(\sigma_j - d)`."""

    kind: ClassVar[str] = "set"

    def rows(self, point: PointState) -> Rows:
        sigma, rows = self._near(point)
        lam = _per_row(self.gain, sigma.shape[0], "gain", self.label)
        return Rows(_no_rows(point.n), _NO_RHS, -rows, self.share * lam * (sigma - self.safe_distance))


@dataclass
class TrackVelocity(Task[PointState]):
    r"""The control point at ``velocity`` :math:`\bar v` [m/s]: rows :math:`J_p u = \bar v` (set every step)."""

    velocity: Array = field(default_factory=lambda: np.zeros(2))

    def evaluate(self, point: PointState) -> TaskValue:
        p = np.asarray(point.position, dtype=np.float64)
        return TaskValue(sigma=p, jacobian=np.eye(2), sigma_d=p, sigma_d_dot=np.asarray(self.velocity))

    def rows(self, point: PointState) -> Rows:
        return Rows(point.jacobian, np.asarray(self.velocity, dtype=np.float64), _no_rows(point.n), _NO_RHS)


def team_velocity(levels: Sequence[Sequence[TeamTask]], positions: Array) -> Array:
    r"""Eq. (6) over team-wide levels on the points' velocities (:math:`J_p = I`): :math:`\bar v` ``(N, 2)`` [m/s].

    ``levels``: highest priority first. From the lowest level up,
    :math:`\bar v \leftarrow \bar v + A_k^\#(b_k - A_k \bar v)` with each level's rows
    :math:`A_k = J_\sigma`, :math:`b_k = \dot\sigma_d + \Lambda(\sigma_d - \sigma)` — the
    minimum-norm velocities of the team that the levels ask, each in the null space of
    those above. Only :math:`J_\sigma` (``m x 2N``) is formed, never an ``2N x 2N`` matrix
    but a formation's own rows.
    """
    p = np.asarray(positions, dtype=np.float64)
    team = TeamState(p, np.zeros((2 * p.shape[0], 0)))
    v: Array | None = None
    for level in reversed(levels):
        parts = []
        for task in level:
            sigma, J, err, dot = task.evaluate(team).arrays(columns=2 * p.shape[0])
            parts.append((J, dot + _per_row(task.gain, sigma.shape[0], "gain", task.label) * err))
        A = np.vstack([J for J, _ in parts])
        b = np.concatenate([b for _, b in parts])
        v = pinv_solve(A, b) if v is None else pinv_step(A, b, v)
    return np.zeros_like(p) if v is None else v.reshape(-1, 2)
