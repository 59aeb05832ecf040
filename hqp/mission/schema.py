"""The mission file format: pydantic models, SI units, unknown keys rejected.

The reference page ``docs/mission_reference.md`` is generated from these models
(``hqp schema``), and a test checks the committed page is what they generate.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Union

import numpy as np
from pydantic import (
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from ..geometry import Circle, Geometry, edges
from ..robots.models import ROBOT_MODELS
from ..solver import METHODS
from ..tasks.team import pattern
from .fields import Name, Names, NonNegative, Positive, Real, Spec, Text, Vec2
from .task_types import TASK_TYPES

#: coordination methods: the engine's (hqp.solver.METHODS) and the paper's literal schemes
COORDINATION_METHODS = (*METHODS, "layered", "motor_schema")

#: the longest run a mission file may ask for, in control steps
MAX_STEPS = 1e6
#: most vision frames in one control step (a shorter sensors.period is refused: the frames cost work)
MAX_FRAMES_PER_STEP = 100


# -- robot --------------------------------------------------------------------------------------
class ControlPointSpec(Spec):
    """What the hierarchy's ``u`` is (see docs/robots.md)."""

    type: Literal["holonomic", "offset", "body_velocity", "wheels"] = Field(
        "holonomic",
        description="holonomic: u = v_d of the axle midpoint, then a heading controller; "
        "offset: u = (v, omega) of a point ahead of the axle; body_velocity: the same point, u = (v, offset*omega), "
        "its velocity in the robot's frame (Eq. 6 then projects in the plane's metric); wheels: u = wheel speeds",
    )
    offset: NonNegative = Field(0.02, description="distance of the controlled point ahead of the axle [m]")
    heading_gain: Positive = Field(5.0, description="gain of the heading controller (holonomic) [1/s]")
    dead_speed: NonNegative = Field(
        1e-6,
        description="holonomic: desired speeds below this give a zero command, so the robot does not "
        "turn after measurement noise at rest [m/s]",
    )


class RobotBase(Spec):
    """A robot's model, control point and limits (a team's ``robot``: every member's)."""

    model: Literal[tuple(ROBOT_MODELS)] = Field(  # type: ignore[valid-type]
        "unicycle", description="the robot model the simulator integrates (robots/models.py)"
    )
    preset: Literal["khepera_ii"] | None = Field(None, description="wheel geometry and quantisation of a known robot")
    control_point: ControlPointSpec = Field(default_factory=ControlPointSpec)
    v_max: Positive = Field(description="linear speed saturation [m/s]")
    omega_max: Positive = Field(description="angular speed saturation [rad/s]")
    quantized: bool = Field(False, description="apply the preset's wheel-speed quantisation to the commands")
    radius: Positive = Field(0.04, description="radius of the robot's body, for contacts with the ball [m]")
    wheel_speed_max: Positive | None = Field(
        None, description="wheel-speed limit overriding the preset's [rad/s]; the bounds of wheels control"
    )
    motor_time_constant: Positive | None = Field(
        None, description="differential_drive: the wheels follow their command through a first-order lag [s]"
    )


class RobotSpec(RobotBase):
    """The robot, its control point and its limits."""

    pose: tuple[Real, Real, Real] = Field(description="initial pose (x [m], y [m], theta [rad])")


# -- team ---------------------------------------------------------------------------------------
#: the most robots a team may have (decentralised solving; a central one takes MAX_CENTRAL)
MAX_ROBOTS = 10_000
#: the most robots one central hierarchy takes: its team rows are dense (2N x n), 3.2 GB at 10 000 robots
MAX_CENTRAL = 1000


class MemberSpec(Spec):
    """One robot of a team, by name."""

    name: Name = Field(description="the name tasks and outputs use")
    pose: tuple[Real, Real, Real] = Field(description="initial pose (x [m], y [m], theta [rad])")


class PatternSpec(Spec):
    """Robots placed in a pattern, named r1 ... rN (see docs/teams.md)."""

    shape: Literal["polygon", "line", "grid"] = Field(
        description="polygon: a regular polygon, a side at the bottom; line: abreast, along y; "
        "grid: rows of ceil(sqrt(N)) robots"
    )
    size: Annotated[int, Field(ge=2, le=MAX_ROBOTS)] = Field(description="number of robots N")
    spacing: Positive = Field(description="polygon: side length; line, grid: distance between neighbours [m]")
    center: Vec2 = Field((0.0, 0.0), description="centre of the pattern [m]")
    heading: Real = Field(0.0, description="every robot's initial heading [rad]")

    def positions(self) -> list[tuple[float, float]]:
        """The robots' positions [m], r1 first."""
        return [(float(x), float(y)) for x, y in pattern(self.shape, self.size, self.spacing, self.center)]


class TeamSpec(Spec):
    """A team instead of one robot: the robot they all are, and where each starts."""

    robot: RobotBase = Field(description="every member's model, control point and limits")
    robots: list[MemberSpec] | None = Field(None, description="the members by name and pose")
    pattern: PatternSpec | None = Field(None, description="or: members generated in a pattern")

    @model_validator(mode="after")
    def _one_way(self) -> TeamSpec:
        if (self.robots is None) == (self.pattern is None):
            raise ValueError("expected exactly one of robots (a list) and pattern")
        if self.robots is not None and not 2 <= len(self.robots) <= MAX_ROBOTS:
            raise ValueError(f"expected 2 to {MAX_ROBOTS} robots, found {len(self.robots)}")
        return self

    def members(self) -> list[tuple[str, tuple[float, float, float]]]:
        """``(name, pose)`` of every robot, in order."""
        if self.robots is not None:
            return [(r.name, tuple(r.pose)) for r in self.robots]
        p = self.pattern
        return [(f"r{k + 1}", (x, y, p.heading)) for k, (x, y) in enumerate(p.positions())]

    def names(self) -> list[str]:
        return [name for name, _ in self.members()]


# -- world --------------------------------------------------------------------------------------
class ObstacleSpec(Spec):
    """An obstacle: a point (its tasks keep their distance from its centre), or a polygon or polyline (its edges)."""

    name: Name = Field(description="name the tasks refer to")
    center: Vec2 | None = Field(None, description="a point obstacle's position [m]")
    vertices: list[Vec2] | None = Field(
        None, description="or a polygon's vertices (3 or more), or a polyline's (closed: false; 2 vertices: a wall) [m]"
    )
    closed: bool | None = Field(
        None, description="vertices: a polygon, the last joined to the first (default: 3 or more)"
    )

    @model_validator(mode="after")
    def _point_or_shape(self) -> ObstacleSpec:
        if (self.center is None) == (self.vertices is None):
            raise ValueError("expected exactly one of center (a point) and vertices (a polygon or a polyline)")
        if self.vertices is None:
            if self.closed is not None:
                raise ValueError("closed applies to vertices, not to a point obstacle")
            return self
        closed = len(self.vertices) >= 3 if self.closed is None else self.closed
        if len(self.vertices) < (3 if closed else 2):
            kind = "a closed polygon needs 3" if closed else "a polyline needs 2"
            raise ValueError(f"{kind} vertices or more, found {len(self.vertices)}")
        return self

    @property
    def is_shape(self) -> bool:
        """A polygon or a polyline (its tasks keep their distance from its edges)."""
        return self.vertices is not None

    @property
    def is_closed(self) -> bool:
        """A polygon (closed) rather than a polyline."""
        return len(self.vertices or ()) >= 3 if self.closed is None else self.closed

    def geometry(self) -> Geometry:
        """The obstacle as :mod:`hqp.geometry` sees it: a point (a ``Circle`` of radius 0), or its edges."""
        if self.vertices is None:
            return Circle(self.center)
        return edges(self.vertices, self.is_closed)

    def distances(self, points: object) -> np.ndarray:
        """Each of ``points`` (..., 2) [m] from the obstacle [m]: from the centre, or signed from the edges."""
        return self.geometry().distances(points)


class FieldSpec(Spec):
    """The rectangular field [m]."""

    x_min: Real
    x_max: Real
    y_min: Real
    y_max: Real

    @model_validator(mode="after")
    def _ordered(self) -> FieldSpec:
        if self.x_min >= self.x_max or self.y_min >= self.y_max:
            raise ValueError("expected x_min < x_max and y_min < y_max")
        return self


class GoalSpec(Spec):
    """The goal mouth the ball must cross: a segment on the field's x_max wall [m]."""

    center: Vec2 = Field(description="centre of the goal mouth, the kick target [m]")
    width: Positive = Field(description="width of the mouth [m]")


class BallSpec(Spec):
    """A small rubber ball (see docs/missions.md for the model)."""

    position: Vec2 = Field(description="initial position [m]")
    radius: Positive = Field(0.02, description="[m]")
    rolling_deceleration: NonNegative = Field(0.15, description="rolling friction as a deceleration [m/s^2]")
    restitution: Annotated[float, Field(ge=0, le=1)] = Field(0.6, description="normal restitution of impacts")
    stopped_speed: Positive = Field(0.005, description="below this speed the ball counts as stopped [m/s]")
    walls: bool = Field(True, description="the field's sides are walls the ball bounces off (else it can leave)")


class WorldSpec(Spec):
    """Obstacles, field, goal mouth, ball, rest position."""

    obstacles: list[ObstacleSpec] = Field(default_factory=list)
    field: FieldSpec | None = None
    goal: GoalSpec | None = None
    ball: BallSpec | None = None
    rest: Vec2 | None = Field(None, description="rest position [m]")


# -- tasks ------------------------------------------------------------------------------------
# one module per task type in hqp/mission/task_types/, registered there
TaskSpec = Annotated[Union[tuple(TASK_TYPES.values())], Field(discriminator="type")]  # noqa: UP007


# -- coordination -------------------------------------------------------------------------------
class CoordinationSpec(Spec):
    """How the active tasks are composed."""

    method: Literal[COORDINATION_METHODS] = "nsb"  # type: ignore[valid-type]
    solver: str | None = Field(None, description="QP back-end (qpsolvers name) for hqp and weighted")
    alphas: Annotated[dict[Name, NonNegative], Names] = Field(
        default_factory=dict,
        description="the paper's alpha per task for motor_schema and weighted (default 1); weights, its old name, "
        "is read for one release (with a warning)",
    )
    scheme: Literal["motor_schema", "layered"] = Field(
        "motor_schema", description="for weighted: the weights of Eq. (9) each step, the alphas or one-hot"
    )
    fulfilled_tolerance: NonNegative = Field(
        0.002, description="layered: an obstacle task within this of its safe distance counts as fulfilled [m]"
    )
    recover: bool = Field(
        True,
        description="a QP the back-end misses is solved again (wider margins, other back-ends) and counted in "
        "summary.json; false: the miss is a failed step (to see a back-end as it is)",
    )
    activation_passes: Annotated[int, Field(ge=1, le=100)] = Field(
        1,
        description="nsb, strict, hqp: how often a step may decide the rows kept against the motion below (a "
        "team's pairs): 1 is the paper's rule, more re-decides them on the solved motion until none comes in; "
        "steps still taking rows at the last pass are counted in summary.json",
    )
    solving: Literal["central", "decentralised"] = Field(
        "central",
        description="a team's hierarchy: central (one hierarchy over every robot's inputs) or decentralised (each "
        "robot solves its own: its tasks, half of each pair row with the neighbours it senses, and its part of the "
        "team-wide levels composed once; docs/teams.md)",
    )
    on_solver_failure: Literal["stop", "hold", "zero"] = Field(
        "stop",
        description="a step whose stack no back-end could solve (after recovery): stop the run (everything "
        "so far is written, exit 1), hold the previous command, or command zero; hold and zero are counted "
        "in summary.json",
    )

    #: keys read under their new names, ``(old, new)``: the loader warns about them
    _renamed: tuple[tuple[str, str], ...] = PrivateAttr(())

    @model_validator(mode="wrap")
    @classmethod
    def _old_name(cls, data: object, handler) -> CoordinationSpec:
        """``weights`` (the old name of ``alphas``) is read as ``alphas``, and remembered for the warning."""
        renamed = isinstance(data, dict) and "weights" in data
        if renamed:
            if "alphas" in data:
                raise ValueError("expected alphas or weights (its old name), found both")
            data = {("alphas" if k == "weights" else k): v for k, v in data.items()}
        spec = handler(data)
        if renamed:
            spec._renamed = (("weights", "alphas"),)
        return spec

    @property
    def renamed(self) -> tuple[tuple[str, str], ...]:
        """The keys of the file read under their new names, ``(old, new)``."""
        return self._renamed

    @property
    def weights(self) -> dict[str, float]:
        """Deprecated name of :attr:`alphas`."""
        return self.alphas


# -- supervisor ---------------------------------------------------------------------------------
class ReachedSpec(Spec):
    """The controlled point is within tolerance of a move_to_goal task's target."""

    task: Name
    tolerance: Positive = Field(description="[m]")


class BallStoppedSpec(Spec):
    """The ball's speed is below the ball's stopped_speed."""


class Condition(Spec):
    """Exactly one of the keys."""

    reached: ReachedSpec | None = None
    timer: Positive | None = Field(None, description="seconds since the state was entered [s]")
    ball_in_goal: bool | None = None
    ball_out_of_field: bool | None = None
    ball_stopped: bool | None = None
    all: list[Condition] | None = None
    any: list[Condition] | None = None
    not_: Condition | None = Field(None, alias="not")

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    @model_validator(mode="after")
    def _exactly_one(self) -> Condition:
        given = [k for k in type(self).model_fields if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "expected exactly one of reached, timer, ball_in_goal, ball_out_of_field, ball_stopped, "
                f"all, any, not; found {len(given)}"
            )
        return self


class StateSpec(Spec):
    """A supervisor state: its stack of task names per priority level, gains overriding the tasks'."""

    stack: list[list[Name]] = Field(description="task names per priority level, highest first")
    gains: Annotated[dict[Name, Positive], Names] = Field(
        default_factory=dict, description="per-state gains by task name"
    )


class TransitionSpec(Spec):
    """Go from one state to another when the condition holds."""

    from_: Name = Field(alias="from")
    to: Name
    when: Condition

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


class SupervisorSpec(Spec):
    """A finite-state machine over stacks."""

    initial: Name
    states: Annotated[dict[Name, StateSpec], Names]
    transitions: list[TransitionSpec] = Field(default_factory=list)


# -- simulation and outputs ---------------------------------------------------------------------
class SensorSpec(Spec):
    """Vision: sampling period and bounded noise of the measured poses."""

    period: Positive | None = Field(None, description="sampling period [s]; none: every control step")
    position_noise: NonNegative = Field(0.0, description="bound of the uniform position error [m]")
    heading_noise: NonNegative = Field(0.0, description="bound of the uniform heading error [rad]")


class LinkSpec(Spec):
    """Radio link from controller to robot: most packets after delay, the rest later."""

    delay: NonNegative = Field(0.0, description="usual delay [s]")
    late_fraction: Annotated[float, Field(ge=0, le=1)] = Field(0.0, description="share of late packets")
    late_delay: NonNegative = Field(0.0, description="a late packet's extra delay is uniform in (0, late_delay] [s]")


class SimulationSpec(Spec):
    """Fixed control step, duration, seed."""

    engine: str = Field(
        "hqp",
        description="the world that steps the robots: hqp (our kinematic simulator), mujoco (rigid-body physics, "
        "the [mujoco] extra, docs/physics.md), irsim (an IR-SIM mission, docs/irsim.md), or a world a plug-in adds "
        "(docs/architecture.md)",
    )
    dt: Positive = Field(description="control step [s]")
    duration: Positive = Field(description="a whole number of control steps [s]")
    seed: Annotated[int, Field(ge=0)] = 0
    sensors: SensorSpec = Field(default_factory=SensorSpec)
    link: LinkSpec = Field(default_factory=LinkSpec)
    options: dict[str, object] = Field(
        default_factory=dict, description="the settings of the engine's world, as its Options model reads them"
    )

    @model_validator(mode="after")
    def _within_the_run(self) -> SimulationSpec:
        """A vision period and a link delay the run can see: frames at most MAX_FRAMES_PER_STEP a step."""
        period = self.sensors.period
        if period is not None and period < self.dt / MAX_FRAMES_PER_STEP:
            raise ValueError(
                f"sensors.period: expected at least dt / {MAX_FRAMES_PER_STEP} = {self.dt / MAX_FRAMES_PER_STEP:g} s "
                f"(at most {MAX_FRAMES_PER_STEP} vision frames a control step), found {period:g} s"
            )
        if period is not None and period > self.duration:
            raise ValueError(f"sensors.period: expected at most the duration, {self.duration:g} s, found {period:g} s")
        longest = self.link.delay + self.link.late_delay
        if longest > self.duration:
            raise ValueError(
                f"link: a packet may take delay + late_delay = {longest:g} s, longer than the mission "
                f"({self.duration:g} s): no command would arrive"
            )
        return self

    @model_validator(mode="after")
    def _world_options(self) -> SimulationSpec:
        from ..worlds.base import world_class

        world = world_class(self.engine)
        model = getattr(world, "Options", None)
        if model is None:
            if self.options:
                raise ValueError(f"engine {self.engine} takes no options, found {sorted(self.options)}")
            return self
        try:
            model.model_validate(self.options)
        except ValidationError as err:
            first = err.errors()[0]
            where = ".".join(str(p) for p in first["loc"])
            raise ValueError(f"options.{where}: {first['msg']}") from None
        check = getattr(world, "check", None)
        if check is not None:
            check(self)
        return self

    @field_validator("engine")
    @classmethod
    def _known_engine(cls, engine: str) -> str:
        from ..worlds.base import engines

        if engine == "irsim":
            raise ValueError("an IR-SIM mission names its world file: simulation: {engine: irsim, world: FILE}")
        known = [e for e in engines() if e != "irsim"]
        if engine not in known:
            raise ValueError(f"expected one of {', '.join(known)} (or irsim, with its world file), found {engine!r}")
        return engine

    @field_validator("duration")
    @classmethod
    def _whole_steps(cls, duration: float, info: ValidationInfo) -> float:
        dt = info.data.get("dt")
        if dt is None:  # dt itself is invalid: reported on its own
            return duration
        if dt > duration:
            raise ValueError(f"expected duration >= dt = {dt} s, found {duration} s")
        steps = duration / dt
        if steps > MAX_STEPS:
            raise ValueError(f"expected at most {MAX_STEPS:.0e} steps of dt = {dt} s, found {steps:.3g}")
        if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
            lower, upper = math.floor(steps) * dt, math.ceil(steps) * dt
            raise ValueError(
                f"expected a whole number of steps of dt = {dt} s, found {duration} s ({steps:.6g} steps); "
                f"use {lower:.6g} or {upper:.6g}"
            )
        return duration

    @property
    def steps(self) -> int:
        """Number of control steps after the first (the run has ``steps + 1`` rows, t = 0 to duration)."""
        return round(self.duration / self.dt)


class OutputSpec(Spec):
    """What ``hqp run`` writes besides trajectory.csv and summary.json."""

    figures: bool = True
    animation: bool = False
    goal_tolerance: Positive = Field(0.01, description="the summary's goal_reached: final error below this [m]")


class MissionSpec(Spec):
    """A mission file."""

    name: Name = Field(description="the mission's name, used in outputs")
    description: Text = Field("", description="free text")
    robot: RobotSpec | None = Field(None, description="the robot (or: team)")
    team: TeamSpec | None = Field(None, description="a team of robots instead of one (see docs/teams.md)")
    world: WorldSpec = Field(default_factory=WorldSpec, description="obstacles, field, goal, ball")
    tasks: Annotated[dict[Name, TaskSpec], Names] = Field(
        description="the tasks by name; the supervisor's stacks refer to them"
    )
    coordination: CoordinationSpec = Field(default_factory=CoordinationSpec, description="how tasks are composed")
    supervisor: SupervisorSpec = Field(description="the finite-state machine over stacks")
    simulation: SimulationSpec = Field(description="step, duration, seed, sensors, link")
    outputs: OutputSpec = Field(default_factory=OutputSpec, description="what hqp run writes")

    @model_validator(mode="after")
    def _robot_or_team(self) -> MissionSpec:
        if (self.robot is None) == (self.team is None):
            raise ValueError("expected exactly one of robot (one robot) and team (several)")
        return self

    @property
    def vehicle(self) -> RobotBase:
        """The robot spec: the mission's robot, or the one every member of its team is."""
        return self.robot if self.robot is not None else self.team.robot

    def safe_distances(self) -> dict[str, float]:
        """Per named obstacle, the largest safe distance a task of the mission keeps from it [m]."""
        safe: dict[str, float] = {}
        for spec in self.tasks.values():
            kept = spec.keeps_from()
            if kept is not None:
                safe[kept[0]] = max(safe.get(kept[0], 0.0), kept[1])
        return safe

    def robot_members(self) -> tuple[RobotBase, list[tuple[str, tuple[float, float, float]]]]:
        """The robot spec and ``(name, pose)`` of every robot: one robot is a team of one, named ``robot``."""
        if self.robot is not None:
            return self.robot, [("robot", tuple(self.robot.pose))]
        return self.team.robot, self.team.members()
