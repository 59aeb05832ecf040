r"""The ball: a small rubber ball rolling on the field, hit by the robot, bouncing off the walls.

Model (ours; the paper gives no numbers — the defaults suit a ~4 cm rubber ball on
a table-top field, see ``docs/missions.md``):

* **rolling**: constant deceleration :math:`a_r` opposite the velocity (rolling
  friction), so a ball at speed :math:`s` stops after :math:`s^2 / 2a_r`;
* **impact with the robot**, a disc of radius :math:`R` moving at its axle velocity,
  infinitely heavy against the ball: with the contact normal
  :math:`n = (b - p)/\|b - p\|` and the relative normal speed
  :math:`w = (v_b - v_r)\cdot n < 0`, the ball leaves with
  :math:`v_b - (1 + e)\,w\,n` — so the outcome depends on the contact point and normal,
  as the paper observes ("strongly influenced by the exact angle of impact");
* **walls**: the same restitution :math:`e` on the field's sides; crossing the
  ``x_max`` side inside the goal mouth puts the ball in the goal, where it stays.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass
class Ball:
    """Ball state [m, m/s] and parameters."""

    position: Array
    radius: float
    rolling_deceleration: float
    restitution: float
    velocity: Array = field(default_factory=lambda: np.zeros(2))
    in_goal: bool = False

    @property
    def speed(self) -> float:
        return float(np.hypot(*self.velocity))

    def roll(self, dt: float) -> None:
        """Advance by ``dt`` [s] under rolling friction (exact for a constant deceleration)."""
        s = self.speed
        if s == 0.0 or self.in_goal:
            return
        t_stop = s / self.rolling_deceleration if self.rolling_deceleration > 0 else np.inf
        tau = min(dt, t_stop)
        direction = self.velocity / s
        self.position = self.position + direction * (s * tau - 0.5 * self.rolling_deceleration * tau**2)
        self.velocity = direction * max(s - self.rolling_deceleration * tau, 0.0)

    def hit_by(self, robot_position: Array, robot_velocity: Array, robot_radius: float) -> float:
        """Resolve contact with the robot disc; returns the impact's relative normal speed [m/s] (0: none)."""
        offset = self.position - robot_position
        dist = float(np.hypot(*offset))
        reach = robot_radius + self.radius
        if dist >= reach or self.in_goal:
            return 0.0
        n = offset / dist if dist > 1e-12 else np.array([1.0, 0.0])
        self.position = robot_position + n * reach  # out of the overlap
        w = float((self.velocity - robot_velocity) @ n)
        if w >= 0.0:
            return 0.0
        self.velocity = self.velocity - (1.0 + self.restitution) * w * n
        return -w

    def walls(
        self,
        x_min: float,
        x_max: float,
        y_min: float,
        y_max: float,
        mouth: tuple[float, float] | None,
        *,
        bounce: bool = True,
    ) -> None:
        """Enter the goal through the mouth ``(y_low, y_high)`` on ``x_max``; bounce off the sides if ``bounce``."""
        if self.in_goal:
            return
        x, y = self.position
        r = self.radius
        if x + r > x_max and mouth is not None and mouth[0] <= y <= mouth[1]:
            self.in_goal = True
            self.velocity = np.zeros(2)
            return
        if not bounce:
            return
        for axis, lo, hi in ((0, x_min, x_max), (1, y_min, y_max)):
            if self.position[axis] - r < lo and self.velocity[axis] < 0:
                self.position[axis] = lo + r
                self.velocity[axis] *= -self.restitution
            elif self.position[axis] + r > hi and self.velocity[axis] > 0:
                self.position[axis] = hi - r
                self.velocity[axis] *= -self.restitution
