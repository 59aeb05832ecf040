r"""hqp controlling the robots of an IR-SIM world (``pip install 'hqp-control[irsim]'``).

IR-SIM (PyPI ``ir-sim``) steps the world — kinematics, collisions, arrival — and its
robots keep their own goals; :class:`IrsimController` gives each differential-drive
robot its ``(v, ω)`` from one hierarchy over the whole team, every step:

1. every pair of robots keeps its bodies apart, and every robot each obstacle
   (set-based rows, :class:`hqp.tasks.RobotClearance` and
   :class:`hqp.tasks.ObstacleClearance` per robot), at the top level;
2. each robot to its own goal (:class:`hqp.tasks.MoveToGoal`, one task per robot).

Each robot is driven through a point ``offset`` [m] ahead of its centre
(:class:`hqp.robots.OffsetPoint`; ``u_i = (v_i, ω_i)``, bounded by the robot's own
velocity range). Distances are kept between those points: a pair's
:math:`d = r_i + r_j + 2\ell + m` and an obstacle's :math:`d = r_o + r_i + \ell + m`
(radii :math:`r`, offset :math:`\ell`, ``margin`` :math:`m`) keep the bodies
:math:`m` apart wherever the points are. A pair or an obstacle has its row only when
closer than :math:`d + 2 v_{\max}/\lambda` (an obstacle's: :math:`d + v_{\max}/\lambda`):
there the row is slack when it appears, so leaving it out further changes nothing.
An obstacle that is not a circle is kept out of its bounding circle (conservative;
:attr:`IrsimController.bounding_circles` lists them and a warning says so once).

The controller reads only the robots' public attributes (``state``, ``goal``,
``radius``, ``get_vel_range()``, ``name``) and the obstacles' (``state``, ``radius``,
``vertices``); it never imports IR-SIM itself. Call it from your own loop::

    env = irsim.make("world.yaml", headless=True)
    controller = IrsimController.from_env(env)
    while not env.done():
        env.step(controller.step(env))
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import robots as models
from ..controller import Controller
from ..errors import InputError
from ..tasks import EachRobot, MoveToGoal, ObstacleClearance, PointState, RobotClearance, TeamState

Array = NDArray[np.float64]


def _xy(array: Any) -> Array:
    return np.asarray(array, dtype=np.float64).reshape(-1)[:2]


class IrsimController:
    """One hierarchy over IR-SIM robots (module docstring); :meth:`step` gives ``{name: [v, omega]}``."""

    def __init__(
        self,
        robots: Sequence[Any],
        obstacles: Sequence[Any] = (),
        *,
        offset: float = 0.05,
        margin: float = 0.05,
        gain: float = 2.0,
        goal_gain: float = 1.0,
        method: str = "hqp",
        solver: str | None = None,
    ) -> None:
        if not robots:
            raise InputError("IrsimController: the world has no robot to control")
        if not offset > 0 or margin < 0 or not gain > 0 or not goal_gain > 0:
            raise InputError(
                f"IrsimController: needs offset > 0, margin >= 0, gain > 0, goal_gain > 0; got offset={offset}, "
                f"margin={margin}, gain={gain}, goal_gain={goal_gain}"
            )
        self.robots = list(robots)
        self.names = [r.name for r in self.robots]
        self.points = []
        lows, highs = [], []
        for r in self.robots:
            low, high = (np.asarray(v, dtype=np.float64).reshape(-1)[:2] for v in r.get_vel_range())
            lows.append(low)
            highs.append(high)
            self.points.append(
                models.OffsetPoint(
                    offset=offset, v_max=float(max(-low[0], high[0])), omega_max=float(max(-low[1], high[1]))
                )
            )
        lb, ub = np.concatenate(lows), np.concatenate(highs)
        v_top = max(
            math.hypot(float(max(-lo[0], hi[0])), offset * float(max(-lo[1], hi[1]))) for lo, hi in zip(lows, highs)
        )
        radii = np.array([float(r.radius) for r in self.robots])
        pair = 2.0 * float(radii.max()) + 2.0 * offset + margin
        top: list = [
            RobotClearance(safe_distance=pair, detection_distance=pair + 2.0 * v_top / gain, gain=gain, name="robots")
        ]
        #: names of the obstacles kept out of their bounding circle (they are not circles)
        self.bounding_circles: list[str] = []
        for k, obstacle in enumerate(obstacles):
            center, radius = self._circle_of(obstacle, k)
            for i, r in enumerate(self.robots):
                d = radius + float(r.radius) + offset + margin
                top.append(
                    EachRobot(
                        task=ObstacleClearance(center=center, safe_distance=d, gain=gain),
                        robots=[i],
                        within=d + v_top / gain,
                        name=f"{getattr(obstacle, 'name', k)}:{r.name}",
                    )
                )
        if self.bounding_circles:
            warnings.warn(
                f"IrsimController: {', '.join(self.bounding_circles)} kept out of their bounding circles "
                "(polygon obstacles are approximated, conservatively)",
                stacklevel=2,
            )
        self.goals = [
            EachRobot(task=MoveToGoal(goal=_xy(r.goal), gain=goal_gain), robots=[i], name=f"goal:{r.name}")
            for i, r in enumerate(self.robots)
        ]
        self.controller = Controller([top, self.goals], method=method, solver=solver, lb=lb, ub=ub)

    @classmethod
    def from_env(cls, env: Any, **options: Any) -> IrsimController:
        """Every robot of ``env`` (an ``irsim`` environment), every obstacle of it."""
        return cls(env.robot_list, env.obstacle_list, **options)

    def _circle_of(self, obstacle: Any, k: int) -> tuple[Array, float]:
        """``(centre [m], radius [m])``: the obstacle's own circle, or the bounding circle of its vertices."""
        if getattr(obstacle, "shape", "circle") == "circle":
            return _xy(obstacle.state), float(obstacle.radius)
        v = np.asarray(obstacle.vertices, dtype=np.float64)  # IR-SIM: (2, k), in the world's frame
        v = v.T if v.shape[0] == 2 else v
        center = v.mean(axis=0)
        self.bounding_circles.append(str(getattr(obstacle, "name", k)))
        return center, float(np.max(np.linalg.norm(v - center, axis=1)))

    def step(self, env: Any = None) -> dict[str, list[float]]:
        """Each robot's command ``[v, omega]`` [m/s, rad/s] for this step, by name (``env.step`` takes it)."""
        for task, r in zip(self.goals, self.robots):  # a robot's goal may change (IR-SIM goal lists)
            task.task.goal = _xy(r.goal)
        team = TeamState.from_points(
            [
                PointState.of(point, np.asarray(r.state, dtype=np.float64).reshape(-1)[:3])
                for point, r in zip(self.points, self.robots)
            ]
        )
        u = self.controller.solve(team).u.reshape(-1, 2)
        return {name: [float(v), float(w)] for name, (v, w) in zip(self.names, u)}
