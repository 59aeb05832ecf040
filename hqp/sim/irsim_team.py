"""An IR-SIM mission with tasks: the mission's tasks and supervisor drive the world's robots.

The loader made the mission a team mission (:class:`hqp.mission.irsim_schema.IrsimTeamMissionSpec`):
the world's robots are its team, its circles its obstacles. Each step reads every
robot's pose from IR-SIM, runs the supervisor and the coordination over the team
exactly as :class:`hqp.sim.team.TeamSimulation` does, and hands IR-SIM each robot's
``(v, ω)``; IR-SIM steps the world and sets its collision and arrival flags, which the
trace records. IR-SIM's own sensors stand in for ours: no vision errors, no link delay.
The run lasts ``simulation.duration``; IR-SIM's goals only mark arrivals.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..errors import HQPError
from ..mission.irsim_schema import IrsimTeamMissionSpec
from ..tasks import PointsClearance, PointState, Task, TeamState
from .irsim_run import IrsimTrace
from .team import TeamSimulation, goal_at


class IrsimTeamSimulation(TeamSimulation):
    """An IR-SIM mission with tasks, ready to run; ``coordination`` and ``solver`` override the file's."""

    def __init__(self, mission: IrsimTeamMissionSpec, **options) -> None:
        super().__init__(mission, **options)
        self.trace = IrsimTrace(names=self.names)
        #: per state, its LiDAR tasks (lidar_clearance, lidar_avoidance): the task, its cluster gap, its robots
        self.scans: dict[str, list[tuple[Task, float, set[int]]]] = {}
        for state, levels in self.tasks.items():
            for task in (t for level in levels for t in level):
                spec = mission.tasks.get(getattr(task, "name", None) or "")
                if isinstance(task, PointsClearance) and spec is not None:  # a LiDAR task (PointsAvoidance too)
                    members = set(range(len(self.names)) if spec.robots is None else map(self.names.index, spec.robots))
                    self.scans.setdefault(state, []).append((task, spec.cluster_gap, members))

    def run(
        self,
        progress: Callable[[float], None] | None = None,
        on_row: Callable[[IrsimTrace], None] | None = None,
    ) -> IrsimTrace:
        """Run the world; ``self.trace`` holds every complete step, also after an exception."""
        from ..integrations.irsim import import_irsim, lidar_points, robot_poses

        m = self.m
        irsim = import_irsim()
        world = m.irsim.simulation.world
        env = irsim.make(world, headless=True, display=False, seed=self.seed, log_level="WARNING")
        robots = env.robot_list
        if [r.name for r in robots] != self.names:  # the file changed since the mission was loaded
            raise HQPError(f"{world}: its robots are {[r.name for r in robots]}, the mission was made for {self.names}")
        trace = self.trace = IrsimTrace(names=self.names, radii=[float(r.radius) for r in robots])
        dt, steps = m.simulation.dt, m.simulation.steps
        state, entered = m.supervisor.initial, 0.0
        transitions, moving = self._plan()
        policy = m.coordination.on_solver_failure
        splits = np.cumsum(self.sizes)[:-1]
        commands = [np.zeros(size) for size in self.sizes]
        offset = m.team.robot.control_point.offset
        start = time.perf_counter()
        try:
            for k in range(steps + 1):
                t = k * dt
                poses = robot_poses(robots)
                tick = time.perf_counter()
                team = TeamState.from_points([PointState.of(cp, pose) for cp, pose in zip(self.cps, poses)])
                state, entered = self._supervise(t, state, entered, team, transitions, moving)
                for task, gap, members in self.scans.get(state, ()):  # what each robot senses this step
                    task.points = [
                        lidar_points(r, pose, offset, gap) if i in members else np.zeros((0, 2))
                        for i, (r, pose) in enumerate(zip(robots, poses))
                    ]
                u, active = self._decide(t, state, team, trace, policy)
                if u is not None:
                    commands = [cp.command(pose, ui) for cp, pose, ui in zip(self.cps, poses, np.split(u, splits))]
                elif policy == "zero":  # the solver failed: zero commands (hold: the last ones stay)
                    commands = [np.zeros(size) for size in self.sizes]
                trace.step_times.append(time.perf_counter() - tick)
                trace.flags(robots, t)
                trace.t.append(t)
                trace.pose.append(poses)
                trace.point.append(team.positions.copy())
                trace.command.append(np.array(commands))
                trace.state.append(state)
                trace.active.append(active)
                trace.goals.append({name: goal_at(m, name, t) for name in self.moving})
                if on_row is not None:
                    on_row(trace)
                if progress is not None:
                    progress(t / m.simulation.duration)
                if k == steps:
                    break
                tick = time.perf_counter()
                env.step({r.name: [float(c) for c in command] for r, command in zip(robots, commands)})
                trace.world_step_times.append(time.perf_counter() - tick)
        finally:
            trace.wall_time = time.perf_counter() - start
            env.end(0)  # its logger's sinks now (collected later, inside another make, they deadlock loguru)
        return trace
