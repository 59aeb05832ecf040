"""A mission run in an IR-SIM world (``simulation.engine: irsim``): the robots and obstacles are the world's.

IR-SIM steps the world and keeps each robot's goal; hqp drives every robot with
:class:`hqp.integrations.irsim.IrsimController` (pair and obstacle clearance on top,
each robot's own goal below). The file names the world, the run's length, the
controller's distances and gains, and the method; it has no ``robot``, ``team``,
``tasks`` or ``supervisor`` of its own (docs/irsim.md).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from .fields import NonNegative, Positive, Spec
from .schema import OutputSpec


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

    name: str = Field(description="the mission's name, used in outputs")
    description: str = Field("", description="free text")
    simulation: IrsimSimulationSpec
    controller: IrsimControllerSpec = Field(default_factory=IrsimControllerSpec)
    coordination: IrsimCoordinationSpec = Field(default_factory=IrsimCoordinationSpec)
    outputs: OutputSpec = Field(default_factory=OutputSpec)

    @property
    def team(self) -> None:
        """No team of its own: the robots are the world's (the tools ask any mission)."""
        return None

    @property
    def robot(self) -> None:
        return None
