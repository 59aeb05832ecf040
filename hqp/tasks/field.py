r"""Keep the controlled point inside a rectangular field: four set-based rows.

:math:`x_{\min} + m \le x_p \le x_{\max} - m` and the same in :math:`y`, with a margin
:math:`m` [m] (e.g. the robot's radius), as :class:`~hqp.tasks.base.SetTask` rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import PointState, SetTask, TaskValue


@dataclass
class StayInField(SetTask):
    """The field ``[x_min, x_max] x [y_min, y_max]`` [m], shrunk by ``margin`` [m]."""

    x_min: float = 0.0
    x_max: float = 1.0
    y_min: float = 0.0
    y_max: float = 1.0
    margin: float = 0.0

    non_negative_fields = ("margin",)

    @property
    def lower(self) -> np.ndarray:
        return np.array([self.x_min + self.margin, self.y_min + self.margin])

    @property
    def upper(self) -> np.ndarray:
        return np.array([self.x_max - self.margin, self.y_max - self.margin])

    def evaluate(self, point: PointState) -> TaskValue:
        return TaskValue(sigma=point.position, jacobian=np.eye(2))
