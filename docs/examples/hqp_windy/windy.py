"""``engine: windy``: unicycle robots whose every step a constant wind adds to (``simulation.options.wind``).

The robots integrate their commanded ``(v, ω)`` exactly (arcs, :func:`hqp.robots.arc_step`),
saturated at the mission's ``v_max`` and ``omega_max``, and the wind moves them
``wind * dt`` more [m]. The controller senses the true poses. Nothing else moves.
"""

from __future__ import annotations

import numpy as np
from hqp.robots import arc_step
from pydantic import BaseModel, ConfigDict

from hqp.mission.robots import assemble
from hqp.worlds import Row, Sensed, World, register


class WindOptions(BaseModel):
    """``simulation.options`` of a windy mission."""

    model_config = ConfigDict(extra="forbid")
    wind: tuple[float, float] = (0.0, 0.0)  # [m/s]


@register("windy")
class WindyWorld(World):
    """The module docstring's world for ``mission`` (``robot:`` or ``team:``)."""

    Options = WindOptions

    def __init__(self, mission, seed: int) -> None:
        spec, members = mission.robot_members()
        self.names = [name for name, _ in members]
        self.radii = [spec.radius] * len(members)
        self.dt, self.steps = mission.simulation.dt, mission.simulation.steps
        self.points = [assemble(spec)[0] for _ in members]
        self.v_max, self.omega_max = spec.v_max, spec.omega_max
        self.wind = np.array(WindOptions.model_validate(mission.simulation.options).wind)
        self.poses = np.array([pose for _, pose in members], dtype=np.float64)
        self.commands = np.zeros((len(members), 2))

    def sense(self, t: float) -> Sensed:
        return Sensed(t, self.poses.copy())

    def send(self, t: float, commands, *, last: bool) -> None:
        v = np.clip([c[0] for c in commands], -self.v_max, self.v_max)
        w = np.clip([c[1] for c in commands], -self.omega_max, self.omega_max)
        self.commands = np.column_stack((v, w))

    def row(self, t: float) -> Row:
        points = np.array([cp.position(pose) for cp, pose in zip(self.points, self.poses)])
        return Row(t, self.poses.copy(), points, self.commands.copy())

    def advance(self, t: float) -> None:
        for i, (v, w) in enumerate(self.commands):
            self.poses[i] = arc_step(self.poses[i], v, w, self.dt)
            self.poses[i, :2] += self.wind * self.dt
