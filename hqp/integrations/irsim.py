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
from ..geometry import Circle, Geometry, PointSet, edges
from ..solution import Solution
from ..tasks import (
    Avoidance,
    Clearance,
    EachRobot,
    MoveToGoal,
    PointsAvoidance,
    PointsClearance,
    PointState,
    RobotAvoidance,
    RobotClearance,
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


def open_world(path: str, seed: int = 0) -> Any:
    """The IR-SIM environment of the world file ``path``, headless, seeded (end it with ``env.end(0)``)."""
    irsim = import_irsim()
    return irsim.make(path, headless=True, display=False, seed=seed, log_level="WARNING")


def read_world(path: str, seed: int = 0) -> tuple[list[dict], list[dict], float]:
    """What a mission may use of the IR-SIM world ``path`` (:func:`world_contents`) and its step [s]."""
    env = open_world(path, seed)
    try:
        robots, obstacles = world_contents(env)
        return robots, obstacles, float(env.step_time)
    finally:  # now, not when collected: IR-SIM's logger finalizer, run inside a later make, deadlocks in loguru
        env.end(0)


def robot_poses(robots: Sequence[Any]) -> Array:
    """The robots' poses ``(x, y, θ)`` [m, rad], ``(N, 3)``, from IR-SIM's ``state``."""
    return np.array([np.asarray(r.state, dtype=np.float64).reshape(-1)[:3] for r in robots])


def robot_goals(robots: Sequence[Any]) -> Array:
    """The robots' goals ``(x, y)`` [m], ``(N, 2)``, from IR-SIM's ``goal`` (read every step: a goal list moves on)."""
    return np.array([_xy(r.goal) for r in robots]).reshape(-1, 2)


def lidar_returns(robot: Any, pose: Array) -> Array:
    """The robot's LiDAR returns in the world frame [m], ``(k, 2)`` in scan order; none without a LiDAR."""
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
    return (rot @ np.asarray(local, dtype=np.float64)).T + sensor


def controlled_point(pose: Array, offset: float) -> Array:
    """The point ``offset`` [m] ahead of a pose's centre [m] (a body-velocity point's)."""
    x, y, th = (float(c) for c in pose[:3])
    return np.array([x + offset * math.cos(th), y + offset * math.sin(th)])


def lidar_points(robot: Any, pose: Array, offset: float, cluster_gap: float = 0.1) -> Array:
    """The robot's LiDAR returns in the world frame [m], the nearest of each cluster; none without a LiDAR.

    The returns (:func:`lidar_returns`) are grouped into runs of neighbouring beams
    ``cluster_gap`` [m] apart, and of each run the return nearest to the controlled point
    ``offset`` [m] ahead of the centre is kept, ``(k, 2)``.
    """
    returns = PointSet(lidar_returns(robot, pose))
    return returns.nearest_per_cluster(controlled_point(pose, offset), cluster_gap).points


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
        vertices = _polygon_of(o)
        if vertices is not None:
            entry.update(vertices=vertices.tolist(), closed=entry["shape"] != "linestring")
        obstacles.append(entry)
    return robots, obstacles


def obstacle_geometry(obstacle: Any) -> tuple[Geometry, float]:
    """An IR-SIM obstacle as ``(geometry, radius)``: a circle's centre and radius, a shape's edges and 0 [m].

    A circle is kept as its centre with the radius added to the safe distance (the
    distance is then from the centre, as for the paper's point obstacles).
    """
    vertices = _polygon_of(obstacle)
    if vertices is None:
        return Circle(_xy(obstacle.state)), float(obstacle.radius)
    return edges(vertices, closed=getattr(obstacle, "shape", "polygon") != "linestring"), 0.0


def _polygon_of(obstacle: Any) -> Array | None:
    """The obstacle's vertices [m], ``(k, 2)``; ``None`` for a circle."""
    if getattr(obstacle, "shape", "circle") == "circle":
        return None
    v = np.asarray(obstacle.vertices, dtype=np.float64)  # IR-SIM: (2, k), in the world's frame
    return v.T if v.shape[0] == 2 else v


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
        _check_options(robots, offset, margin, gain, goal_gain, step_time, sensing)
        self.sensing, self.cluster_gap, self.offset, self.margin, self.gain = sensing, cluster_gap, offset, margin, gain
        self.robots = list(robots)
        self.names = [r.name for r in self.robots]
        ranges = [tuple(np.asarray(v, dtype=np.float64).reshape(-1)[:2] for v in r.get_vel_range()) for r in robots]
        # u_i = (v_i, l w_i): J_p is a rotation, so Eq. (6)'s projections in u are the plane's (with
        # (v, w) an obstacle head-on left the goal's turn, cheap in that norm, and the robot rocked in place)
        self.points = [
            models.BodyVelocityPoint(
                offset=offset, v_max=float(max(-lo[0], hi[0])), omega_max=float(max(-lo[1], hi[1]))
            )
            for lo, hi in ranges
        ]
        scale = np.tile(np.array([1.0, offset]), len(ranges))  # the world's (v, w) range in u
        lb, ub = np.concatenate([lo for lo, _ in ranges]) * scale, np.concatenate([hi for _, hi in ranges]) * scale
        v_top = max(math.hypot(float(max(-lo[0], hi[0])), offset * float(max(-lo[1], hi[1]))) for lo, hi in ranges)
        self.radii = np.array([float(r.radius) for r in self.robots])
        # set-based rows for the cascade; for nsb and strict, the equality forms with the paper's rule (in only
        # closer than the detection distance while the motion below closes in), which Eq. (6) composes
        self.equality = method in ("nsb", "strict")
        # where a row comes in: a set-based row, once it can bind (slack before); an equality row asks
        # sigma -> d, so it pulls in from d to its detection distance: that band is the distance of one step
        # at full speed (a pair closes at twice a point's speed), no wider, so that no step jumps it
        self.ahead = v_top * step_time if self.equality else v_top / gain
        top = [self._between(), *self._sensed(obstacles)]
        self.goals = [
            EachRobot(task=MoveToGoal(goal=_xy(r.goal), gain=goal_gain), robots=[i], name=f"goal:{r.name}")
            for i, r in enumerate(self.robots)
        ]
        # equality rows in by the motion below only let one pair's avoidance push a robot onto a third in a
        # crowd: the rows are decided again on the solved motion (Controller's activation_passes)
        passes = activation_passes if activation_passes is not None else (8 if self.equality else 1)
        self.controller = Controller(
            [top, self.goals], method=method, solver=solver, lb=lb, ub=ub, activation_passes=passes
        )
        self.solution: Solution | None = None  # the last step's

    def _between(self) -> RobotAvoidance | RobotClearance:
        """Every pair's row: the bodies ``margin`` apart, in from one band ahead (a pair closes at twice the speed)."""
        pair = 2.0 * float(self.radii.max()) + 2.0 * self.offset + self.margin
        kind = RobotAvoidance if self.equality else RobotClearance
        return kind(safe_distance=pair, detection_distance=pair + 2.0 * self.ahead, gain=self.gain, name="robots")

    def _sensed(self, obstacles: Sequence[Any]) -> list:
        """The obstacles' rows per robot (the world's list), or the scan's (``sensing="lidar"``)."""
        #: the LiDAR's nearest returns per cluster, as rows (sensing='lidar'; world obstacles are then unknown)
        self.scan = (PointsAvoidance if self.equality else PointsClearance)(
            safe_distances=self.radii + self.offset + self.margin,
            within=float(self.radii.max()) + self.offset + self.margin + self.ahead,
            gain=self.gain,
            name="scan",
        )
        if self.sensing == "lidar":
            return [self.scan]
        rows = []
        for k, obstacle in enumerate(obstacles):
            name = getattr(obstacle, "name", str(k))
            geometry, radius = obstacle_geometry(obstacle)
            for i, r in enumerate(self.robots):
                d = radius + float(r.radius) + self.offset + self.margin
                if self.equality:
                    task = Avoidance(
                        geometry=geometry, safe_distance=d, detection_distance=d + self.ahead, gain=self.gain
                    )
                else:
                    task = Clearance(geometry=geometry, safe_distance=d, gain=self.gain)
                rows.append(
                    EachRobot(
                        task=task, robots=[i], within=d + self.ahead, approaching=self.equality, name=f"{name}:{r.name}"
                    )
                )
        return rows

    @classmethod
    def from_env(cls, env: Any, **options: Any) -> IrsimController:
        """Every robot of ``env`` (an ``irsim`` environment), every obstacle of it, its step time."""
        options.setdefault("step_time", float(env.step_time))
        return cls(env.robot_list, env.obstacle_list, **options)

    def step(self, env: Any = None) -> dict[str, list[float]]:
        """Each robot's command ``[v, omega]`` [m/s, rad/s] for this step, by name (``env.step`` takes it).

        Reads the robots' poses, goals and (``sensing="lidar"``) scans from their IR-SIM objects.
        """
        poses = robot_poses(self.robots)
        scans = [lidar_returns(r, pose) for r, pose in zip(self.robots, poses)] if self.sensing == "lidar" else None
        commands = self.commands(poses, robot_goals(self.robots), scans)
        return {name: [float(c) for c in command] for name, command in zip(self.names, commands)}

    def commands(self, poses: Array, goals: Array, scans: Sequence[Array] | None = None) -> list[Array]:
        """Each robot's ``(v, ω)`` [m/s, rad/s] from the poses ``(N, 3)``, goals ``(N, 2)`` and scans (world frame)."""
        for task, goal, pose in zip(self.goals, goals, poses):
            # the point ahead goes where it is when the centre is at the goal (IR-SIM judges arrival by the
            # centre); read every step: a robot's goal may change (IR-SIM goal lists)
            heading = np.array([math.cos(pose[2]), math.sin(pose[2])])
            task.task.goal = goal + self.offset * heading
        if self.sensing == "lidar":
            self.scan.points = [
                PointSet(scan).nearest_per_cluster(controlled_point(pose, self.offset), self.cluster_gap).points
                for scan, pose in zip(scans or [np.zeros((0, 2))] * len(poses), poses)
            ]
        team = TeamState.from_points([PointState.of(point, pose) for point, pose in zip(self.points, poses)])
        self.solution = self.controller.solve(team)  # solution.activation_unsettled, solution.saturated
        u = self.solution.u.reshape(-1, 2)
        return [point.command(pose, ui) for point, pose, ui in zip(self.points, poses, u)]


def _check_options(robots, offset, margin, gain, goal_gain, step_time, sensing) -> None:
    """:class:`IrsimController`'s arguments, each checked, or an :class:`~hqp.InputError` naming it."""
    if not robots:
        raise InputError("IrsimController: the world has no robot to control")
    if sensing not in ("world", "lidar"):
        raise InputError(f"IrsimController: sensing must be 'world' or 'lidar', got {sensing!r}")
    if sensing == "lidar" and not any(getattr(r, "lidar", None) is not None for r in robots):
        raise InputError("IrsimController: sensing='lidar' needs a robot with a lidar2d sensor in the world")
    if not offset > 0 or margin < 0 or not gain > 0 or not goal_gain > 0 or not step_time > 0:
        raise InputError(
            f"IrsimController: needs offset > 0, margin >= 0, gain > 0, goal_gain > 0, step_time > 0; got "
            f"offset={offset}, margin={margin}, gain={gain}, goal_gain={goal_gain}, step_time={step_time}"
        )
