"""The IR-SIM world (``simulation.engine: irsim``): an IR-SIM environment steps the robots (the [irsim] extra).

IR-SIM owns the world — kinematics, collisions, arrival, each robot's goal, its
sensors — and the run reads it through its public objects only
(:mod:`hqp.integrations.irsim`): every step the robots' poses, their goals and, for
robots carrying a ``lidar2d``, their scans in the world's frame; the commands go to
``env.step`` as each robot's ``(v, ω)``. Its collision and arrival flags are the
trace's. IR-SIM's own sensors stand in for the kinematic world's: no vision errors,
no link delay.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..errors import HQPError
from ..integrations.irsim import kind_of, lidar_returns, open_world, robot_goals, robot_poses
from .base import Row, Sensed, World, register

Array = NDArray[np.float64]


@register("irsim")
class IrsimWorld(World):
    """An IR-SIM mission's world: the file it names, seeded (:class:`hqp.mission.irsim_schema.IrsimMissionSpec`).

    A mission with tasks (:class:`~hqp.mission.irsim_schema.IrsimTeamMissionSpec`) was made
    from the file and the world by the loader: its team must still be the world's robots.
    """

    timed = True
    judges = True

    def __init__(self, mission, seed: int) -> None:
        own = getattr(mission, "irsim", None) or mission  # the IR-SIM file as written
        self.env = open_world(own.simulation.world, seed)
        self.robots = list(self.env.robot_list)
        self.names = [str(r.name) for r in self.robots]
        self.radii = [float(r.radius) for r in self.robots]
        if mission.team is not None and self.names != mission.team.names():  # the file changed since the load
            self.close()
            raise HQPError(
                f"{own.simulation.world}: its robots are {self.names}, the mission was made for {mission.team.names()}"
            )
        self.dt = float(self.env.step_time)
        self.steps = round(own.simulation.duration / self.dt)
        # the controlled point ahead of each centre [m]: a diff robot's offset, an omni robot's centre
        self.ells = [own.controller.offset if kind_of(r) == "diff" else 0.0 for r in self.robots]
        self.scanning = any(getattr(r, "lidar", None) is not None for r in self.robots)
        self._poses = robot_poses(self.robots)
        self._commands = [np.zeros(2) for _ in self.robots]

    def sense(self, t: float) -> Sensed:
        poses = self._poses = robot_poses(self.robots)
        scans = [lidar_returns(r, pose) for r, pose in zip(self.robots, poses)] if self.scanning else None
        return Sensed(t, poses, scans=scans, goals=robot_goals(self.robots))

    def send(self, t: float, commands: list[Array], *, last: bool) -> None:
        # a diff robot's (v, ω); an omni robot's (f, l), an omni_angular's (f, l, 0)
        self._commands = [np.asarray(c, dtype=np.float64).reshape(-1) for c in commands]

    def row(self, t: float) -> Row:
        point = np.array(
            [
                [x + ell * math.cos(th), y + ell * math.sin(th)]
                for (x, y, th), ell in zip(self._poses.tolist(), self.ells)
            ]
        )
        # the trace's two command columns: (v, ω), or an omni robot's (f, l) (docs/irsim.md)
        executed = np.array([c[:2] for c in self._commands]).reshape(-1, 2)
        return Row(t, self._poses, point.reshape(-1, 2), executed)

    def advance(self, t: float) -> None:
        self.env.step({r.name: [float(c) for c in command] for r, command in zip(self.robots, self._commands)})

    def flags(self) -> tuple[list[str], list[str]]:
        arrived = [str(r.name) for r in self.robots if r.arrive]
        collided = [str(r.name) for r in self.robots if r.collision]
        return arrived, collided

    def close(self) -> None:
        env, self.env = self.env, None
        if env is not None:
            env.end(0)  # its logger's sinks now (collected later, inside another make, they deadlock loguru)
