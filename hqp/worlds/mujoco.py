"""The MuJoCo world (``simulation.engine: mujoco``): the robots, the ball and the field as rigid bodies.

The mission's robots are differential drives on wheels that grip the floor
(:mod:`hqp.worlds.mujoco_model`); the robot model a mission names turns each command into
wheel speeds — the unicycle's saturated and quantised ``(v, ω)`` through the drive's
wheel matrix, the differential drive's own wheel speeds (quantised, saturated) — and those
are the wheel servos' set points. Poses are read from the physics: slip, inertia, the
servos' lag and every contact are the physics', not a model's. A mission's vision frames
and radio link are the kinematic world's (:mod:`hqp.worlds.channels`).

What the kinematic world cannot show is reported in ``summary.json``'s ``world`` section
(:meth:`MujocoWorld.report`): each robot's wheel slip (the rim speed less the ground
speed under the wheel, longitudinal, and the body's sideways skid) and every contact
that began between a robot and something other than the floor. The physics is sampled
for them at every command arrival, vision frame and control step's end — and, while a robot is
within reach of the ball, at every physics step, so that a kick lasting a few milliseconds
is seen.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError, WorldError
from .ball import Ball
from .base import Row, World, register
from .channels import OverChannels, advance
from .mujoco_model import MujocoOptions, import_mujoco, label_of, options_of, robot_name, scene_xml

Array = NDArray[np.float64]

#: a robot-ball contact that begins by changing the ball's velocity by more than this [m/s] is a kick (the
#: kinematic world's threshold on the impact speed)
KICK_SPEED = 0.02
#: contact events kept in the summary (the count is whole)
MAX_EVENTS = 50
#: bodies overlapping by more than this at the start [m] are refused (a contact's resting depth is far less)
OVERLAP = 1e-3
#: a pair apart for less than this [s] is still in the same contact (a body resting on a wall flickers), and
#: never less than two control steps (the physics is sampled at least once a step)
REJOIN = 0.1


@register("mujoco")
class MujocoWorld(OverChannels, World):
    """The module docstring's world for a mission (``robot:`` or ``team:``), seeded (the vision and link draws)."""

    Options = MujocoOptions
    timed = True  # the physics' own step beside the controller's

    @staticmethod
    def start_problems(mission: Any) -> list[tuple[tuple, str]]:
        """Bodies that would start inside each other (robots, posts, walls, the field's sides, the ball), when loaded.

        Geometry only (no MuJoCo needed): ``hqp validate`` says it as ``hqp run`` would.
        A body cannot start overlapping another in physics, which would throw them apart.
        """
        options = MujocoOptions.model_validate(mission.simulation.options)
        spec, members = mission.robot_members()
        where = ("team",) if mission.team is not None else ("robot", "pose")
        R = spec.radius
        xy = np.array([pose[:2] for _, pose in members], dtype=np.float64)
        names = [name for name, _ in members]
        out = []

        def inside(depth: float, a: str, b: str, at: tuple = where) -> None:
            if depth > OVERLAP:
                out.append(
                    (
                        at,
                        f"{a} and {b} would start {1000 * depth:.1f} mm inside each other in the MuJoCo world "
                        "(bodies cannot start overlapping: the physics would throw them apart)",
                    )
                )

        for i in range(len(names)):
            for j in range(i + 1, len(names)):
                inside(2 * R - math.dist(xy[i], xy[j]), f"robots {names[i]!r}", repr(names[j]))
        for k, obstacle in enumerate(mission.world.obstacles):
            reach = R + (options.obstacle_radius if obstacle.center is not None else 0.005)
            for name, d in zip(names, obstacle.distances(xy)):
                inside(reach - float(d), f"robot {name!r}", f"obstacle {obstacle.name!r}", ("world", "obstacles", k))
        f = mission.world.field
        if f is not None:
            for name, (x, y) in zip(names, xy):
                gap = min(x - f.x_min, f.x_max - x, y - f.y_min, f.y_max - y)
                inside(R - gap, f"robot {name!r}", "a wall of the field", ("world", "field"))
        ball = mission.world.ball
        if ball is not None:
            for name, p in zip(names, xy):
                inside(R + ball.radius - math.dist(p, ball.position), f"robot {name!r}", "the ball", ("world", "ball"))
        return out

    @staticmethod
    def check(simulation: Any) -> None:
        """A ``ValueError`` unless the control step is a whole number of physics steps (when the file is loaded)."""
        timestep = MujocoOptions.model_validate(simulation.options).timestep
        substeps = round(simulation.dt / timestep)
        if substeps < 1 or abs(substeps * timestep - simulation.dt) > 1e-9 * simulation.dt:
            raise ValueError(
                f"options.timestep: expected dt ({simulation.dt:g} s) divided by a whole number, found {timestep:g} s"
            )

    def __init__(self, mission: Any, seed: int) -> None:
        mujoco = import_mujoco()
        self._mj = mujoco
        spec, _ = mission.robot_members()
        options = options_of(mission)
        members = self._robots(mission, seed)
        self.drive = self.models[0].drive
        if self.drive is None:
            where = "team.robot" if mission.team is not None else "robot"
            raise InputError(f"{where}.preset: a MuJoCo robot is built on a preset's wheels (khepera_ii), found none")
        self.timestep = options.timestep
        poses = [tuple(float(v) for v in pose) for _, pose in members]
        self.model = mujoco.MjModel.from_xml_string(scene_xml(mission, self.drive, poses, options))
        self.data = mujoco.MjData(self.model)
        self._index(mujoco)
        mujoco.mj_forward(self.model, self.data)
        self._physics_steps = 0
        self.poses = np.array(poses, dtype=np.float64)
        self._read_poses()
        self._ball_spec = mission.world.ball
        self._mouth = _mouth(mission.world)
        self._field = mission.world.field
        self.ball: Ball | None = None
        self.ball = None if self._ball_spec is None else self._ball_state()
        self.slip = _Slip(len(members), options.wheel_torque_max)
        self.contacts = _Contacts(self, mission)
        self._refuse_overlaps("team" if mission.team is not None else "robot.pose")
        self._channels(mission)
        self._reach_speed = 2.0 * spec.v_max  # [m/s] a robot's speed, with room for the servos' overshoot
        self._lag_ignored = spec.motor_time_constant is not None

    def _index(self, mujoco) -> None:
        """Where each robot's body, free joint, wheels and servos are in the model's arrays."""
        m, obj = self.model, mujoco.mjtObj
        models = [robot_name(k) for k in range(len(self.names))]
        self._body = np.array([mujoco.mj_name2id(m, obj.mjOBJ_BODY, name) for name in models])
        self._free_qvel = np.array([m.jnt_dofadr[mujoco.mj_name2id(m, obj.mjOBJ_JOINT, n)] for n in models])
        wheels = [[f"{n}/right", f"{n}/left"] for n in models]
        self._wheel_qvel = np.array(
            [[m.jnt_dofadr[mujoco.mj_name2id(m, obj.mjOBJ_JOINT, w)] for w in pair] for pair in wheels]
        )
        self._servo = np.array([[mujoco.mj_name2id(m, obj.mjOBJ_ACTUATOR, w) for w in pair] for pair in wheels])
        self._ball_body = mujoco.mj_name2id(m, obj.mjOBJ_BODY, "ball")
        self._ball_qvel = m.jnt_dofadr[mujoco.mj_name2id(m, obj.mjOBJ_JOINT, "ball")] if self._ball_body >= 0 else -1

    def _refuse_overlaps(self, where: str) -> None:
        """An :class:`~hqp.InputError` when bodies start inside each other (MuJoCo would throw them apart)."""
        contacts = self.contacts
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            a, b = contacts.owner[c.geom1], contacts.owner[c.geom2]
            if a != b and contacts.counts[c.geom1] and contacts.counts[c.geom2] and c.dist < -OVERLAP:
                raise InputError(
                    f"{where}: {contacts.labels[a]!r} and {contacts.labels[b]!r} would start {1000 * -c.dist:.1f} mm "
                    "inside each other in the MuJoCo world (bodies cannot start overlapping: the physics would throw "
                    "them apart)"
                )

    # -- the physics' state ---------------------------------------------------------------------
    def _read_poses(self) -> None:
        """The bodies' poses; the heading kept continuous (unwrapped) from the last one."""
        d = self.data
        xy = d.xpos[self._body, :2]
        R = d.xmat[self._body]
        yaw = np.arctan2(R[:, 3], R[:, 0])
        previous = self.poses[:, 2]
        heading = previous + (yaw - previous + np.pi) % (2 * np.pi) - np.pi
        self.poses = np.column_stack((xy, heading))

    def _body_velocity(self) -> tuple[Array, Array, Array]:
        """Each robot's forward and sideways speed [m/s] and yaw rate [rad/s]."""
        v = self.data.qvel
        idx = self._free_qvel
        vx, vy, wz = v[idx], v[idx + 1], v[idx + 5]  # a free joint: world linear, body angular
        c, s = np.cos(self.poses[:, 2]), np.sin(self.poses[:, 2])
        return vx * c + vy * s, -vx * s + vy * c, wz

    def _ball_state(self) -> Ball:
        """The ball as the supervisor's conditions read it (position, velocity, in the goal)."""
        spec, d = self._ball_spec, self.data
        position = d.xpos[self._ball_body, :2].copy()
        velocity = d.qvel[self._ball_qvel : self._ball_qvel + 2].copy()
        was_in = self.ball is not None and self.ball.in_goal
        ball = Ball(position, spec.radius, spec.rolling_deceleration, spec.restitution, velocity)
        f, mouth = self._field, self._mouth
        ball.in_goal = was_in or (
            f is not None and mouth is not None and position[0] > f.x_max and mouth[0] <= position[1] <= mouth[1]
        )
        return ball

    # -- the protocol ---------------------------------------------------------------------------
    def kicks(self) -> list[float]:
        return self.contacts.kicks

    def row(self, t: float) -> Row:
        point = np.array([cp.position(p) for cp, p in zip(self.control_points, self.poses)])
        forward, _, yaw_rate = self._body_velocity()
        return Row(
            t,
            self.poses.copy(),
            point,
            np.column_stack((forward, yaw_rate)),
            None if self.ball is None else self.ball.position.copy(),
        )

    def advance(self, t: float) -> None:
        advance(t, self.dt, self.vision, self.link, self._move)

    def _move(self, tau: float, h: float) -> None:
        """The physics over ``h`` [s] with each robot's command held: its wheel speeds the servos' set points."""
        self.data.ctrl[self._servo] = self._set_points()
        target = round((tau + h) / self.timestep)
        mujoco, m, d = self._mj, self.model, self.data
        if self._ball_within_reach(h):
            while self._physics_steps < target:
                mujoco.mj_step(m, d)
                self._physics_steps += 1
                self.contacts.sample(self._physics_steps * self.timestep)
        elif target > self._physics_steps:
            mujoco.mj_step(m, d, nstep=target - self._physics_steps)
            self._physics_steps = target
            self.contacts.sample(target * self.timestep)
        self._unstable()
        self._read_poses()
        if self.ball is not None:
            self.ball = self._ball_state()
        self.slip.sample(self)

    def _unstable(self) -> None:
        """A :class:`~hqp.WorldError` when MuJoCo met non-finite or huge values (it would reset the state, silently)."""
        warning, kinds = self.data.warning, self._mj.mjtWarning
        for kind, what in (
            (kinds.mjWARN_BADQACC, "accelerations"),
            (kinds.mjWARN_BADQVEL, "velocities"),
            (kinds.mjWARN_BADQPOS, "positions"),
        ):
            if warning[kind].number:
                by = self._physics_steps * self.timestep
                raise WorldError(
                    f"MuJoCo: the simulation went unstable (non-finite or huge {what} by t={by:.3f} s); "
                    f"a smaller simulation.options.timestep ({self.timestep:g} s), a softer wheel_gain or a lower "
                    "wheel_torque_max keeps it stable"
                )

    def _ball_within_reach(self, h: float) -> bool:
        """Whether a robot may touch the ball within ``h`` [s]: then the physics is sampled at every step.

        A kick lasts a few milliseconds, less than a chunk of steps; elsewhere nothing needs
        every step (a robot meeting a wall or a post stays in contact long enough to be seen).
        """
        if self.ball is None:
            return False
        speed = self._reach_speed + float(np.hypot(*self.ball.velocity))
        reach = self.radii[0] + self._ball_spec.radius + speed * h + 0.01
        return bool((np.hypot(*(self.poses[:, :2] - self.ball.position).T) < reach).any())

    def _set_points(self) -> Array:
        """``(N, 2)`` the wheel speeds the robots' commands ask for [rad/s], after the drive's unit and limit."""
        out = np.empty((len(self.models), 2))
        drive = self.drive
        for i, (model, command) in enumerate(zip(self.models, self.link.applied)):
            wheels = (
                model.wheels(command)
                if hasattr(model, "wheels")
                else drive.to_wheels(model.executed(self.poses[i], command))
            )
            out[i] = drive.applied(wheels)
        return out

    def report(self) -> dict:
        """The physics' own outputs: wheel slip per robot, the contacts that began, the set-up."""
        out = {
            "engine": "mujoco",
            "timestep": self.timestep,
            "physics_steps": self._physics_steps,
            "wheel_slip": self.slip.summary(self.names),
            **self.contacts.summary(),
        }
        if self._lag_ignored:
            out["motor_time_constant"] = "not used: the wheel servos' dynamics are the physics'"
        return out


def _mouth(world) -> tuple[float, float] | None:
    g = world.goal
    return None if g is None else (g.center[1] - g.width / 2, g.center[1] + g.width / 2)


class _Slip:
    """Each robot's wheels, sampled: slip [m/s] (largest, mean, the body's sideways skid) and motor torque.

    ``torque_limited`` is the share of samples at which a wheel's servo was at its torque
    limit: the motors, not the controller, set the motion then (a start, a push on a wall).
    """

    def __init__(self, n: int, torque_max: float) -> None:
        self.peak = np.zeros(n)
        self.total = np.zeros(n)
        self.skid = np.zeros(n)
        self.torque = np.zeros(n)
        self.limited = np.zeros(n)
        self.torque_max = torque_max
        self.samples = 0

    def sample(self, world: MujocoWorld) -> None:
        forward, sideways, yaw_rate = world._body_velocity()
        r, half = world.drive.wheel_radius, world.drive.wheelbase / 2
        rates = world.data.qvel[world._wheel_qvel]  # (N, 2) right, left [rad/s]
        ground = np.column_stack((forward + half * yaw_rate, forward - half * yaw_rate))
        slip = np.abs(r * rates - ground).max(axis=1)
        self.peak = np.maximum(self.peak, slip)
        self.total += slip
        self.skid = np.maximum(self.skid, np.abs(sideways))
        torque = np.abs(world.data.actuator_force[world._servo]).max(axis=1)  # (N,) the harder-working wheel
        self.torque = np.maximum(self.torque, torque)
        self.limited += torque >= (1.0 - 1e-6) * self.torque_max
        self.samples += 1

    def summary(self, names: list[str]) -> dict:
        n = max(self.samples, 1)
        return {
            name: {
                "max": float(p),
                "mean": float(t / n),
                "max_sideways": float(s),
                "max_torque": float(q),
                "torque_limited": float(k / n),
            }
            for name, p, t, s, q, k in zip(names, self.peak, self.total, self.skid, self.torque, self.limited)
        }


class _Contacts:
    """The contacts that began between a robot and anything but the floor, and the kicks among them.

    Every geom has an owner: a robot (ids ``0..N-1``, labelled with its mission name), the
    ball, or a static thing of the world (an obstacle, a wall); pairs are of owner ids, so
    that no name a mission gives can be mistaken for another.
    """

    def __init__(self, world: MujocoWorld, mission: Any) -> None:
        self.world = world
        m, mujoco = world.model, world._mj
        root = m.body_rootid
        robots = {int(b): k for k, b in enumerate(world._body)}
        self.labels: list[str] = list(world.names)
        self.ball = None
        if world._ball_body >= 0:
            self.ball = len(self.labels)
            self.labels.append("ball")
        owner = np.empty(m.ngeom, dtype=np.int64)
        ids: dict[str, int] = {}
        for g in range(m.ngeom):
            body = int(root[m.geom_bodyid[g]])
            if body in robots:
                owner[g] = robots[body]
            elif body == world._ball_body:
                owner[g] = self.ball
            else:
                label = label_of(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom {g}", mission)
                if label not in ids:
                    ids[label] = len(self.labels)
                    self.labels.append(label)
                owner[g] = ids[label]
        self.owner = owner
        floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self.counts = np.arange(m.ngeom) != floor  #: a geom whose contacts count (not the floor)
        self.robot_geom = owner < len(world.names)  #: a geom of a robot
        self.last_touch: dict[tuple[int, int], float] = {}  #: when each pair last touched [s]
        self.touching: set[tuple[int, int]] = set()  #: the pairs in contact at the last sample
        self.rejoin = max(REJOIN, 2 * world.dt)
        self.events: list[dict] = []
        self.count = 0
        self.collisions = 0  #: contacts begun between a robot and a robot, an obstacle or a wall
        self.kicks: list[float] = []
        self.ball_velocity = np.zeros(2)  #: the ball's at the last sample [m/s]

    def sample(self, t: float) -> None:
        d, owner = self.world.data, self.owner
        now: set[tuple[int, int]] = set()
        if d.ncon:
            geoms = d.contact.geom  # (ncon, 2), all at once: most are the floor's, dropped in numpy
            keep = self.counts[geoms[:, 0]] & self.counts[geoms[:, 1]] & (self.robot_geom[geoms].any(axis=1))
            for g1, g2 in geoms[keep]:
                a, b = int(owner[g1]), int(owner[g2])
                if a == b:
                    continue
                pair = (a, b) if a < b else (b, a)
                # new: not touching at the last sample, and apart for longer than a flicker
                if (
                    pair not in now
                    and pair not in self.touching
                    and t - self.last_touch.get(pair, -np.inf) > self.rejoin
                ):
                    self._began(t, pair)
                now.add(pair)
        for pair in now:
            self.last_touch[pair] = t
        self.touching = now
        if self.ball is not None:
            self.ball_velocity = self._ball_velocity().copy()  # before the next step: a kick's change

    def _began(self, t: float, pair: tuple[int, int]) -> None:
        self.count += 1
        with_ball = self.ball in pair
        self.collisions += not with_ball
        if len(self.events) < MAX_EVENTS:
            self.events.append({"t": round(t, 6), "between": [self.labels[k] for k in pair]})
        if with_ball and math.dist(self._ball_velocity(), self.ball_velocity) > KICK_SPEED:
            self.kicks.append(t)

    def _ball_velocity(self) -> Array:
        w = self.world
        return w.data.qvel[w._ball_qvel : w._ball_qvel + 2]

    def summary(self) -> dict:
        return {"contacts": self.count, "collisions": self.collisions, "contact_events": self.events}
