r"""Heading alignment: :math:`\sigma = \theta`, :math:`\sigma_d = \theta_d`, error wrapped to :math:`[-\pi, \pi)`.

Its Jacobian is on the heading only (:math:`J_\sigma = [0\ 0\ 1]`); through the
control point it becomes :math:`J_\theta` (zero for the holonomic point, whose
``u`` does not turn the robot at this level).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import PointState, Task, TaskValue


@dataclass
class HeadingAlignment(Task):
    """Turn the robot to ``heading`` [rad]."""

    heading: float = 0.0

    def evaluate(self, point: PointState) -> TaskValue:
        err = (self.heading - point.heading + np.pi) % (2 * np.pi) - np.pi
        return TaskValue(sigma=[point.heading], jacobian=[[0.0, 0.0, 1.0]], error=[err])
