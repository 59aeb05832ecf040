r"""Obstacle avoidance (paper, Sect. 5.1 a): the distance to a circular obstacle.

.. math::

    \sigma = \|p - p_o\|, \qquad J_\sigma = \hat r^T, \quad
    \hat r = \frac{p - p_o}{\|p - p_o\|}, \qquad \sigma_d = d .

Its null space, :math:`I - \hat r\hat r^T`, is the tangent of the circle: a
lower-priority velocity projected on it slides the robot around the obstacle.

**On the obstacle** (:math:`p = p_o`) the direction is undefined; the task then
takes :math:`\hat r = (1, 0)` so that it pushes the point out along :math:`x` —
a documented choice that never yields NaN.

Both tasks give their rows directly (:meth:`rows`): they are in every step of the
missions, and going through :class:`~hqp.tasks.base.TaskValue` costs more than the
rows themselves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from .activation import Activation
from .base import _NO_RHS, PlanePoints, PointState, Rows, SetTask, Task, TaskValue, _no_rows, _per_row

Array = NDArray[np.float64]

#: below this distance [m] the direction to the obstacle counts as undefined
COINCIDENT = 1e-12


def distance_and_direction(p: Array, center: Array) -> tuple[float, Array]:
    """``(|p - center|, unit vector from center to p)``, with the fallback of the module docstring."""
    dist, ux, uy = _distance_and_unit(p, center)
    return dist, np.array([ux, uy])


def _distance_and_unit(p: Array, center: Array) -> tuple[float, float, float]:
    """:func:`distance_and_direction` in Python floats (cheaper than numpy scalars here)."""
    px, py = p.tolist() if type(p) is np.ndarray else (float(p[0]), float(p[1]))
    cx, cy = center.tolist() if type(center) is np.ndarray else center  # a task's center: Python floats
    dx, dy = px - cx, py - cy
    dist = math.hypot(dx, dy)
    if dist < COINCIDENT:
        return dist, 1.0, 0.0
    return dist, dx / dist, dy / dist


def _row(ux: float, uy: float, J: Array) -> Array:
    r""":math:`\hat r^T J_p`: in Python floats for a point's usual 2 x 2 Jacobian."""
    if J.shape == (2, 2):
        (j00, j01), (j10, j11) = J.tolist()
        return np.array([ux * j00 + uy * j10, ux * j01 + uy * j11])
    return np.array([ux, uy]).dot(J)


@dataclass
class ObstacleAvoidance(PlanePoints, Task):
    """Keep ``safe_distance`` [m] from ``center`` [m]; the paper's task, with its activation rule.

    Args:
        center: obstacle position [m].
        safe_distance: d [m].
        detection_distance: the task is active only closer than this [m] (>= ``safe_distance``),
            and only while the level below drives toward the obstacle: the paper's rule, the
            default ``activation`` (10 cm when neither is given). Or give ``activation``
            (``Activation()`` keeps it always on): ``detection_distance`` then reads its
            ``within``; both given and different is an error.
        gain: λ [1/s] (the paper: 10 in case 5.1, 1 in case 5.2).

    """

    center: ArrayLike = (0.0, 0.0)
    safe_distance: float = 0.08
    detection_distance: float | None = None

    plane_points = ("center",)  # checked and converted whenever it is set (a moving obstacle, the ball)
    positive_fields = ("safe_distance",)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.detection_distance, self.activation = detection(self, self.detection_distance, self.activation)

    def evaluate(self, point: PointState) -> TaskValue:
        dist, rhat = distance_and_direction(point.position, self.center)
        return TaskValue(sigma=[dist], jacobian=rhat[None, :], sigma_d=[self.safe_distance])

    def rows(self, point: PointState) -> Rows:
        r"""One row: :math:`\hat r^T J_p u = \lambda (d - \|p - p_o\|)`."""
        dist, row = self.signal(point)
        return self.rows_given(point, dist, row)

    def signal(self, point: PointState) -> tuple[float, Array]:
        dist, ux, uy = _distance_and_unit(point.position, self._xy["center"])
        return dist, _row(ux, uy, point.jacobian)

    def signal_value(self, point: PointState) -> float:
        r""":math:`\|p - p_o\|` alone: most steps of a mission are out of the detection distance."""
        return _distance_and_unit(point.position, self._xy["center"])[0]

    def rows_given(self, point: PointState, sigma: float, row: Array) -> Rows:
        r"""The row is the signal's: :math:`\hat r^T J_p`, at :math:`\sigma = \|p - p_o\|`."""
        b = np.array([_scalar_gain(self) * (self.safe_distance - sigma)])
        return Rows(row.reshape(1, -1), b, _no_rows(point.n), _NO_RHS)


@dataclass
class ObstacleClearance(PlanePoints, SetTask):
    r"""The same obstacle as a set-based task, :math:`\sigma \ge d`: always present, binding near the circle.

    Row: :math:`-\hat r^T J_p u \le \lambda(\|p - p_o\| - d)`.
    """

    center: ArrayLike = (0.0, 0.0)
    safe_distance: float = 0.08

    plane_points = ("center",)
    positive_fields = ("safe_distance",)

    @property
    def lower(self) -> float:
        return self.safe_distance

    @property
    def upper(self) -> None:
        return None

    def evaluate(self, point: PointState) -> TaskValue:
        dist, rhat = distance_and_direction(point.position, self.center)
        return TaskValue(sigma=[dist], jacobian=rhat[None, :])

    def signal_value(self, point: PointState) -> float:
        r""":math:`\|p - p_o\|` alone, for an activation's distance (most robots of a team are far from it)."""
        return _distance_and_unit(point.position, self._xy["center"])[0]

    def rows(self, point: PointState) -> Rows:
        dist, ux, uy = _distance_and_unit(point.position, self._xy["center"])
        G = _row(-ux, -uy, point.jacobian).reshape(1, -1)
        no = _no_rows(point.n)
        return Rows(no, _NO_RHS, G, np.array([_scalar_gain(self) * (dist - self.safe_distance)]))


#: the paper's detection distance [m], taken when neither it nor an activation is given
PAPER_DETECTION = 0.10


def detection(task: Task, distance: float | None, activation: Activation | None) -> tuple[float | None, Activation]:
    """An avoidance task's ``(detection_distance, activation)``: one given, the other made to match.

    Neither: the paper's rule at :data:`PAPER_DETECTION`. A distance only: the paper's rule
    at it. An activation only: its ``within`` (``None`` for an always-on task). Both, and
    the activation's ``within`` not the distance: refused, since one of them would not act.
    """
    if distance is not None:
        from .base import checked_number

        distance = checked_number(task, "detection_distance", distance, positive=True)
    if activation is not None and distance is not None and activation.within != distance:
        raise InputError(
            f"task {task.label!r}: detection_distance ({distance}) and activation.within ({activation.within}) "
            "disagree: give one of them (the activation acts, the distance would only be shown)"
        )
    default = activation is None and distance is None
    if activation is None:
        activation = Activation(within=PAPER_DETECTION if distance is None else distance, approaching=True)
    within = activation.within
    safe = task.safe_distance  # type: ignore[attr-defined]
    if within is not None and within < safe:  # it would be out of its stack wherever it could act
        raise InputError(
            f"task {task.label!r}: detection_distance: expected >= safe_distance ({safe}), found {within}"
            + (" (the paper's, taken when none is given)" if default else "")
        )
    return within, activation


def _scalar_gain(task: Task) -> float:
    """The gain of a one-row task as a number (a one-element sequence is accepted)."""
    g = task.gain
    return g if isinstance(g, (int, float)) else float(_per_row(g, 1, "gain", task.label)[0])
