r"""Obstacle avoidance (paper, Sect. 5.1 a): the distance to a circular obstacle.

.. math::

    \sigma = \|p - p_o\|, \qquad J_\sigma = \hat r^T, \quad
    \hat r = \frac{p - p_o}{\|p - p_o\|}, \qquad \sigma_d = d .

Its null space, :math:`I - \hat r\hat r^T`, is the tangent of the circle: a
lower-priority velocity projected on it slides the robot around the obstacle.

**On the obstacle** (:math:`p = p_o`) the direction is undefined; the task then
takes :math:`\hat r = (1, 0)` so that it pushes the point out along :math:`x` —
a documented choice that never yields NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .base import PointState, SetTask, Task, TaskValue

Array = NDArray[np.float64]

#: below this distance [m] the direction to the obstacle counts as undefined
COINCIDENT = 1e-12


def distance_and_direction(p: Array, center: Array) -> tuple[float, Array]:
    """``(|p - center|, unit vector from center to p)``, with the fallback of the module docstring."""
    offset = p - center
    dist = float(np.hypot(offset[0], offset[1]))
    if dist < COINCIDENT:
        return dist, np.array([1.0, 0.0])
    return dist, offset / dist


@dataclass
class ObstacleAvoidance(Task):
    """Keep ``safe_distance`` [m] from ``center`` [m]; the paper's task, with its activation rule.

    Args:
        center: obstacle position [m].
        safe_distance: d [m].
        detection_distance: the task is active only closer than this [m].
        gain: λ [1/s] (the paper: 10 in case 5.1, 1 in case 5.2).

    """

    center: ArrayLike = (0.0, 0.0)
    safe_distance: float = 0.08
    detection_distance: float = 0.10

    def __post_init__(self) -> None:
        self.center = np.asarray(self.center, dtype=np.float64)

    def evaluate(self, point: PointState) -> TaskValue:
        dist, rhat = distance_and_direction(point.position, self.center)
        return TaskValue(sigma=[dist], jacobian=rhat[None, :], sigma_d=[self.safe_distance])

    def is_active(self, point: PointState, lower_velocity: ArrayLike) -> bool:
        """The paper's activation rule.

        Active when closer than the detection distance **and** the velocity of the
        lower-priority tasks (of the controlled point, [m/s]) points toward the obstacle.
        """
        dist, rhat = distance_and_direction(point.position, self.center)
        return dist < self.detection_distance and float(np.asarray(lower_velocity) @ rhat) < 0.0


@dataclass
class ObstacleClearance(SetTask):
    r"""The same obstacle as a set-based task, :math:`\sigma \ge d`: always present, binding near the circle.

    Row: :math:`-\hat r^T J_p u \le \lambda(\|p - p_o\| - d)`.
    """

    center: ArrayLike = (0.0, 0.0)
    safe_distance: float = 0.08

    def __post_init__(self) -> None:
        self.center = np.asarray(self.center, dtype=np.float64)

    @property
    def lower(self) -> float:
        return self.safe_distance

    @property
    def upper(self) -> None:
        return None

    def evaluate(self, point: PointState) -> TaskValue:
        dist, rhat = distance_and_direction(point.position, self.center)
        return TaskValue(sigma=[dist], jacobian=rhat[None, :])
