r"""Move-to-goal (paper, Sect. 5.1 b): :math:`\sigma = p`, :math:`J_\sigma = I`, :math:`\sigma_d = p_g`.

Also the task that reaches a kick point or a rest point; ``goal`` can be moved
every step (``goal_velocity`` then feeds :math:`\dot\sigma_d`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .base import PointState, Task, TaskValue


@dataclass
class MoveToGoal(Task):
    """Drive the controlled point to ``goal`` [m] (optionally moving at ``goal_velocity`` [m/s])."""

    goal: ArrayLike = (0.0, 0.0)
    goal_velocity: ArrayLike | None = None

    def evaluate(self, point: PointState) -> TaskValue:
        return TaskValue(sigma=point.position, jacobian=np.eye(2), sigma_d=self.goal, sigma_d_dot=self.goal_velocity)
