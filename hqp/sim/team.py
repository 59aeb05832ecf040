"""The simulator for team missions: N robots, one supervisor, one hierarchy on the team's stacked points.

Each control step: the controller reads every robot's (sampled, noisy) pose, the
supervisor picks the team's state, that state's stack — team tasks on
:class:`hqp.tasks.TeamState`, single-robot tasks given to each robot
(:class:`hqp.tasks.EachRobot`) — is composed into the team's ``u`` (each robot's
inputs side by side), each robot's control point turns its part into that robot's
command, and each command travels over its own link (the usual delay, late packets
drawn per robot) to its robot. Between steps every robot integrates its own model
exactly, piecewise between its commands' arrivals. The robots do not touch: the
simulator has no contacts, the tasks keep them apart.

Everything random draws from one ``numpy.random.Generator`` seeded by the mission,
in a fixed order per step (a frame's errors, an ``(N, 3)`` array; the link's
``(N,)`` late draws, then their ``(N,)`` delays), so a file and a seed give the same
run, byte for byte.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..errors import HQPError
from ..mission.schema import Condition, MissionSpec
from ..mission.task_types import member_indices
from ..tasks import EachRobot, PointState, Task, TeamState
from .robot_models import assemble
from .runner import RunFailed, Simulation, coordinator_for, run_settings

Array = NDArray[np.float64]


@dataclass
class TeamTrace:
    """What happened, one entry per control step, each an array over the robots (true poses, applied commands).

    An entry is appended whole at the end of its step, so a stopped run leaves lists of one length.
    """

    names: list[str]
    t: list[float] = field(default_factory=list)
    pose: list[Array] = field(default_factory=list)  # (N, 3) [m, m, rad]
    point: list[Array] = field(default_factory=list)  # (N, 2) the controlled points [m]
    command: list[Array] = field(default_factory=list)  # (N, 2) applied (v, omega) [m/s, rad/s]
    state: list[str] = field(default_factory=list)
    active: list[str] = field(default_factory=list)
    #: per step, per barycenter task of the mission, where its goal was [m] (it may move)
    goals: list[dict[str, Array]] = field(default_factory=list)
    step_times: list[float] = field(default_factory=list)  # controller wall time per step [s]
    wall_time: float = 0.0
    recoveries: list[tuple[float, str]] = field(default_factory=list)
    failures: list[tuple[float, str]] = field(default_factory=list)
    #: (t, scale) for each step whose u was scaled so that the fastest robot keeps its speed limit
    saturated: list[tuple[float, float]] = field(default_factory=list)
    #: times of the steps whose activation still took rows at the last pass (coordination.activation_passes)
    unsettled: list[float] = field(default_factory=list)


def build_team_task(mission: MissionSpec, name: str, gain: float | None) -> Task:
    """Task ``name`` on the team: a team task as it is, a single-robot task on each robot it names."""
    spec = mission.tasks[name]
    task = spec.build(mission, name=name, gain=gain)
    if spec.team_only:
        return task
    return EachRobot(task=task, robots=member_indices(mission, spec.robots), name=name)


def goal_at(mission: MissionSpec, name: str, t: float) -> Array:
    """Where task ``name`` (barycenter or move_to_goal) is heading at ``t`` [s] [m]."""
    spec = mission.tasks[name]
    return spec.goal_at(t) if spec.type == "barycenter" else spec.goal_point(mission, None)


def goal_error(mission: MissionSpec, name: str, points: Array, t: float) -> float:
    """A barycenter's distance to its goal at ``t``, or the farthest robot's from a move_to_goal's target [m]."""
    spec = mission.tasks[name]
    idx = member_indices(mission, spec.robots)
    p = points if idx is None else points[idx]
    if spec.type == "barycenter":
        return float(np.hypot(*(p.mean(axis=0) - goal_at(mission, name, t))))
    return float(np.max(np.linalg.norm(p - goal_at(mission, name, t), axis=1)))


class TeamSimulation:
    """A team mission ready to run; ``coordination`` and ``solver`` override the file's."""

    def __init__(
        self,
        mission: MissionSpec,
        *,
        seed: int | None = None,
        coordination: str | None = None,
        solver: str | None = None,
    ) -> None:
        if mission.team is None:
            raise HQPError("TeamSimulation needs a team mission (team:, not robot:)")
        self.m = mission
        self.method, self.solver_name, self.seed = run_settings(mission, seed, coordination, solver)
        self.rng = np.random.default_rng(self.seed)
        members = mission.team.members()
        self.names = [name for name, _ in members]
        self.start = np.array([pose for _, pose in members], dtype=np.float64)
        parts = [assemble(mission.team.robot) for _ in members]
        self.cps = [cp for cp, _ in parts]
        self.models = [model for _, model in parts]
        bounds = [cp.bounds() for cp in self.cps]
        self.lb = np.concatenate([b[0] for b in bounds])
        self.ub = np.concatenate([b[1] for b in bounds])
        self.sizes = [b[0].size for b in bounds]
        self.tasks = {
            state: [[build_team_task(mission, name, spec.gains.get(name)) for name in level] for level in spec.stack]
            for state, spec in mission.supervisor.states.items()
        }
        self.coordinator = coordinator_for(mission, self.tasks, self.method, self.solver_name, self.lb, self.ub)
        # the barycenter tasks whose goal moves, by name
        self.moving = {n: t for n, t in mission.tasks.items() if t.type == "barycenter" and t.velocity is not None}
        # holonomic points have no bounds on u (lb, ub are infinite): a robot's speed limit would clip
        # its own desired velocity only, and the team's tasks would lose their directions; the team's u
        # is scaled instead, by the paper's saturation, so that the fastest robot is at v_max
        holonomic = mission.team.robot.control_point.type == "holonomic"
        self.speed_limit = mission.team.robot.v_max if holonomic else None
        self.trace = TeamTrace(self.names)

    def _team_scale(self, u: Array) -> float:
        """The largest ``s <= 1`` with every robot's ``||s u_i|| <= v_max`` (holonomic points, 2 inputs each)."""
        fastest = float(np.max(np.hypot(u[0::2], u[1::2])))
        return 1.0 if fastest <= self.speed_limit else self.speed_limit / fastest

    # -- the supervisor -------------------------------------------------------------------------
    def _holds(self, c: Condition, ctx: dict) -> bool:
        if c.reached is not None:
            return goal_error(self.m, c.reached.task, ctx["points"], ctx["t"]) <= c.reached.tolerance
        if c.timer is not None:
            return ctx["t"] - ctx["entered"] >= c.timer - 1e-12
        if c.all is not None:
            return all(self._holds(s, ctx) for s in c.all)
        if c.any is not None:
            return any(self._holds(s, ctx) for s in c.any)
        if c.not_ is not None:
            return not self._holds(c.not_, ctx)
        raise HQPError("a team mission has no ball: ball conditions do not apply")  # the loader refuses them

    def _plan(self) -> tuple[dict[str, list], dict[str, list]]:
        """The supervisor's transitions by the state they leave, and per state its tasks whose goal moves."""
        transitions: dict[str, list] = {}
        for tr in self.m.supervisor.transitions:
            transitions.setdefault(tr.from_, []).append(tr)
        moving = {
            s: [
                (task, self.moving[task.name])
                for level in self.tasks[s]
                for task in level
                if getattr(task, "name", None) in self.moving
            ]
            for s in self.tasks
        }
        return transitions, moving

    def _supervise(
        self, t: float, state: str, entered: float, team: TeamState, transitions: dict, moving: dict
    ) -> tuple[str, float]:
        """The state after this step's first transition that holds (and when it was entered); its goals moved."""
        leaving = transitions.get(state)
        if leaving:
            ctx = {"t": t, "entered": entered, "points": team.positions}
            for tr in leaving:
                if self._holds(tr.when, ctx):
                    state, entered = tr.to, t
                    break
        for task, spec in moving[state]:
            task.goal = spec.goal_at(t)
        return state, entered

    def _decide(self, t: float, state: str, team: TeamState, trace: TeamTrace, policy: str) -> tuple[Array | None, str]:
        """The team's ``u`` this step and the tasks in; ``None`` when the solver failed.

        A failed step follows ``coordination.on_solver_failure`` (``policy``): stop (raise
        :class:`RunFailed`) here; hold the last commands or command zero, the caller's.
        Recoveries, unsettled activations and the team's saturation are recorded in ``trace``.
        """
        try:
            decision = self.coordinator.decide(state, team)
        except HQPError as exc:
            if policy == "stop":
                raise RunFailed(t, str(exc), trace) from exc
            trace.failures.append((t, str(exc)))
            return None, f"({policy}: solver failed)"
        if decision.recovered:
            trace.recoveries += [(t, str(r)) for r in decision.recovered]
        if decision.unsettled:
            trace.unsettled.append(t)
        u = decision.u
        if self.speed_limit is not None:  # the team's saturation, as the paper's for one robot
            scale = self._team_scale(u)
            if scale < 1.0:
                u = scale * u
                trace.saturated.append((t, scale))
        return u, ">".join(decision.active)

    # -- the loop -------------------------------------------------------------------------------
    def run(
        self,
        progress: Callable[[float], None] | None = None,
        on_row: Callable[[TeamTrace], None] | None = None,
    ) -> TeamTrace:
        """Simulate the mission; ``self.trace`` holds every complete step, also after an exception.

        As :meth:`hqp.sim.Simulation.run`: ``on_row`` after each step, ``progress``
        with the share done, a step that cannot be solved follows
        ``coordination.on_solver_failure``.
        """
        m, sim = self.m, self.m.simulation
        dt, steps, N = sim.dt, sim.steps, len(self.names)
        states = [model.initial(pose) for model, pose in zip(self.models, self.start)]
        poses = np.array([model.pose(s) for model, s in zip(self.models, states)])
        state, entered = m.supervisor.initial, 0.0
        trace = self.trace = TeamTrace(self.names)
        noise = sim.sensors
        period = noise.period
        policy = m.coordination.on_solver_failure
        bound = np.array([noise.position_noise, noise.position_noise, noise.heading_noise])
        exact = not bound.any()

        def measure() -> Array:
            """A vision frame: every robot's true pose with bounded uniform errors (one (N, 3) draw)."""
            return poses.copy() if exact else poses + self.rng.uniform(-bound, bound, size=(N, 3))

        measured = poses.copy()
        next_frame = 0.0
        queues: list[list[tuple[float, Array]]] = [[] for _ in range(N)]
        applied = [np.zeros(size) for size in self.sizes]
        commands = [np.zeros(size) for size in self.sizes]
        splits = np.cumsum(self.sizes)[:-1]
        transitions, moving = self._plan()
        link = sim.link
        start = time.perf_counter()
        try:
            for k in range(steps + 1):
                t = k * dt
                if period is None:
                    measured = measure()
                while period is not None and next_frame <= t + 1e-12:
                    measured = measure()
                    next_frame += period
                tick = time.perf_counter()
                team = TeamState.from_points([PointState.of(cp, pose) for cp, pose in zip(self.cps, measured)])
                state, entered = self._supervise(t, state, entered, team, transitions, moving)
                u, active = self._decide(t, state, team, trace, policy)
                if u is not None:
                    commands = [cp.command(pose, ui) for cp, pose, ui in zip(self.cps, measured, np.split(u, splits))]
                elif policy == "zero":  # the solver failed: zero commands (hold: the last ones stay)
                    commands = [np.zeros(size) for size in self.sizes]
                step_time = time.perf_counter() - tick
                # each robot's link: the usual delay, a share of packets later (drawn per robot)
                delays = np.full(N, link.delay)
                if link.late_fraction:
                    late = self.rng.random(N) < link.late_fraction
                    delays += late * link.late_delay * (1.0 - self.rng.random(N))
                for queue, delay, command in zip(queues, delays, commands):
                    queue.append((t + float(delay), command))
                row_pose = poses.copy()
                row_point = np.array([cp.position(p) for cp, p in zip(self.cps, poses)])
                if k < steps:
                    applied = [Simulation._arrived(q, t, a) for q, a in zip(queues, applied)]
                row_command = np.array([model.executed(s, a) for model, s, a in zip(self.models, states, applied)])
                if k < steps:
                    # integrate to t + dt, each robot between its commands' arrivals, pausing at vision frames
                    tau = t
                    while tau < t + dt - 1e-12:
                        frame = period is not None and tau + 1e-12 < next_frame < t + dt - 1e-12
                        end = next_frame if frame else t + dt
                        for i, model in enumerate(self.models):
                            states[i], applied[i] = _advance(model, states[i], queues[i], applied[i], tau, end)
                        poses = np.array([model.pose(s) for model, s in zip(self.models, states)])
                        tau = end
                        if frame:
                            measured = measure()
                            next_frame += period
                trace.t.append(t)
                trace.pose.append(row_pose)
                trace.point.append(row_point)
                trace.command.append(row_command)
                trace.state.append(state)
                trace.active.append(active)
                trace.goals.append({name: goal_at(m, name, t) for name in self.moving})
                trace.step_times.append(step_time)
                if on_row is not None:
                    on_row(trace)
                if progress is not None:
                    progress(t / sim.duration)
        finally:
            trace.wall_time = time.perf_counter() - start
        return trace


def _advance(model, state: Array, queue: list[tuple[float, Array]], applied: Array, t0: float, t1: float):
    """One robot from ``t0`` to ``t1`` [s], switching commands at their arrivals: ``(state, applied)``."""
    tau = t0
    while tau < t1 - 1e-12:
        applied = Simulation._arrived(queue, tau, applied)
        nxt = min([a for a, _ in queue if a > tau + 1e-12] + [t1])
        state = model.step(state, applied, nxt - tau)
        tau = nxt
    return state, applied
