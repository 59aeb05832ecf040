"""What a run recorded: one row per control step, every array over the robots (a single robot is a team of one)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import HQPError
from ..worlds.base import Row

Array = NDArray[np.float64]


@dataclass
class Trace:
    """One row per control step: the true poses, the controlled points and the applied commands of every robot.

    A row is appended whole at the end of its step (:meth:`append`), so a run stopped at
    any moment (a signal, a failure) leaves lists of one length. :meth:`robot` gives one
    robot's series as arrays (what a one-robot mission's outputs read).
    """

    names: list[str]
    radii: list[float] = field(default_factory=list)  #: each robot's body radius [m]
    t: list[float] = field(default_factory=list)
    pose: list[Array] = field(default_factory=list)  #: (N, 3) [m, m, rad]
    point: list[Array] = field(default_factory=list)  #: (N, 2) the controlled points [m]
    command: list[Array] = field(default_factory=list)  #: (N, 2) applied (v, omega) [m/s, rad/s]
    state: list[str] = field(default_factory=list)  #: the supervisor's state
    active: list[str] = field(default_factory=list)  #: the tasks with rows, highest priority first, joined by ">"
    ball: list[Array] = field(default_factory=list)  #: (2,) the ball's true position [m], when there is one
    kicks: list[float] = field(default_factory=list)  #: times of the impacts faster than a kick [s]
    #: per step, where each moving goal was [m] (a barycenter's, by task name)
    goals: list[dict[str, Array]] = field(default_factory=list)
    step_times: list[float] = field(default_factory=list)  #: the controller's wall time per step [s]
    world_step_times: list[float] = field(default_factory=list)  #: the world's own step, where it is timed [s]
    wall_time: float = 0.0
    warm_up_time: float = 0.0  #: the spare control's steps before the first timed one [s] (hqp.sim.loop)
    #: (t, what) for each QP the first back-end missed and recovery answered
    recoveries: list[tuple[float, str]] = field(default_factory=list)
    #: (t, why) for each step whose stack could not be solved (policy hold or zero)
    failures: list[tuple[float, str]] = field(default_factory=list)
    #: (t, scale) for each step whose u was scaled so that the fastest robot keeps its speed limit
    saturated: list[tuple[float, float]] = field(default_factory=list)
    #: times of the steps whose activation still took rows at the last pass (coordination.activation_passes)
    unsettled: list[float] = field(default_factory=list)
    #: the world judges arrivals and collisions itself (IR-SIM's flags): ``arrived`` and ``collided`` are its verdict
    judged: bool = False
    collided: dict[str, float] = field(default_factory=dict)  #: robot -> the first time it was in a collision [s]
    arrived: dict[str, float] = field(default_factory=dict)  #: robot -> the time it arrived [s]
    #: what the world alone could tell (:meth:`hqp.worlds.World.report`), summary.json's ``world``
    world_report: dict[str, Any] = field(default_factory=dict)
    #: per supervisor state, how a decentralised team's hierarchies were solved (summary.json's ``solving``)
    solving: dict[str, str] = field(default_factory=dict)

    def append(self, row: Row, state: str, active: str, step_time: float) -> None:
        """One step, whole."""
        self.t.append(row.t)
        self.pose.append(row.pose)
        self.point.append(row.point)
        self.command.append(row.command)
        if row.ball is not None:
            self.ball.append(row.ball)
        self.state.append(state)
        self.active.append(active)
        self.step_times.append(step_time)

    def note(self, t: float, step: Any) -> None:
        """What a step decided besides its commands (a :class:`hqp.sim.control.Step`): recoveries, flags, a scale."""
        if step.recovered:
            self.recoveries += [(t, str(r)) for r in step.recovered]
        if step.unsettled:
            self.unsettled.append(t)
        if step.scale < 1.0:
            self.saturated.append((t, step.scale))

    def flag(self, t: float, arrived: list[str], collided: list[str]) -> None:
        """The robots a world says arrived or collided at ``t`` (the first time of each is kept)."""
        for name in arrived:
            self.arrived.setdefault(name, t)
        for name in collided:
            self.collided.setdefault(name, t)

    def robot(self, i: int = 0) -> RobotTrace:
        """Robot ``i``'s series as arrays, with the run's state, active tasks, ball, kicks, recoveries and failures."""
        steps = len(self.t)
        return RobotTrace(
            t=np.array(self.t),
            pose=np.array([p[i] for p in self.pose]).reshape(steps, 3),
            point=np.array([p[i] for p in self.point]).reshape(steps, 2),
            command=np.array([c[i] for c in self.command]).reshape(steps, 2),
            state=self.state,
            active=self.active,
            ball=np.array(self.ball).reshape(-1, 2),
            kicks=self.kicks,
            recoveries=self.recoveries,
            failures=self.failures,
        )


@dataclass
class RobotTrace:
    """One robot's series (:meth:`Trace.robot`): arrays of ``steps`` rows."""

    t: Array
    pose: Array  #: (steps, 3)
    point: Array  #: (steps, 2)
    command: Array  #: (steps, 2)
    state: list[str]
    active: list[str]
    ball: Array  #: (steps, 2), or (0, 2) without a ball
    kicks: list[float]
    recoveries: list[tuple[float, str]]  #: the run's (:attr:`Trace.recoveries`)
    failures: list[tuple[float, str]]  #: the run's (:attr:`Trace.failures`)


class RunFailed(HQPError):
    """A step's stack could not be solved and the mission's policy is ``stop``, or the world could not go on.

    Attributes:
        t: simulated time of the step [s].
        reason: the solver's (or the world's) message.
        trace: everything up to the last complete step.

    """

    def __init__(self, t: float, reason: str, trace: Trace) -> None:
        self.t = t
        self.reason = reason
        self.trace = trace
        super().__init__(f"failed at t={t:.3f} s: {reason}")
