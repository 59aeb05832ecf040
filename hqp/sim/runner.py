"""The simulator: a fixed control step on the robot models, a seeded world, exact replays.

Each control step: the controller reads the (sampled, noisy) measurements, the
supervisor picks its state, the state's stack is evaluated and composed into
``u``, the control point turns ``u`` into the robot's command, and the command
travels over the link (delayed) to the robot. Between steps the robot integrates
exactly (arcs) piecewise between command arrivals, the ball rolls, bounces and is
hit. Everything random draws from one ``numpy.random.Generator`` seeded by the
mission, so a file and a seed give the same run, byte for byte.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..errors import HQPError, InputError
from ..mission.schema import Condition, MissionSpec
from ..tasks import PointState
from .ball import Ball
from .behaviours import Scene, build_task, target_of, update_task
from .coordination import Coordinator
from .robot_models import assemble

Array = NDArray[np.float64]

#: an impact faster than this [m/s] counts as a kick
KICK_SPEED = 0.02

#: the coordination methods that solve QPs (the others are closed forms: no back-end)
QP_METHODS = ("hqp", "weighted")


@dataclass
class Trace:
    """What happened, one row per control step (true robot pose, applied v and omega).

    A row is appended whole, at the end of its step, so a run stopped at any moment
    (Ctrl-C, a failure) leaves a trace whose lists have the same length.
    """

    t: list[float] = field(default_factory=list)
    pose: list[Array] = field(default_factory=list)
    command: list[Array] = field(default_factory=list)  # applied (v, omega) [m/s, rad/s]
    point: list[Array] = field(default_factory=list)  # the controlled point [m]
    state: list[str] = field(default_factory=list)
    active: list[str] = field(default_factory=list)
    ball: list[Array] = field(default_factory=list)
    kicks: list[float] = field(default_factory=list)
    step_times: list[float] = field(default_factory=list)  # controller wall time per step [s]
    wall_time: float = 0.0
    #: (t, what) for each QP the first back-end missed and recovery answered
    recoveries: list[tuple[float, str]] = field(default_factory=list)
    #: (t, why) for each step whose stack could not be solved (policy hold or zero)
    failures: list[tuple[float, str]] = field(default_factory=list)


class RunFailed(HQPError):
    """A step's stack could not be solved and the mission's policy is ``stop``.

    Attributes:
        t: simulated time of the step [s].
        reason: the solver's message.
        trace: everything up to the last complete step.

    """

    def __init__(self, t: float, reason: str, trace: Trace) -> None:
        self.t = t
        self.reason = reason
        self.trace = trace
        super().__init__(f"failed at t={t:.3f} s: {reason}")


def run_settings(
    mission: MissionSpec, seed: int | None, coordination: str | None, solver: str | None
) -> tuple[str, str | None, int]:
    """``(method, back-end, seed)`` of a run: the overrides, else the file's (no back-end for closed forms)."""
    c = mission.coordination
    method = coordination or c.method
    if method not in ("hqp", "weighted"):  # the loader checked the file's method; this is an override's
        for state in mission.supervisor.states.values():
            for name in (n for level in state.stack for n in level):
                if mission.tasks[name].set_based:
                    raise InputError(
                        f"--coordination {method}: task {name!r} is set-based (inequality rows): it needs method "
                        "hqp or weighted"
                    )
    backend = (solver if solver is not None else c.solver) if method in QP_METHODS else None
    return method, backend, mission.simulation.seed if seed is None else seed


def coordinator_for(mission: MissionSpec, tasks: dict, method: str, solver: str | None, lb, ub) -> Coordinator:
    """The coordination of the mission's ``tasks`` (per state, per level) under ``method``, within ``lb``, ``ub``."""
    c = mission.coordination
    return Coordinator(
        tasks,
        method,
        solver,
        dict(c.weights),
        c.scheme,
        c.fulfilled_tolerance,
        lb=lb,
        ub=ub,
        recover=c.recover,
        activation_passes=c.activation_passes,
    )


class Simulation:
    """A mission ready to run; ``coordination`` and ``solver`` override the file's."""

    def __init__(
        self,
        mission: MissionSpec,
        *,
        seed: int | None = None,
        coordination: str | None = None,
        solver: str | None = None,
    ) -> None:
        self.m = mission
        #: the method, the QP back-end (None for the closed-form methods, which use none) and the seed
        self.method, self.solver_name, self.seed = run_settings(mission, seed, coordination, solver)
        self.rng = np.random.default_rng(self.seed)
        self.cp, self.robot = assemble(mission.robot)
        self.drive = self.robot.drive  # the preset's wheels (None without one)
        self.lb, self.ub = self.cp.bounds()
        # every state's tasks, built once (what moves with the world is updated each step)
        self.tasks = {
            state: [[build_task(mission, name, spec.gains) for name in level] for level in spec.stack]
            for state, spec in mission.supervisor.states.items()
        }
        self.coordinator = coordinator_for(mission, self.tasks, self.method, self.solver_name, self.lb, self.ub)
        self.trace = Trace()  # filled by run(), step by step

    # -- the supervisor -------------------------------------------------------------------------
    def _holds(self, c: Condition, ctx: dict) -> bool:
        if c.reached is not None:
            target = target_of(self.m, c.reached.task, ctx["scene"])
            return float(np.hypot(*(ctx["point"] - target))) <= c.reached.tolerance
        if c.timer is not None:
            return ctx["t"] - ctx["entered"] >= c.timer - 1e-12
        if c.ball_in_goal is not None:
            return ctx["ball"].in_goal == c.ball_in_goal
        if c.ball_out_of_field is not None:
            f = self.m.world.field
            x, y = ctx["ball"].position
            out = not (f.x_min <= x <= f.x_max and f.y_min <= y <= f.y_max)
            return out == c.ball_out_of_field
        if c.ball_stopped is not None:
            stopped = ctx["ball"].speed < self.m.world.ball.stopped_speed
            return stopped == c.ball_stopped
        if c.all is not None:
            return all(self._holds(s, ctx) for s in c.all)
        if c.any is not None:
            return any(self._holds(s, ctx) for s in c.any)
        return not self._holds(c.not_, ctx)

    # -- the loop -------------------------------------------------------------------------------
    def run(
        self,
        progress: Callable[[float], None] | None = None,
        on_row: Callable[[Trace], None] | None = None,
    ) -> Trace:
        """Simulate the mission; ``self.trace`` holds every complete step, also after an exception.

        ``on_row(trace)`` is called after each step's row is appended (to stream it).
        A step whose stack cannot be solved follows ``coordination.on_solver_failure``:
        ``stop`` raises :class:`RunFailed`, ``hold`` repeats the previous command,
        ``zero`` commands a stop; both record the failure in ``trace.failures``.
        """
        m, sim = self.m, self.m.simulation
        dt = sim.dt
        steps = sim.steps
        robot = self.robot
        state_r = robot.initial(np.array(m.robot.pose, dtype=np.float64))
        pose = robot.pose(state_r)
        wb = m.world.ball
        ball = Ball(np.array(wb.position, float), wb.radius, wb.rolling_deceleration, wb.restitution) if wb else None
        goal = m.world.goal
        mouth = (goal.center[1] - goal.width / 2, goal.center[1] + goal.width / 2) if goal else None
        state, entered = m.supervisor.initial, 0.0
        trace = self.trace = Trace()
        noise = sim.sensors
        period = noise.period  # None: a measurement at every control step
        policy = m.coordination.on_solver_failure

        # the error bounds of one frame: x, y, heading, and the ball's x, y
        a = noise.position_noise
        bound = np.array([a, a, noise.heading_noise] + ([a, a] if ball is not None else []))
        exact = not bound.any()

        def measure() -> tuple[Array, Array | None]:
            """A vision frame: the true poses with bounded uniform errors (one draw, in that order)."""
            if exact:  # no noise: no draw (the link's late packets then see the seed's first numbers)
                return pose.copy(), None if ball is None else ball.position.copy()
            e = self.rng.uniform(-bound, bound)
            if ball is None:
                return pose + e, None
            return pose + e[:3], ball.position + e[3:]

        measured_pose, measured_ball = pose.copy(), None if ball is None else ball.position.copy()
        next_frame = 0.0
        queue: list[tuple[float, Array]] = []  # (arrival time, robot command)
        applied = np.zeros(2)
        command = np.zeros(2)  # the last command sent (what "hold" repeats)
        last_kick = -np.inf
        transitions: dict[str, list] = {}
        for tr in m.supervisor.transitions:
            transitions.setdefault(tr.from_, []).append(tr)
        # per state, the tasks that move with the world (the ball, the kick point): the others never change
        moving = {
            s: [
                (name, task)
                for names, tasks in zip(m.supervisor.states[s].stack, self.tasks[s])
                for name, task in zip(names, tasks)
                if m.tasks[name].moves
            ]
            for s in m.supervisor.states
        }
        start = time.perf_counter()
        try:
            for k in range(steps + 1):
                t = k * dt
                # sensors: the controller sees the latest vision frame, taken at its own period
                if period is None:
                    measured_pose, measured_ball = measure()
                while period is not None and next_frame <= t + 1e-12:
                    measured_pose, measured_ball = measure()
                    next_frame += period
                tick = time.perf_counter()
                scene = Scene(ball=measured_ball)
                point = PointState.of(self.cp, measured_pose)
                leaving = transitions.get(state)
                if leaving:
                    ctx = {"t": t, "entered": entered, "scene": scene, "point": point.position, "ball": ball}
                    for tr in leaving:
                        if self._holds(tr.when, ctx):
                            state, entered = tr.to, t
                            break
                for name, task in moving[state]:
                    update_task(m, name, task, scene)
                try:
                    decision = self.coordinator.decide(state, point)
                except HQPError as exc:
                    if policy == "stop":
                        raise RunFailed(t, str(exc), trace) from exc
                    trace.failures.append((t, str(exc)))
                    active = f"({policy}: solver failed)"
                    if policy == "zero":
                        command = np.zeros(2)
                else:
                    if decision.recovered:
                        trace.recoveries += [(t, str(r)) for r in decision.recovered]
                    active = ">".join(decision.active)
                    command = self.cp.command(measured_pose, decision.u)
                step_time = time.perf_counter() - tick
                # the link: most packets after `delay`, a share later
                delay = sim.link.delay
                if sim.link.late_fraction and self.rng.random() < sim.link.late_fraction:
                    delay += sim.link.late_delay * (1.0 - self.rng.random())  # uniform in (0, late_delay]
                queue.append((t + delay, command))
                row_pose, row_point = pose.copy(), self.cp.position(pose)
                row_ball = None if ball is None else ball.position.copy()
                if k < steps:
                    applied = self._arrived(queue, t, applied)
                row_command = robot.executed(state_r, applied)
                if k < steps:
                    # integrate to t + dt, switching commands at their arrival times
                    tau = t
                    while tau < t + dt - 1e-12:
                        applied = self._arrived(queue, tau, applied)
                        # break the step at command arrivals and at vision frames
                        frame = [next_frame] if period is not None and tau + 1e-12 < next_frame < t + dt - 1e-12 else []
                        nxt = min([a for a, _ in queue if a > tau + 1e-12] + frame + [t + dt])
                        h = nxt - tau
                        before = pose
                        state_r = robot.step(state_r, applied, h)
                        pose = robot.pose(state_r)
                        if ball is not None:
                            ball.roll(h)
                            velocity = (pose[:2] - before[:2]) / h
                            w = ball.hit_by(pose[:2], velocity, m.robot.radius)
                            if w > KICK_SPEED and tau - last_kick > 0.3:
                                trace.kicks.append(tau)
                            if w > 0:
                                last_kick = tau
                            f = m.world.field
                            if f is not None:
                                ball.walls(f.x_min, f.x_max, f.y_min, f.y_max, mouth, bounce=wb.walls)
                        tau = nxt
                        if frame and abs(tau - next_frame) <= 1e-12:
                            measured_pose, measured_ball = measure()
                            next_frame += period
                # the step's row, whole
                trace.t.append(t)
                trace.pose.append(row_pose)
                trace.point.append(row_point)
                trace.state.append(state)
                trace.active.append(active)
                trace.command.append(row_command)
                trace.step_times.append(step_time)
                if row_ball is not None:
                    trace.ball.append(row_ball)
                if on_row is not None:
                    on_row(trace)
                if progress is not None:
                    progress(t / sim.duration)
        finally:
            trace.wall_time = time.perf_counter() - start
        return trace

    @staticmethod
    def _arrived(queue: list[tuple[float, Array]], tau: float, current: Array) -> Array:
        """The newest command that has arrived by ``tau`` (zero-order hold).

        Packets are kept in sending order; once a newer one has arrived, older ones
        still in flight (late packets) are obsolete and dropped.
        """
        newest = -1
        for i, (arrival, _) in enumerate(queue):
            if arrival <= tau + 1e-12:
                newest = i
        if newest < 0:
            return current
        command = queue[newest][1]
        del queue[: newest + 1]
        return command
