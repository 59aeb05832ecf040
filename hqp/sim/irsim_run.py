"""An IR-SIM mission run (``simulation.engine: irsim``): IR-SIM steps the world, hqp drives its robots.

Each step: :class:`hqp.integrations.irsim.IrsimController` reads every robot's pose
and goal (and, with ``sensing: lidar``, its scan) and gives its ``(v, ω)``; IR-SIM
steps the world with them and sets its robots' collision and arrival flags, which the
run records. The run ends at ``simulation.duration`` or once every robot has arrived.
The trace is a team's (:class:`hqp.sim.team.TeamTrace`: one row per robot per step),
with the robots' radii, who collided and when each arrived.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..mission.irsim_schema import IrsimMissionSpec
from .team import TeamTrace


@dataclass
class IrsimTrace(TeamTrace):
    """A team's trace, plus what IR-SIM says of its robots."""

    radii: list[float] = field(default_factory=list)  #: each robot's body radius [m]
    collided: dict[str, float] = field(default_factory=dict)  #: robot -> first time it was in a collision [s]
    arrived: dict[str, float] = field(default_factory=dict)  #: robot -> time it arrived [s]
    #: per step, IR-SIM's own env.step (kinematics, collisions, arrival) [s], beside step_times (the controller's)
    world_step_times: list[float] = field(default_factory=list)

    def flags(self, robots: list, t: float) -> None:
        """Record IR-SIM's arrival and collision flags of ``robots`` at ``t`` [s] (the first time of each)."""
        for r in robots:
            if r.arrive and r.name not in self.arrived:
                self.arrived[r.name] = t
            if r.collision and r.name not in self.collided:
                self.collided[r.name] = t


class IrsimSimulation:
    """An IR-SIM mission ready to run; ``coordination`` and ``solver`` override the file's."""

    def __init__(
        self,
        mission: IrsimMissionSpec,
        *,
        seed: int | None = None,
        coordination: str | None = None,
        solver: str | None = None,
    ) -> None:
        from ..integrations.irsim import import_irsim

        try:
            import_irsim()
        except ModuleNotFoundError:
            raise InputError("an IR-SIM mission needs the 'irsim' extra: pip install 'hqp-control[irsim]'") from None
        self.m = mission
        self.method = coordination or mission.coordination.method
        if self.method not in ("hqp", "nsb", "strict"):
            raise InputError(
                f"an IR-SIM mission takes method hqp, nsb or strict, found {self.method!r} (--coordination)"
            )
        self.solver_name = solver if solver is not None else mission.coordination.solver
        self.seed = mission.simulation.seed if seed is None else seed
        self.trace = IrsimTrace(names=[])

    def run(
        self,
        progress: Callable[[float], None] | None = None,
        on_row: Callable[[IrsimTrace], None] | None = None,
    ) -> IrsimTrace:
        """Run the world; ``self.trace`` holds every complete step, also after an exception."""
        from ..integrations.irsim import IrsimController, import_irsim, robot_poses

        irsim = import_irsim()

        m, c = self.m, self.m.controller
        env = irsim.make(m.simulation.world, headless=True, display=False, seed=self.seed, log_level="WARNING")
        controller = IrsimController.from_env(
            env,
            sensing=c.sensing,
            offset=c.offset,
            margin=c.margin,
            gain=c.gain,
            goal_gain=c.goal_gain,
            cluster_gap=c.cluster_gap,
            activation_passes=c.activation_passes,
            method=self.method,
            solver=self.solver_name if self.method == "hqp" else None,
        )
        robots = env.robot_list
        trace = self.trace = IrsimTrace(names=[r.name for r in robots], radii=[float(r.radius) for r in robots])
        dt = float(env.step_time)
        steps = round(m.simulation.duration / dt)
        offset = c.offset
        start = time.perf_counter()
        try:
            for k in range(steps + 1):
                t = k * dt
                poses = robot_poses(robots)
                tick = time.perf_counter()
                commands = controller.step(env)
                step_time = time.perf_counter() - tick
                if "activation unsettled" in controller.solution.status:
                    trace.unsettled.append(t)
                trace.flags(robots, t)
                done = len(trace.arrived) == len(robots)
                trace.t.append(t)
                trace.pose.append(poses)
                trace.point.append(poses[:, :2] + offset * np.column_stack((np.cos(poses[:, 2]), np.sin(poses[:, 2]))))
                command = np.zeros((len(robots), 2)) if done else np.array([commands[r.name] for r in robots])
                trace.command.append(command)
                trace.state.append("arrived" if done else "go")
                trace.active.append(">".join(controller.controller.active[0] if controller.controller.active else []))
                trace.step_times.append(step_time)
                if on_row is not None:
                    on_row(trace)
                if progress is not None:
                    progress(t / m.simulation.duration)
                if done or k == steps:
                    break
                tick = time.perf_counter()
                env.step(commands)
                trace.world_step_times.append(time.perf_counter() - tick)
        finally:
            trace.wall_time = time.perf_counter() - start
            env.end(0)  # its logger's sinks now (collected later, inside another make, they deadlock loguru)
        return trace


def irsim_results(mission: IrsimMissionSpec, trace: IrsimTrace) -> dict:
    """``summary.json``'s ``result``: arrivals and collisions by IR-SIM's flags, the closest bodies [m]."""
    centres = np.array(trace.pose)[:, :, :2]
    radii = np.array(trace.radii)
    N = len(trace.names)
    result: dict = {"final_state": trace.state[-1], "robots": N}
    result.update(arrived=len(trace.arrived), collisions=len(trace.collided))
    result["goal_reached"] = len(trace.arrived) == N
    result["all_arrived_at"] = max(trace.arrived.values()) if len(trace.arrived) == N else None
    result["collided"] = dict(sorted(trace.collided.items()))
    result["activation_unsettled_steps"] = len(trace.unsettled)  # nsb, strict: Controller(activation_passes=...)
    if N > 1:
        gap = np.inf
        for step in centres:
            d = np.linalg.norm(step[:, None] - step[None], axis=2) - (radii[:, None] + radii[None])
            np.fill_diagonal(d, np.inf)
            gap = min(gap, float(d.min()))
        result["min_body_gap"] = gap  # between two robots' bodies (negative: they overlapped)
    cmd = np.abs(np.array(trace.command))
    result["max_v"] = float(cmd[:, :, 0].max())
    result["max_omega"] = float(cmd[:, :, 1].max())
    return result
