r"""The MuJoCo model of a mission (MJCF, generated): Khepera-like differential drives, the field, obstacles, a ball.

Each robot is a free body — a cylinder chassis of the mission's ``radius``, two hinge
wheels of the drive's radius :math:`r` on an axle of the drive's wheelbase :math:`b`,
and two frictionless casters, fore and aft — with a **velocity servo** on each wheel:
torque :math:`\tau = k_v(\omega_\mathrm{cmd} - \dot q)`, clipped at
``wheel_torque_max``. The wheels grip the floor with Coulomb friction (``floor_friction``),
so a command asking more than the grip gives slip, and a robot pushing a wall stalls.

The field's sides are walls, open over the goal mouth, behind which a pocket holds the
ball; a point obstacle is a post of ``obstacle_radius``, a polygon or polyline one wall per
edge. The ball is a free sphere; its rolling friction is set so that it decelerates at
the mission's ``rolling_deceleration`` (a solid sphere rolling: :math:`a = \mu_r g / (1.4\,r)`)
and its contact damping so that a head-on bounce keeps about the mission's
``restitution`` of its speed (a damped spring: :math:`e = \exp(-\zeta\pi/\sqrt{1-\zeta^2})`, with a time
constant of 10 ms, five physics steps or more: shorter and lightly damped, the contact gains energy and
the ball leaves the floor; measured, 0.6 asked gives 0.55, ``tests/test_mujoco_world.py``).

Numbers marked *assumed* in :class:`MujocoOptions` are ours: the paper gives none.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat

from ..errors import InputError

#: gravity [m/s^2]
GRAVITY = 9.81
#: the chassis' height [m] (the Khepera II is about 3 cm tall)
CHASSIS_HEIGHT = 0.03
#: a wheel's width [m]
WHEEL_WIDTH = 0.003
#: a caster's radius [m]
CASTER_RADIUS = 0.003


class MujocoOptions(BaseModel):
    """The settings of a MuJoCo world, a mission's simulation.options (SI units; every one has a default)."""

    model_config = ConfigDict(extra="forbid")

    timestep: PositiveFloat = Field(
        0.002, description="the physics step [s]; the control step is a whole number of them"
    )
    integrator: Literal["implicitfast", "implicit", "Euler", "RK4"] = Field(
        "implicitfast", description="MuJoCo's integrator (implicitfast: stable with stiff velocity servos)"
    )
    floor_friction: PositiveFloat = Field(0.8, description="wheel-floor Coulomb friction coefficient (assumed)")
    robot_mass: PositiveFloat = Field(0.08, description="each robot's mass [kg] (the Khepera II's 80 g)")
    wheel_gain: PositiveFloat = Field(5e-4, description="each wheel servo's k_v [N m s/rad] (assumed)")
    wheel_torque_max: PositiveFloat = Field(1e-3, description="each wheel's torque limit [N m] (assumed)")
    ball_mass: PositiveFloat = Field(0.02, description="the ball's mass [kg] (assumed)")
    obstacle_radius: PositiveFloat = Field(0.02, description="a point obstacle's post radius [m] (assumed)")
    wall_height: PositiveFloat = Field(0.05, description="the field's walls and the obstacles' height [m]")


def options_of(mission: Any) -> MujocoOptions:
    """The mission's ``simulation.options`` as :class:`MujocoOptions` (checked when the file was loaded)."""
    return MujocoOptions.model_validate(mission.simulation.options)


def import_mujoco():
    """``mujoco``, with offscreen rendering through EGL where no display is set (before its first import).

    MuJoCo refuses an unknown ``MUJOCO_GL`` when it is imported: that is said as bad input.
    """
    if "DISPLAY" not in os.environ:
        os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco
    except RuntimeError as exc:
        if "MUJOCO_GL" not in str(exc):
            raise
        raise InputError(
            f"MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}: MuJoCo takes egl, osmesa, glfw or disable ({exc})"
        ) from None
    return mujoco


def _attrs(**values: Any) -> dict[str, str]:
    return {
        key: " ".join(f"{v:.9g}" for v in value) if isinstance(value, tuple) else str(value)
        for key, value in values.items()
    }


def _sub(parent: ET.Element, tag: str, **values: Any) -> ET.Element:
    return ET.SubElement(parent, tag, _attrs(**values))


def damping_ratio(restitution: float) -> float:
    r"""The contact damping ratio :math:`\zeta` of a damped spring that bounces back ``restitution`` of its speed."""
    if restitution <= 0.0:
        return 1.0
    log = math.log(min(restitution, 0.99))
    return -log / math.sqrt(math.pi**2 + log * log)


def scene_xml(mission: Any, drive: Any, poses: list[tuple[float, float, float]], options: MujocoOptions) -> str:
    """The MJCF of ``mission`` with one robot per pose ``(x, y, theta)``, each on ``drive``'s wheels."""
    root = ET.Element("mujoco", model=mission.name)
    # impratio > 1: friction stiffer than the normal force's softness (less creep of the wheels on the floor)
    _sub(
        root,
        "option",
        timestep=options.timestep,
        integrator=options.integrator,
        gravity=(0.0, 0.0, -GRAVITY),
        impratio=10,
    )
    visual = _sub(root, "visual")
    _sub(visual, "global", offwidth=800, offheight=600)
    _sub(visual, "headlight", ambient=(0.3, 0.3, 0.3), diffuse=(0.3, 0.3, 0.3), specular=(0.0, 0.0, 0.0))
    assets = _sub(root, "asset")
    # 10 cm squares on the floor: the scale in a rendered frame
    _sub(
        assets,
        "texture",
        name="grid",
        type="2d",
        builtin="checker",
        width=64,
        height=64,
        rgb1=(0.82, 0.82, 0.8),
        rgb2=(0.74, 0.74, 0.72),
    )
    _sub(assets, "material", name="floor", texture="grid", texrepeat=(5, 5), texuniform="true", reflectance=0.0)
    world = _sub(root, "worldbody")
    _sub(world, "light", pos=(0.5, 0.0, 3.0), dir=(0.0, 0.0, -1.0), directional="true", diffuse=(0.5, 0.5, 0.5))
    _sub(
        world,
        "geom",
        name="floor",
        type="plane",
        size=(0.0, 0.0, 0.05),
        material="floor",
        friction=(options.floor_friction, 0.005, 0.0001),
    )
    _field(world, mission, options)
    _obstacles(world, mission, options)
    actuators = _sub(root, "actuator")
    spec, _ = mission.robot_members()
    for k, pose in enumerate(poses):
        _robot(world, actuators, robot_name(k), pose, spec.radius, drive, options)
    if mission.world.ball is not None:
        _ball(world, mission.world.ball, options)
    return ET.tostring(root, encoding="unicode")


def robot_name(k: int) -> str:
    """The model's name of robot ``k``'s body and free joint (its wheel joints and servos: ``/right``, ``/left``).

    By index, not by the mission's names: those may be anything printable, and two of them
    (``a`` and ``a/right``) must not make one name twice in the model.
    """
    return f"robot{k}"


def label_of(geom: str, mission: Any) -> str:
    """What a static geom of the model is, for a contact event: ``obstacle 'NAME'``, a wall of the field, the goal."""
    if geom.startswith("obstacle"):
        k = int(geom.removeprefix("obstacle").split("/")[0])
        return f"obstacle {mission.world.obstacles[k].name!r}"
    if geom.startswith("wall_"):
        return f"the field's {geom.removeprefix('wall_').replace('_', ' ')} wall"
    if geom.startswith("goal_"):
        return "the goal's pocket"
    return geom


def _field(world: ET.Element, mission: Any, options: MujocoOptions) -> None:
    """Walls on the field's four sides (open over the goal mouth on ``x_max``, a pocket behind it)."""
    f = mission.world.field
    if f is None:
        return
    t, h = 0.01, options.wall_height
    cx, cy = (f.x_min + f.x_max) / 2, (f.y_min + f.y_max) / 2
    half_x, half_y = (f.x_max - f.x_min) / 2 + t, (f.y_max - f.y_min) / 2 + t
    walls = [
        ("wall_south", (cx, f.y_min - t, h / 2), (half_x, t, h / 2)),
        ("wall_north", (cx, f.y_max + t, h / 2), (half_x, t, h / 2)),
        ("wall_west", (f.x_min - t, cy, h / 2), (t, half_y, h / 2)),
    ]
    goal = mission.world.goal
    if goal is None:
        walls.append(("wall_east", (f.x_max + t, cy, h / 2), (t, half_y, h / 2)))
    else:
        low, high = goal.center[1] - goal.width / 2, goal.center[1] + goal.width / 2
        for name, a, b in (("wall_east_low", f.y_min - t, low), ("wall_east_high", high, f.y_max + t)):
            if b > a:
                walls.append((name, (f.x_max + t, (a + b) / 2, h / 2), (t, (b - a) / 2, h / 2)))
        depth = 0.1  # the pocket behind the mouth [m]
        walls += [
            ("goal_back", (f.x_max + depth + t, goal.center[1], h / 2), (t, goal.width / 2 + 2 * t, h / 2)),
            ("goal_low", (f.x_max + depth / 2, low - t, h / 2), (depth / 2 + t, t, h / 2)),
            ("goal_high", (f.x_max + depth / 2, high + t, h / 2), (depth / 2 + t, t, h / 2)),
        ]
    for name, pos, size in walls:
        _sub(world, "geom", name=name, type="box", pos=pos, size=size, rgba=(0.55, 0.55, 0.6, 1.0))


def _obstacles(world: ET.Element, mission: Any, options: MujocoOptions) -> None:
    h = options.wall_height
    for k, obstacle in enumerate(mission.world.obstacles):
        if obstacle.center is not None:
            x, y = obstacle.center
            _sub(
                world,
                "geom",
                name=f"obstacle{k}",
                type="cylinder",
                pos=(x, y, h / 2),
                size=(options.obstacle_radius, h / 2),
                rgba=(0.35, 0.35, 0.35, 1.0),
            )
            continue
        vertices = list(obstacle.vertices)
        closed = len(vertices) >= 3 if obstacle.closed is None else obstacle.closed
        edges = list(zip(vertices, vertices[1:] + vertices[:1] if closed else vertices[1:]))
        for i, ((x0, y0), (x1, y1)) in enumerate(edges):
            length = math.hypot(x1 - x0, y1 - y0)
            _sub(
                world,
                "geom",
                name=f"obstacle{k}/{i}",
                type="box",
                pos=((x0 + x1) / 2, (y0 + y1) / 2, h / 2),
                size=(length / 2, 0.005, h / 2),
                euler=(0.0, 0.0, math.atan2(y1 - y0, x1 - x0)),
                rgba=(0.35, 0.35, 0.35, 1.0),
            )


def _robot(world, actuators, name: str, pose, radius: float, drive, options: MujocoOptions) -> None:
    """One robot: the body frame on the axle's middle, ``x`` forward, wheels at ``y = -b/2`` (right) and ``+b/2``."""
    r, b = drive.wheel_radius, drive.wheelbase
    x, y, theta = pose
    wheel_mass = 0.05 * options.robot_mass
    body = _sub(world, "body", name=name, pos=(x, y, r), euler=(0.0, 0.0, theta))
    _sub(body, "freejoint", name=name)
    bottom = 0.25 * r  # the chassis' underside above the floor [m]
    _sub(
        body,
        "geom",
        name=f"{name}/chassis",
        type="cylinder",
        pos=(0.0, 0.0, bottom - r + CHASSIS_HEIGHT / 2),
        size=(radius, CHASSIS_HEIGHT / 2),
        mass=options.robot_mass - 2 * wheel_mass,
        rgba=(0.2, 0.45, 0.85, 1.0),
    )
    _sub(
        body,
        "geom",
        name=f"{name}/nose",
        type="box",
        pos=(0.7 * radius, 0.0, bottom - r + CHASSIS_HEIGHT + 0.001),
        size=(0.25 * radius, 0.004, 0.001),
        mass=0.0,
        rgba=(1.0, 0.8, 0.1, 1.0),
        contype=0,
        conaffinity=0,
    )
    for side, sx in (("front", 0.7), ("back", -0.7)):
        _sub(
            body,
            "geom",
            name=f"{name}/caster_{side}",
            type="sphere",
            size=CASTER_RADIUS,
            mass=0.0,
            pos=(sx * radius, 0.0, CASTER_RADIUS - r),
            condim=1,
            priority=2,
            rgba=(0.1, 0.1, 0.1, 1.0),
        )
    for side, sy in (("right", -1.0), ("left", 1.0)):
        _wheel(body, actuators, f"{name}/{side}", (0.0, sy * b / 2, 0.0), r, wheel_mass, options)


def _wheel(body, actuators, name: str, pos, r: float, mass: float, options: MujocoOptions) -> None:
    """A wheel on a hinge about the body's ``y`` at ``pos``, and its velocity servo (joint and servo named ``name``).

    The tyre touches the floor at one point (a sphere of the wheel's radius; the cylinder is
    drawn): a cylinder's contact is its two rim edges, which scrub when the robot turns (16 %
    of the yaw rate lost, measured). Its contact is stiff (two physics steps, critically
    damped): with MuJoCo's default softness the wheel crept on the floor and the robot
    overshot its speed by half at every start.
    """
    wheel = _sub(body, "body", name=f"{name}/wheel", pos=pos)
    _sub(wheel, "joint", name=name, type="hinge", axis=(0.0, 1.0, 0.0), damping=0.0)
    grip = (options.floor_friction, 0.005, 0.0001)
    _sub(
        wheel,
        "geom",
        name=f"{name}/tyre",
        type="sphere",
        size=r,
        mass=mass,
        condim=3,
        priority=1,
        friction=grip,
        solref=(2 * options.timestep, 1.0),
        rgba=(0.1, 0.1, 0.1, 0.0),
    )
    _sub(
        wheel,
        "geom",
        name=f"{name}/drawn",
        type="cylinder",
        size=(r, WHEEL_WIDTH / 2),
        euler=(90.0, 0.0, 0.0),
        mass=0.0,
        contype=0,
        conaffinity=0,
        rgba=(0.1, 0.1, 0.1, 1.0),
    )
    torque = options.wheel_torque_max
    _sub(
        actuators,
        "velocity",
        name=name,
        joint=name,
        kv=options.wheel_gain,
        forcelimited="true",
        forcerange=(-torque, torque),
    )


def _ball(world, ball, options: MujocoOptions) -> None:
    x, y = ball.position
    rolling = ball.rolling_deceleration * 1.4 * ball.radius / GRAVITY  # [m]: decelerates at rolling_deceleration
    body = _sub(world, "body", name="ball", pos=(x, y, ball.radius))
    _sub(body, "freejoint", name="ball")
    _sub(
        body,
        "geom",
        name="ball",
        type="sphere",
        size=ball.radius,
        mass=options.ball_mass,
        condim=6,
        friction=(0.5, 0.005, rolling),
        solref=(max(0.01, 5 * options.timestep), damping_ratio(ball.restitution)),
        priority=1,
        rgba=(0.9, 0.2, 0.1, 1.0),
    )
