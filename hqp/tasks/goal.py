r"""Move-to-goal (paper, Sect. 5.1 b): :math:`\sigma = p`, :math:`J_\sigma = I`, :math:`\sigma_d = p_g`.

Also the task that reaches a kick point or a rest point; ``goal`` can be moved
every step (``goal_velocity`` then feeds :math:`\dot\sigma_d`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .base import _NO_RHS, PlanePoints, PointState, Rows, Task, TaskValue, _no_rows, _per_row


@dataclass
class MoveToGoal(PlanePoints, Task):
    """Drive the controlled point to ``goal`` [m] (optionally moving at ``goal_velocity`` [m/s])."""

    goal: ArrayLike = (0.0, 0.0)
    goal_velocity: ArrayLike | None = None

    plane_points = ("goal",)  # checked and converted whenever it is set (a goal moved every step)

    def evaluate(self, point: PointState) -> TaskValue:
        return TaskValue(sigma=point.position, jacobian=np.eye(2), sigma_d=self.goal, sigma_d_dot=self.goal_velocity)

    def rows(self, point: PointState) -> Rows:
        r""":math:`J_p u = \dot p_g + \Lambda (p_g - p)` (directly: the task is in every step of a mission)."""
        gain = self.gain
        if type(gain) in _SCALARS:  # Python floats: cheaper than two numpy operations on 2-vectors
            gx, gy = self._xy["goal"]
            p = point.position
            px, py = p.tolist() if type(p) is np.ndarray else (float(p[0]), float(p[1]))
            b = np.array([gain * (gx - px), gain * (gy - py)])
        else:
            b = _per_row(gain, 2, "gain", self.label) * (self.goal - point.position)
        if self.goal_velocity is not None:
            b = b + np.asarray(self.goal_velocity, dtype=np.float64)
        J = point.jacobian
        return Rows(J, b, _no_rows(J.shape[1]), _NO_RHS)


_SCALARS = (int, float)
