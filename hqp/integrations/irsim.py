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
from numpy.typing import ArrayLike, NDArray

from .. import robots as models
from ..controller import Controller
from ..errors import InputError
from ..geometry import Circle, Geometry, PointSet
from ..guidance import NavigationGrid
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
    RobotPassing,
    TeamState,
    VelocityClearance,
)
from .irsim_obstacles import Obstacles, nearest_per_sector, vertices_of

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


#: the IR-SIM kinematics hqp drives, and the control point of each (:func:`control_point`)
KINDS = ("diff", "omni", "omni_angular")


def kind_of(robot: Any) -> str:
    """An IR-SIM robot's kinematics name (``diff`` where it names none)."""
    return str(getattr(robot, "kinematics", None) or "diff")


def unsupported_kind(name: str, kind: str) -> str:
    """The message for a robot of a kinematics hqp does not drive."""
    if kind == "acker":
        return (
            f"robot {name!r} is an Ackermann robot (kinematics 'acker', command (v, steering)): hqp's IR-SIM "
            f"controller drives {', '.join(KINDS)} robots; give it kinematics diff, or drive it with IR-SIM's "
            "own behaviour"
        )
    return f"robot {name!r}: kinematics {kind!r} is not one hqp drives ({', '.join(KINDS)})"


def control_point(robot: Any, offset: float) -> tuple[Any, Array, Array, float]:
    r"""A robot's control point, its bounds on ``u`` and its offset :math:`\ell` [m], by its kinematics.

    ``diff``: :class:`hqp.robots.BodyVelocityPoint` ``offset`` ahead, ``u = (v, ℓω)``;
    ``omni`` and ``omni_angular``: :class:`hqp.robots.OmniPoint` at the centre, ``u`` the
    body-frame velocity (ℓ = 0). Else an :class:`~hqp.InputError` naming the kind.
    """
    kind = kind_of(robot)
    lo, hi = (np.asarray(v, dtype=np.float64).reshape(-1) for v in robot.get_vel_range())
    if kind == "diff":
        v_max, w_max = float(max(-lo[0], hi[0])), float(max(-lo[1], hi[1]))
        scale = np.array([1.0, offset])  # the world's (v, w) range in u
        return (
            models.BodyVelocityPoint(offset=offset, v_max=v_max, omega_max=w_max),
            lo[:2] * scale,
            hi[:2] * scale,
            offset,
        )
    if kind in ("omni", "omni_angular"):
        point = models.OmniPoint(
            forward_max=float(max(-lo[0], hi[0])), lateral_max=float(max(-lo[1], hi[1])), angular=kind == "omni_angular"
        )
        return point, lo[:2].copy(), hi[:2].copy(), 0.0
    raise InputError(unsupported_kind(str(robot.name), kind))


def world_contents(env: Any) -> tuple[list[dict], list[dict]]:
    """What a mission's tasks may use of an IR-SIM world: its robots and its obstacles, as plain data.

    Robots: ``name``, ``kinematics``, ``pose`` (x, y, θ) [m, rad], ``radius`` [m],
    ``v_max`` [m/s] and ``omega_max`` [rad/s] (the larger magnitude of each end of
    ``get_vel_range()``), ``lidar``. Obstacles in the way (not ``unobstructed``,
    :mod:`hqp.integrations.irsim_obstacles`): ``name``, ``shape`` (IR-SIM's),
    ``moves`` (not ``static``), ``center`` [m] (a circle's centroid, where IR-SIM places
    it) and ``radius`` [m]; a polygon or a line also ``vertices`` [m] and ``closed``.
    """
    robots = []
    for r in env.robot_list:
        low, high = (np.asarray(v, dtype=np.float64).reshape(-1)[:2] for v in r.get_vel_range())
        robots.append(
            {
                "name": str(r.name),
                "kinematics": kind_of(r),
                "pose": robot_poses([r])[0].tolist(),
                "radius": float(r.radius),
                "v_max": float(max(-low[0], high[0])),
                "omega_max": float(max(-low[1], high[1])),
                "lidar": getattr(r, "lidar", None) is not None,
            }
        )
    obstacles = []
    for o in env.obstacle_list:
        shape = str(getattr(o, "shape", "circle"))
        if getattr(o, "unobstructed", False):
            continue
        entry = {"name": str(o.name), "shape": shape, "moves": not bool(getattr(o, "static", True))}
        if shape != "map":
            entry.update(center=[float(c) for c in _xy(o.centroid)], radius=float(o.radius))
        if shape not in ("circle", "map"):
            entry.update(vertices=vertices_of(o).tolist(), closed=shape != "linestring")
        obstacles.append(entry)
    return robots, obstacles


def world_area(env: Any) -> tuple[Array, Array]:
    """The world's rectangle: its lower-left corner and its size [m] (from IR-SIM's ``get_map``)."""
    area = env.get_map()
    return np.asarray(area.world_offset, dtype=np.float64).reshape(2), np.array([float(area.width), float(area.height)])


class IrsimController:
    r"""One hierarchy over IR-SIM robots (module docstring); :meth:`step` gives ``{name: [v, omega]}``.

    After each :meth:`step`, ``solution`` is its hierarchy's :class:`hqp.Solution`.

    Args:
        robots, obstacles: IR-SIM's robot and obstacle objects (:meth:`from_env` takes the world's).
        offset: :math:`\ell`, the controlled point ahead of each diff robot's centre [m].
        margin: :math:`m`, the gap kept between bodies [m].
        gain: :math:`\lambda` of the pair and obstacle rows [1/s]; goal_gain: of each goal [1/s].
        method: ``"hqp"`` (set-based rows), ``"nsb"`` or ``"strict"`` (avoidance rows); solver: hqp's back-end.
        sensing: ``"world"`` (the obstacle list) or ``"lidar"`` (each robot's scan); cluster_gap: of the scan [m].
        step_time: the world's step [s] (:meth:`from_env`: ``env.step_time``), the avoidance rows' band.
        activation_passes: :class:`hqp.Controller`'s; default 8 for nsb and strict, 1 for hqp.
        guidance: ``"grid"`` (each goal followed down a navigation function of the static
            obstacles, :mod:`hqp.guidance`) or ``"none"`` (straight at the goal).
        lookahead: how far down the path the goal task steers [m].
        resolution: the guidance grid's cell [m] (``None``: half the smallest robot radius,
            coarser where the world would need over 250 000 cells).
        grid: IR-SIM's map of the world (``env.get_map()``): its grid maps' occupied cells.
        area: the world's rectangle ``(corner, size)`` [m] for the guidance grid
            (``None``: the robots', goals' and obstacles' bounding box, 1 m around).
        pair_levels: the pair rows in this many levels by distance, closest first
            (default 3 for nsb and strict, 1 for hqp, whose set-based rows need none).
        passing: [m/s] close pairs pass on the right at this relative speed, at the level
            above the goals (:class:`hqp.tasks.RobotPassing`); default half the
            top speed; 0: none.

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
        guidance: str = "grid",
        lookahead: float = 0.5,
        resolution: float | None = None,
        grid: Any = None,
        area: tuple[ArrayLike, ArrayLike] | None = None,
        pair_levels: int | None = None,
        passing: float | None = None,
    ) -> None:
        _check_options(robots, offset, margin, gain, goal_gain, step_time, sensing)
        self.sensing, self.cluster_gap, self.offset, self.margin, self.gain = sensing, cluster_gap, offset, margin, gain
        self.robots = list(robots)
        self.names = [r.name for r in self.robots]
        parts = [control_point(r, offset) for r in self.robots]
        self.points = [point for point, *_ in parts]
        self.ells = np.array([ell for *_, ell in parts])  # each robot's controlled point ahead of its centre [m]
        self.lb, self.ub = np.concatenate([lo for _, lo, _, _ in parts]), np.concatenate([hi for _, _, hi, _ in parts])
        v_top = float(np.max(np.hypot(np.maximum(-self.lb, self.ub)[0::2], np.maximum(-self.lb, self.ub)[1::2])))
        self.radii = np.array([float(r.radius) for r in self.robots])
        # set-based rows for the cascade; for nsb and strict, the equality forms with the paper's rule (in only
        # closer than the detection distance while the motion below closes in), which Eq. (6) composes
        self.equality = method in ("nsb", "strict")
        # where a row comes in: a set-based row, once it can bind (slack before); an equality row asks
        # sigma -> d, so it pulls in from d to its detection distance: that band is the distance of one step
        # at full speed (a pair closes at twice a point's speed), no wider, so that no step jumps it
        self.ahead = v_top * step_time if self.equality else v_top / gain
        self.v_top, self.step_time = v_top, step_time
        self.obstacles = Obstacles([] if sensing == "lidar" else obstacles, grid)
        self.goals = [
            EachRobot(task=MoveToGoal(goal=_xy(r.goal), gain=goal_gain), robots=[i], name=f"goal:{r.name}")
            for i, r in enumerate(self.robots)
        ]
        # equality rows in by the motion below only let one pair's avoidance push a robot onto a third in a
        # crowd: the rows are decided again on the solved motion (Controller's activation_passes)
        passes = activation_passes if activation_passes is not None else (8 if self.equality else 1)
        self.controller = Controller(
            self._stack(pair_levels, passing),
            method=method,
            solver=solver,
            lb=self.lb,
            ub=self.ub,
            activation_passes=passes,
        )
        self.lookahead, self.goal_gain = float(lookahead), goal_gain
        self._grid_options = (resolution, area) if guidance == "grid" else None
        self._settled: tuple[str, ...] = ()  # the moving obstacles standing still that the guidance plans round
        self.guide = self._guidance(guidance, resolution, area) if guidance == "grid" else None
        self.solution: Solution | None = None  # the last step's

    def _stack(self, pair_levels: int | None, passing: float | None) -> list[list]:
        """The levels: nobody touches, the pairs on their way in (nsb, strict), the rule of the road, the goals.

        Nobody touches: the closest pairs and the obstacles. Under nsb and strict the pairs on
        their way in come at the levels after the closest; then, for every method, the rule of
        the road: a projection alone jams a head-on crowd (every avoidance row cancels every
        goal), the cascade two-way traffic through a gap.
        """
        pairs = self._between(pair_levels if pair_levels is not None else (3 if self.equality else 1))
        stack = [[pairs[0], *self._sensed()], *([band] for band in pairs[1:])]
        speed = 0.5 * self.v_top if passing is None else passing
        if speed > 0:
            stack.append([self._passing(speed)])
        return [*stack, self.goals]

    def _between(self, levels: int) -> list[RobotAvoidance | RobotClearance]:
        """Every pair's rows: the bodies ``margin`` apart, in from one band ahead (a pair closes at twice the speed).

        A pair's distance is its bodies' (each robot's radius, ``RobotAvoidance.radii``). In
        ``levels`` tasks by distance, the closest first: under nsb a level's rows that
        cannot all be met share the miss, so the pairs nearest contact come before those
        still on their way in.
        """
        gap = 2.0 * float(self.ells.max()) + self.margin
        detection = gap + 2.0 * self.ahead
        kind = RobotAvoidance if self.equality else RobotClearance
        edges = [-math.inf, *(gap + (detection - gap) * k / levels for k in range(1, levels))]
        return [
            kind(
                safe_distance=gap,
                detection_distance=detection if k == levels - 1 else edges[k + 1],
                beyond=edges[k],
                radii=self.radii,
                gain=self.gain,
                name="robots" if levels == 1 else f"robots {k + 1}/{levels}",
            )
            for k in range(levels)
        ]

    def _passing(self, speed: float) -> RobotPassing:
        """Close pairs closing in pass on the right at ``speed`` [m/s] (:class:`hqp.tasks.RobotPassing`).

        Within one step at full speed of each other (a pair closes at twice a point's speed), whatever the
        method: a wider band (the set-based rows' is 2 v_max / gain) keeps fast pairs circling each other.
        """
        gap = 2.0 * float(self.ells.max()) + self.margin
        band = 2.0 * self.v_top * self.step_time
        return RobotPassing(
            safe_distance=gap, detection_distance=gap + band, radii=self.radii, speed=speed, name="passing"
        )

    def _points_task(self, name: str) -> PointsAvoidance | PointsClearance:
        """Per robot, rows to points it is given every step (a scan's returns, a grid map's cells)."""
        return (PointsAvoidance if self.equality else PointsClearance)(
            safe_distances=self.radii + self.ells + self.margin,
            within=float(self.radii.max()) + float(self.ells.max()) + self.margin + self.ahead,
            gain=self.gain,
            name=name,
        )

    def _sensed(self) -> list:
        """The obstacles' rows per robot (the world's list, its grid maps), or the scan's (``sensing="lidar"``)."""
        #: the LiDAR's nearest returns per cluster, as rows (sensing='lidar'; world obstacles are then unknown)
        self.scan = self._points_task("scan")
        #: a grid map's occupied cells near each robot, nearest per bearing, as rows
        self.map = self._points_task("map")
        if self.sensing == "lidar":
            return [self.scan]
        rows: list = [self.map] if self.obstacles.map_points.shape[0] else []
        for seen in self.obstacles.seen:
            # a moving obstacle closes at its own speed too: its band is as much wider (a robot that cannot
            # back up must start turning while the obstacle is still that far)
            # and a set-based row's gain is as much lower: the robot keeps away from it by the distance it covers,
            # not by a still obstacle's (a rate of gain (sigma - d) the obstacle's speed would eat up). An equality
            # row keeps its gain: sigma -> d is a pull as well as a push, slower only lets it pull longer
            reach = 1.0 + seen.speed / self.v_top
            ahead, gain = self.ahead * reach, self.gain if self.equality else self.gain / reach
            for i, r in enumerate(self.robots):
                d = seen.radius + float(r.radius) + float(self.ells[i]) + self.margin
                if self.equality:
                    task = Avoidance(geometry=seen.geometry, safe_distance=d, detection_distance=d + ahead, gain=gain)
                elif seen.moves and isinstance(seen.geometry, Circle):  # out of its way, not ahead of it
                    task = VelocityClearance(geometry=seen.geometry, safe_distance=d, gain=gain)
                else:
                    task = Clearance(geometry=seen.geometry, safe_distance=d, gain=gain)
                rows.append(
                    EachRobot(
                        task=task,
                        robots=[i],
                        within=d + ahead,
                        approaching=self.equality,
                        name=f"{seen.name}:{r.name}",
                    )
                )
        return rows

    def _guidance(self, guidance: str, resolution: float | None, area: tuple[ArrayLike, ArrayLike] | None, settled=()):
        """The navigation grid of the static obstacles (and ``settled``) and the grid maps, inflated by the reach."""
        static = self.obstacles.planned(settled)
        if not static and not self.obstacles.map_points.shape[0]:
            return None  # nothing fixed in the way: straight at the goal is the shortest path
        if area is None:
            corner, size = _bounding_area(self.robots, static, self.obstacles.map_points)
        else:
            corner, size = (np.asarray(a, dtype=np.float64).reshape(2) for a in area)
        cell = float(resolution) if resolution is not None else 0.5 * float(self.radii.min())
        cell = max(cell, math.sqrt(float(size[0] * size[1]) / 250_000.0))
        reach = float(self.radii.max()) + float(self.ells.max()) + self.margin
        return NavigationGrid(corner, size, cell, static, inflation=reach, occupied=self.obstacles.map_points)

    @classmethod
    def from_env(cls, env: Any, **options: Any) -> IrsimController:
        """Every robot of ``env`` (an ``irsim`` environment), every obstacle of it, its step time, its map."""
        options.setdefault("step_time", float(env.step_time))
        if any(str(getattr(o, "shape", "")) == "map" for o in env.obstacle_list):
            options.setdefault("grid", env.get_map())
        options.setdefault("area", world_area(env))
        return cls(env.robot_list, env.obstacle_list, **options)

    def step(self, env: Any = None) -> dict[str, list[float]]:
        """Each robot's command (``[v, ω]``; an omni robot's ``[f, l]``) for this step, by name (``env.step`` takes it).

        Reads the robots' poses, goals and (``sensing="lidar"``) scans from their IR-SIM objects.
        """
        poses = robot_poses(self.robots)
        scans = [lidar_returns(r, pose) for r, pose in zip(self.robots, poses)] if self.sensing == "lidar" else None
        commands = self.commands(poses, robot_goals(self.robots), scans)
        return {name: [float(c) for c in command] for name, command in zip(self.names, commands)}

    def commands(self, poses: Array, goals: Array, scans: Sequence[Array] | None = None) -> list[Array]:
        """Each robot's command from the poses ``(N, 3)``, goals ``(N, 2)`` and scans (world frame).

        Every step the moving obstacles are read again, a robot IR-SIM has stopped (its
        ``stop_flag``: ``collision_mode: stop``) is held still in the hierarchy (the others
        plan around it), and each goal task steers along its guidance.
        """
        self.obstacles.refresh()
        self._replan()
        self._hold_stopped()
        points = [point.position(pose) for point, pose in zip(self.points, poses)]
        for i, (task, goal, pose) in enumerate(zip(self.goals, goals, poses)):
            # the controlled point goes where it is when the centre is at the goal (IR-SIM judges arrival by the
            # centre); read every step: a robot's goal may change (IR-SIM goal lists)
            heading = np.array([math.cos(pose[2]), math.sin(pose[2])])
            task.task.goal = self._target(points[i], goal, self.ells[i] * heading)
        if self.sensing == "lidar":
            self.scan.points = [
                PointSet(scan).nearest_per_cluster(p, self.cluster_gap).points
                for scan, p in zip(scans or [np.zeros((0, 2))] * len(poses), points)
            ]
        elif self.obstacles.map_points.shape[0]:
            self.map.points = [nearest_per_sector(self.obstacles.map_points, p, self.map.within) for p in points]
        team = TeamState.from_points([PointState.of(point, pose) for point, pose in zip(self.points, poses)])
        self.solution = self.controller.solve(team)  # solution.activation_unsettled, solution.saturated
        u = self.solution.u.reshape(-1, 2)
        return [point.command(pose, ui) for point, pose, ui in zip(self.points, poses, u)]

    def _target(self, p: Array, goal: Array, shift: Array) -> Array:
        """Where the goal task pulls the point ``p``: ``goal + shift``, or along its path the path's length away.

        The path is the one to the robot's own goal (one navigation function per goal, whatever
        the heading does to the point's target ``goal + shift``).
        """
        final = goal + shift
        if self.guide is None or float(np.hypot(*(final - p))) <= self.lookahead:
            return final
        field = self.guide.field(goal)
        ahead = field.lookahead(p, self.lookahead)
        direction = ahead - p
        norm = float(np.hypot(*direction))
        if norm < 1e-9:
            return final
        # the pull of the goal task is gain x distance: the path's length keeps it, the lookahead turns it. Under
        # nsb and strict no further than the top speed asks: their saturation scales a robot's whole u (its
        # avoidance with it) by what its goal over-asks, and a 16 m/s pull left the avoidance 3 % of itself
        pull = max(field.to_goal(p), norm)
        if self.equality:
            pull = min(pull, max(self.v_top / self.goal_gain, norm))
        return p + direction / norm * pull

    def _replan(self) -> None:
        """The guidance made again when the moving obstacles standing still (for a second) are not those it knows.

        A moving obstacle that stops (a dash at its goal) is clutter from then on, with the
        local minima of clutter: planned round like a static one, until it moves again.
        """
        if self._grid_options is None:
            return
        settled = self.obstacles.settled(max(1, round(SETTLED / self.step_time)))
        names = tuple(s.name for s in settled)
        if names != self._settled:
            self._settled = names
            self.guide = self._guidance("grid", *self._grid_options, settled)

    def _hold_stopped(self) -> None:
        """A robot IR-SIM stopped gets ``u = 0`` as its bounds: the pair rows then see it as it is, still."""
        stopped = [bool(getattr(r, "stop_flag", False)) for r in self.robots]
        if not any(stopped):  # the usual step: the world's own bounds, already the controller's
            if self.controller.lb is not self.lb:
                self.controller.set_bounds(self.lb, self.ub)
            return
        held = np.repeat(stopped, 2)
        self.controller.set_bounds(np.where(held, 0.0, self.lb), np.where(held, 0.0, self.ub))


#: [s] a moving obstacle standing still this long is planned round by the guidance
SETTLED = 1.0


def _bounding_area(robots: Sequence[Any], static: Sequence[Geometry], extra: Array) -> tuple[Array, Array]:
    """The box of the robots, their goals, the obstacles and ``extra`` points, 1 m around [m]."""
    points = [robot_poses(robots)[:, :2], robot_goals(robots), extra.reshape(-1, 2)]
    for g in static:
        if isinstance(g, Circle):
            points.append(np.array([g.center - g.radius, g.center + g.radius]))
        else:
            points.append(g.vertices)
    every = np.vstack(points)
    low, high = every.min(axis=0) - 1.0, every.max(axis=0) + 1.0
    return low, high - low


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
