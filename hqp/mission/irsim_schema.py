"""A mission run in an IR-SIM world (``simulation.engine: irsim``): the robots and obstacles are the world's.

IR-SIM steps the world and keeps each robot's goal; hqp drives every robot with
:class:`hqp.integrations.irsim.IrsimController` (pair and obstacle clearance on top,
each robot's own goal below). The file names the world, the run's length, the
controller's distances and gains, and the method; it has no ``robot`` or ``team`` of
its own (docs/irsim.md).

Or the file gives ``tasks`` and a ``supervisor``, as a team mission does: they drive
the world's robots instead of the built-in hierarchy (:class:`IrsimTeamMissionSpec`,
which the loader makes from the file and the world).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from .fields import Name, NonNegative, Positive, Spec, Text
from .schema import MAX_CENTRAL as MAX_ROBOTS
from .schema import MissionSpec, OutputSpec, TeamSpec


class IrsimSimulationSpec(Spec):
    """The IR-SIM world and how long to run it (its step is the world's ``step_time``)."""

    engine: Literal["irsim"] = Field(description="irsim: the world below steps the robots")
    world: str = Field(description="the IR-SIM world file, relative to this mission file")
    duration: Positive = Field(description="at most this long [s]; the run ends earlier when every robot arrived")
    seed: int = Field(0, ge=0, description="IR-SIM's random seed (its random distributions)")


class IrsimControllerSpec(Spec):
    """hqp's hierarchy over the world's robots (hqp.integrations.irsim.IrsimController)."""

    sensing: Literal["world", "lidar"] = Field(
        "world", description="obstacles from the world's list, or only from each robot's LiDAR"
    )
    offset: Positive = Field(0.05, description="the controlled point ahead of each robot's centre [m]")
    margin: NonNegative = Field(0.05, description="the gap kept between bodies [m]")
    gain: Positive = Field(2.0, description="lambda of the clearance rows [1/s]")
    goal_gain: Positive = Field(1.0, description="Lambda of each robot's goal [1/s]")
    cluster_gap: Positive = Field(0.1, description="lidar: neighbouring returns closer than this are one cluster [m]")
    guidance: Literal["grid", "none"] = Field(
        "grid",
        description="grid: each goal followed down a navigation function of the static obstacles and grid maps "
        "(hqp.guidance; no local minima); none: straight at the goal",
    )
    lookahead: Positive = Field(0.5, description="grid guidance: how far down the path the goal task steers [m]")
    resolution: Positive | None = Field(
        None, description="grid guidance: the cell [m]; default half the smallest robot radius (at most 250 000 cells)"
    )
    pair_levels: Annotated[int, Field(ge=1, le=10)] | None = Field(
        None,
        description="the pair rows in this many levels by distance, closest first; default 3 for nsb and strict, "
        "1 for hqp",
    )
    passing: NonNegative | None = Field(
        None,
        description="close pairs pass on the right at this relative speed [m/s] (hqp.tasks.RobotPassing); "
        "default half the top speed; 0: none",
    )
    activation_passes: Annotated[int, Field(ge=1, le=100)] | None = Field(
        None,
        description="how often a step may decide the pair and point rows (Controller's activation_passes); "
        "default: 8 for nsb and strict, 1 for hqp (its rows are set-based, all kept)",
    )


class IrsimCoordinationSpec(Spec):
    """The method: hqp (set-based clearance rows), or nsb and strict (the paper's avoidance rows, Eq. 6)."""

    method: Literal["hqp", "nsb", "strict"] = "hqp"
    solver: str | None = Field(None, description="QP back-end (qpsolvers name)")


class IrsimMissionSpec(Spec):
    """A mission in an IR-SIM world."""

    name: Name = Field(description="the mission's name, used in outputs")
    description: Text = Field("", description="free text")
    simulation: IrsimSimulationSpec
    controller: IrsimControllerSpec = Field(
        default_factory=IrsimControllerSpec,
        description="the built-in hierarchy's; with tasks, only offset applies (the robots' control point)",
    )
    coordination: IrsimCoordinationSpec = Field(
        default_factory=IrsimCoordinationSpec,
        description="the method; with tasks, a team mission's coordination (every key of CoordinationSpec)",
    )
    tasks: dict | None = Field(
        None,
        description="a team mission's tasks (TaskSpec), on the world's robots by their IR-SIM names (robot_0, ...) "
        "and its obstacles by theirs (obstacle_1, ...; a circle's safe distance is from its centre, a polygon's or a "
        "line's from its edges); needs a supervisor",
    )
    supervisor: dict | None = Field(None, description="with tasks: a team mission's supervisor (SupervisorSpec)")
    outputs: OutputSpec = Field(default_factory=OutputSpec)

    @property
    def team(self) -> None:
        """No team of its own: the robots are the world's (the tools ask any mission)."""
        return None

    @property
    def robot(self) -> None:
        return None


class IrsimTeamSpec(TeamSpec):
    """The world's robots as a team: one robot is a team too (a file's team needs two)."""

    @model_validator(mode="after")
    def _one_way(self) -> IrsimTeamSpec:  # replaces TeamSpec's check of the same name
        if self.robots is None or not 1 <= len(self.robots) <= MAX_ROBOTS:
            raise ValueError(f"expected 1 to {MAX_ROBOTS} robots in the world")
        return self


class IrsimTeamMissionSpec(MissionSpec):
    """An IR-SIM mission with tasks: the team mission the loader makes of the file and the world.

    ``team`` holds the world's robots (names, poses, one template: the body-velocity
    point ``controller.offset`` ahead, the world's velocity range), ``world.obstacles``
    its obstacles (circles as points, polygons and lines by their vertices),
    ``simulation.dt`` its step; ``irsim`` is the file as written.
    """

    team: IrsimTeamSpec = Field(description="the world's robots")  # type: ignore[assignment]
    lidar_robots: list[str] = Field(default_factory=list, description="the robots that carry a lidar2d sensor")
    irsim: IrsimMissionSpec = Field(description="the IR-SIM mission file this was made from")
