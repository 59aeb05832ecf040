r"""hqp controlling the robots of an IR-SIM world (``pip install 'hqp-control[irsim]'``).

IR-SIM (PyPI ``ir-sim``) steps the world — kinematics, collisions, arrival — and its
robots keep their own goals; :class:`IrsimController` gives each differential-drive
robot its ``(v, ω)`` from one hierarchy over the whole team, every step:

1. every pair of robots keeps its bodies apart, and every robot each obstacle, at the
   top level: under ``method="hqp"`` set-based rows (:class:`hqp.tasks.RobotClearance`,
   :class:`hqp.tasks.ObstacleClearance` per robot); under ``"nsb"`` and ``"strict"`` the
   paper's avoidance rows (:class:`hqp.tasks.RobotAvoidance`, ...), in while closing,
   decided again on the solved motion (``activation_passes``, 8 by default);
2. each robot to its own goal (:class:`hqp.tasks.MoveToGoal`, one task per robot):
   the controlled point to the goal plus the offset along the heading, so that the
   centre, by which IR-SIM judges arrival, comes to the goal.

With ``sensing="lidar"`` the world's obstacles are not read: each robot keeps clear
of what its LiDAR returns, the nearest return of each cluster of neighbouring beams
(:class:`hqp.tasks.PointsClearance`, a point obstacle per cluster, every step).

Each robot is driven through a point ``offset`` [m] ahead of its centre
(:class:`hqp.robots.BodyVelocityPoint`; ``u_i = (v_i, ℓω_i)``, bounded by the robot's
own velocity range). Distances are kept between those points: a pair's
:math:`d = r_i + r_j + 2\ell + m` and an obstacle's :math:`d = r_o + r_i + \ell + m`
(radii :math:`r`, offset :math:`\ell`, ``margin`` :math:`m`) keep the bodies
:math:`m` apart wherever the points are; a polygon's (or a line's) distance is to its
boundary, :math:`d = r_i + \ell + m` (:class:`hqp.tasks.ShapeClearance`). A set-based
row is in only closer than :math:`d + 2 v_{\max}/\lambda` for a pair (an obstacle's:
:math:`d + v_{\max}/\lambda`): there it is slack when it appears, so leaving it out
further changes nothing. An avoidance row asks :math:`\sigma \to d` and so pulls in
between :math:`d` and its detection distance: that band is one step at full speed,
:math:`2 v_{\max}\Delta t` for a pair (:math:`v_{\max}\Delta t` an obstacle's).

The controller reads only the robots' public attributes (``state``, ``goal``,
``radius``, ``get_vel_range()``, ``name``) and the obstacles' (``shape``, ``state``,
``radius``, ``vertices``); it never imports IR-SIM itself (:func:`import_irsim` is for the
mission runners). Call it from your own loop::

    env = irsim.make("world.yaml", headless=True)
    controller = IrsimController.from_env(env)
    while not env.done():
        env.step(controller.step(env))
    env.end(0)  # now: IR-SIM's logger finalizer, run inside a later irsim.make, deadlocks loguru
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import robots as models
from ..controller import Controller
from ..errors import InputError
from ..solution import Solution
from ..tasks import (
    EachRobot,
    MoveToGoal,
    ObstacleAvoidance,
    ObstacleClearance,
    PointsAvoidance,
    PointsClearance,
    PointState,
    RobotAvoidance,
    RobotClearance,
    ShapeAvoidance,
    ShapeClearance,
    TeamState,
)

Array = NDArray[np.float64]


def _xy(array: Any) -> Array:
    return np.asarray(array, dtype=np.float64).reshape(-1)[:2]


def import_irsim() -> Any:
    """``import irsim`` (the [irsim] extra), without its notes on the interactive back-ends it could not load.

    On import IR-SIM tries matplotlib's TkAgg and Qt5Agg and prints a line for each that
    fails, which on a headless machine is every one (it then uses Agg, as the runs do).
    Those lines are dropped; anything else it prints is passed on.
    """
    import contextlib
    import io
    import sys

    if "irsim" in sys.modules:
        return sys.modules["irsim"]
    said = io.StringIO()
    with contextlib.redirect_stdout(said):
        import irsim
    for line in said.getvalue().splitlines():
        if not line.startswith("Failed to use '"):
            print(line)
    return irsim


def robot_poses(robots: Sequence[Any]) -> Array:
    """The robots' poses ``(x, y, θ)`` [m, rad], ``(N, 3)``, from IR-SIM's ``state``."""
    return np.array([np.asarray(r.state, dtype=np.float64).reshape(-1)[:3] for r in robots])


def lidar_points(robot: Any, pose: Array, offset: float, cluster_gap: float = 0.1) -> Array:
    """The robot's LiDAR returns in the world frame [m], the nearest of each cluster; none without a LiDAR.

    The returns are put in the world's frame (the pose and the sensor's offset), grouped
    into runs of neighbouring beams ``cluster_gap`` [m] apart, and of each run the return
    nearest to the controlled point ``offset`` [m] ahead of the centre is kept, ``(k, 2)``.
    """
    if getattr(robot, "lidar", None) is None:
        return np.zeros((0, 2))
    local = robot.get_lidar_points()  # (2, k) in the sensor's frame, or None: nothing in range
    if local is None:
        return np.zeros((0, 2))
    ox, oy, oth = (float(c) for c in np.asarray(robot.get_lidar_offset(), dtype=np.float64).reshape(-1)[:3])
    x, y, th = (float(c) for c in pose[:3])
    c, s = math.cos(th), math.sin(th)
    sensor = np.array([x + c * ox - s * oy, y + s * ox + c * oy])
    a = th + oth
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    world = (rot @ np.asarray(local, dtype=np.float64)).T + sensor
    point = np.array([x + offset * c, y + offset * s])  # the controlled point
    return PointsClearance.nearest_per_cluster(world, point, cluster_gap)


def world_contents(env: Any) -> tuple[list[dict], list[dict]]:
    """What a mission's tasks may use of an IR-SIM world: its robots and its obstacles, as plain data.

    Robots: ``name``, ``pose`` (x, y, θ) [m, rad], ``radius`` [m], ``v_max`` [m/s] and
    ``omega_max`` [rad/s] (the larger magnitude of each end of ``get_vel_range()``).
    Obstacles: ``name``, ``shape`` (IR-SIM's), ``center`` [m] and ``radius`` [m] (a
    polygon's: of its bounding circle); other than a circle, also ``vertices`` [m] (the
    world frame) and ``closed`` (``False`` for IR-SIM's ``linestring``).
    """
    robots = []
    for r in env.robot_list:
        low, high = (np.asarray(v, dtype=np.float64).reshape(-1)[:2] for v in r.get_vel_range())
        robots.append(
            {
                "name": str(r.name),
                "pose": robot_poses([r])[0].tolist(),
                "radius": float(r.radius),
                "v_max": float(max(-low[0], high[0])),
                "omega_max": float(max(-low[1], high[1])),
                "lidar": getattr(r, "lidar", None) is not None,
            }
        )
    obstacles = []
    for o in env.obstacle_list:
        entry = {
            "name": str(o.name),
            "shape": str(getattr(o, "shape", "circle")),
            "center": [float(c) for c in _xy(o.state)],
            "radius": float(o.radius),
        }
        vertices = IrsimController._polygon_of(o)
        if vertices is not None:
            entry.update(vertices=vertices.tolist(), closed=entry["shape"] != "linestring")
        obstacles.append(entry)
    return robots, obstacles


class IrsimController:
    r"""One hierarchy over IR-SIM robots (module docstring); :meth:`step` gives ``{name: [v, omega]}``.

    After each :meth:`step`, ``solution`` is its hierarchy's :class:`hqp.Solution`.

    Args:
        robots, obstacles: IR-SIM's robot and obstacle objects (:meth:`from_env` takes the world's).
        offset: :math:`\ell`, the controlled point ahead of each centre [m].
        margin: :math:`m`, the gap kept between bodies [m].
        gain: :math:`\lambda` of the pair and obstacle rows [1/s]; goal_gain: of each goal [1/s].
        method: ``"hqp"`` (set-based rows), ``"nsb"`` or ``"strict"`` (avoidance rows); solver: hqp's back-end.
        sensing: ``"world"`` (the obstacle list) or ``"lidar"`` (each robot's scan); cluster_gap: of the scan [m].
        step_time: the world's step [s] (:meth:`from_env`: ``env.step_time``), the avoidance rows' band.
        activation_passes: :class:`hqp.Controller`'s; default 8 for nsb and strict, 1 for hqp.

    """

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
        sensing: str = "world",
        cluster_gap: float = 0.1,
        step_time: float = 0.1,
        activation_passes: int | None = None,
    ) -> None:
        if not robots:
            raise InputError("IrsimController: the world has no robot to control")
        if sensing not in ("world", "lidar"):
            raise InputError(f"IrsimController: sensing must be 'world' or 'lidar', got {sensing!r}")
        if sensing == "lidar" and not any(getattr(r, "lidar", None) is not None for r in robots):
            raise InputError("IrsimController: sensing='lidar' needs a robot with a lidar2d sensor in the world")
        self.sensing, self.cluster_gap, self.offset = sensing, cluster_gap, offset
        if not offset > 0 or margin < 0 or not gain > 0 or not goal_gain > 0 or not step_time > 0:
            raise InputError(
                f"IrsimController: needs offset > 0, margin >= 0, gain > 0, goal_gain > 0, step_time > 0; got "
                f"offset={offset}, margin={margin}, gain={gain}, goal_gain={goal_gain}, step_time={step_time}"
            )
        self.robots = list(robots)
        self.names = [r.name for r in self.robots]
        self.points = []
        lows, highs = [], []
        for r in self.robots:
            low, high = (np.asarray(v, dtype=np.float64).reshape(-1)[:2] for v in r.get_vel_range())
            lows.append(low)
            highs.append(high)
            # u_i = (v_i, l w_i): J_p is a rotation, so Eq. (6)'s projections in u are the plane's (with
            # (v, w) an obstacle head-on left the goal's turn, cheap in that norm, and the robot rocked in place)
            self.points.append(
                models.BodyVelocityPoint(
                    offset=offset, v_max=float(max(-low[0], high[0])), omega_max=float(max(-low[1], high[1]))
                )
            )
        scale = np.array([1.0, offset])  # the world's (v, w) range in u
        lb, ub = np.concatenate(lows) * np.tile(scale, len(lows)), np.concatenate(highs) * np.tile(scale, len(lows))
        v_top = max(
            math.hypot(float(max(-lo[0], hi[0])), offset * float(max(-lo[1], hi[1]))) for lo, hi in zip(lows, highs)
        )
        radii = np.array([float(r.radius) for r in self.robots])
        pair = 2.0 * float(radii.max()) + 2.0 * offset + margin
        # set-based rows for the cascade; for nsb and strict, the equality forms with the paper's rule (in only
        # closer than the detection distance while the motion below closes in), which Eq. (6) composes
        equality = method in ("nsb", "strict")
        # where a row comes in: a set-based row, once it can bind (slack before); an equality row asks
        # sigma -> d, so it pulls in from d to its detection distance: that band is the distance of one step
        # at full speed (a pair closes at twice a point's speed), no wider, so that no step jumps it
        reach = 2.0 * v_top * step_time if equality else 2.0 * v_top / gain
        ahead = v_top * step_time if equality else v_top / gain  # the same for an obstacle
        if equality:
            between = RobotAvoidance(safe_distance=pair, detection_distance=pair + reach, gain=gain, name="robots")
        else:
            between = RobotClearance(safe_distance=pair, detection_distance=pair + reach, gain=gain, name="robots")
        top: list = [between]
        #: the LiDAR's nearest returns per cluster, as rows (sensing='lidar'; world obstacles are then unknown)
        self.scan = (PointsAvoidance if equality else PointsClearance)(
            safe_distances=radii + offset + margin,
            within=float(radii.max()) + offset + margin + ahead,
            gain=gain,
            name="scan",
        )
        if sensing == "lidar":
            top.append(self.scan)
            obstacles = ()
        for k, obstacle in enumerate(obstacles):
            name = getattr(obstacle, "name", str(k))
            vertices = self._polygon_of(obstacle)
            for i, r in enumerate(self.robots):
                if vertices is None:  # a circle: the distance to its centre
                    d = float(obstacle.radius) + float(r.radius) + offset + margin
                    center = _xy(obstacle.state)
                    task = (
                        ObstacleAvoidance(center=center, safe_distance=d, detection_distance=d + ahead, gain=gain)
                        if equality
                        else ObstacleClearance(center=center, safe_distance=d, gain=gain)
                    )
                else:  # a polygon or a line: the distance to its edges (hqp.tasks.ShapeClearance)
                    d = float(r.radius) + offset + margin
                    closed = getattr(obstacle, "shape", "polygon") != "linestring"
                    task = (
                        ShapeAvoidance(
                            vertices=vertices, closed=closed, safe_distance=d, detection_distance=d + ahead, gain=gain
                        )
                        if equality
                        else ShapeClearance(vertices=vertices, closed=closed, safe_distance=d, gain=gain)
                    )
                within = d + ahead
                top.append(
                    EachRobot(task=task, robots=[i], within=within, approaching=equality, name=f"{name}:{r.name}")
                )
        self.goals = [
            EachRobot(task=MoveToGoal(goal=_xy(r.goal), gain=goal_gain), robots=[i], name=f"goal:{r.name}")
            for i, r in enumerate(self.robots)
        ]
        # equality rows in by the motion below only let one pair's avoidance push a robot onto a third in a
        # crowd: the rows are decided again on the solved motion (Controller's activation_passes)
        passes = activation_passes if activation_passes is not None else (8 if equality else 1)
        self.controller = Controller(
            [top, self.goals], method=method, solver=solver, lb=lb, ub=ub, activation_passes=passes
        )
        self.solution: Solution | None = None  # the last step's

    @classmethod
    def from_env(cls, env: Any, **options: Any) -> IrsimController:
        """Every robot of ``env`` (an ``irsim`` environment), every obstacle of it, its step time."""
        options.setdefault("step_time", float(env.step_time))
        return cls(env.robot_list, env.obstacle_list, **options)

    @staticmethod
    def _polygon_of(obstacle: Any) -> Array | None:
        """The obstacle's vertices [m], ``(k, 2)``; ``None`` for a circle."""
        if getattr(obstacle, "shape", "circle") == "circle":
            return None
        v = np.asarray(obstacle.vertices, dtype=np.float64)  # IR-SIM: (2, k), in the world's frame
        return v.T if v.shape[0] == 2 else v

    def step(self, env: Any = None) -> dict[str, list[float]]:
        """Each robot's command ``[v, omega]`` [m/s, rad/s] for this step, by name (``env.step`` takes it)."""
        poses = robot_poses(self.robots)
        for task, r, pose in zip(self.goals, self.robots, poses):
            # the point ahead goes where it is when the centre is at the goal (IR-SIM judges arrival by the
            # centre); read every step: a robot's goal may change (IR-SIM goal lists)
            heading = np.array([math.cos(pose[2]), math.sin(pose[2])])
            task.task.goal = _xy(r.goal) + self.offset * heading
        if self.sensing == "lidar":
            self.scan.points = [
                lidar_points(r, pose, self.offset, self.cluster_gap) for r, pose in zip(self.robots, poses)
            ]
        team = TeamState.from_points([PointState.of(point, pose) for point, pose in zip(self.points, poses)])
        self.solution = self.controller.solve(team)  # its status names an unsettled activation, a saturation
        u = self.solution.u.reshape(-1, 2)
        return {
            name: [float(c) for c in point.command(pose, ui)]
            for name, point, pose, ui in zip(self.names, self.points, poses, u)
        }
