"""The controller side of a run: from what the robots sense to each robot's command.

:class:`MissionControl` is a mission file's: its supervisor (:mod:`hqp.sim.supervisor`)
picks the state, the state's tasks move with the world (the task types'
``update``), the coordination (:mod:`hqp.sim.coordination`) composes them into the
team's ``u`` — each robot's inputs side by side; one robot is a team of one — and each
robot's control point turns its part into its command. :class:`BuiltinIrsimControl` is
an IR-SIM mission's built-in hierarchy (:class:`hqp.integrations.irsim.IrsimController`).

A control knows nothing of how the world moves: the loop (:mod:`hqp.sim.loop`) hands it
a :class:`hqp.worlds.Sensed` and sends its commands.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError, SolverError
from ..mission.robots import assemble
from ..mission.task_types import member_indices
from ..robots.control_points import shared_point
from ..solution import Recovery
from ..tasks import EachRobot, PointState, Task, TeamState
from ..worlds import Sensed, World
from .coordination import Coordinator
from .supervisor import Supervisor

Array = NDArray[np.float64]

#: the coordination methods that solve QPs (the others are closed forms: no back-end)
QP_METHODS = ("hqp", "weighted")


@dataclass
class Step:
    """What the controller decided at one step."""

    commands: list[Array]  #: each robot's command (its control point's: (v, ω) or wheel speeds)
    active: str  #: the tasks with rows, highest priority first, joined by ">"
    recovered: tuple[Recovery, ...] = ()  #: what the solver's recovery did (empty: nothing missed)
    unsettled: bool = False  #: the activation still took rows at the last pass
    scale: float = 1.0  #: the factor the team's ``u`` was scaled by to keep the fastest robot at its limit


class Control(ABC):
    """The controller of a run (module docstring): :meth:`step` every control step."""

    #: the supervisor's state (a control without one: a fixed name)
    state: str

    def attach(self, world: World) -> None:  # noqa: B027 (most controls need nothing of the world)
        """Called once the world exists, before the first step."""

    @abstractmethod
    def step(self, sensed: Sensed, truth: Any) -> Step:
        """The commands for this step; raises :class:`hqp.HQPError` when its stack cannot be solved."""

    @abstractmethod
    def zeros(self) -> list[Array]:
        """A stop for every robot (the commands before the first step, and policy ``zero``)."""

    def finished(self, arrived: int, robots: int) -> bool:
        """Whether the run ends now, ``arrived`` of ``robots`` having arrived (never, by default)."""
        return False

    def goals(self, sensed: Sensed) -> dict[str, Array]:
        """Where each goal that moves is now [m], by task name (the figures draw their paths)."""
        return {}


def finite_commands(commands: list[Array], names: list[str]) -> list[Array]:
    """``commands`` when every one is finite; else a :class:`~hqp.SolverError` (the step fails, by its policy).

    A NaN sent to a robot is full speed to some drivers: it never leaves the controller.
    """
    team = len(commands) > 8 and all(type(c) is np.ndarray and c.dtype.kind == "f" for c in commands)
    if team and np.isfinite(np.concatenate(commands)).all():  # one check, not one a robot (1000 robots: 2 ms)
        return commands
    for name, command in zip(names, commands):
        values = command.tolist() if type(command) is np.ndarray else np.asarray(command, dtype=np.float64).tolist()
        if not all(map(math.isfinite, values)):  # each value (a sum of finite ones may overflow)
            raise SolverError(
                f"robot {name!r}: its command {np.asarray(command).tolist()} is not finite; none is sent",
                level=None,
                level_name=None,
                solver="control point",
                status="not finite",
            )
    return commands


def run_settings(
    mission: Any, seed: int | None, coordination: str | None, solver: str | None
) -> tuple[str, str | None, int]:
    """``(method, back-end, seed)`` of a run: the overrides, else the file's (no back-end for closed forms)."""
    c = mission.coordination
    method = coordination or c.method
    if getattr(mission, "tasks", None) is None:  # an IR-SIM mission's built-in hierarchy
        if method not in ("hqp", "nsb", "strict"):
            raise InputError(f"an IR-SIM mission takes method hqp, nsb or strict, found {method!r} (--coordination)")
        return method, (solver if solver is not None else c.solver) if method == "hqp" else None, _seed(mission, seed)
    if method not in QP_METHODS:  # the loader checked the file's method; this is an override's
        for state in mission.supervisor.states.values():
            for name in (n for level in state.stack for n in level):
                if mission.tasks[name].set_based:
                    raise InputError(
                        f"--coordination {method}: task {name!r} is set-based (inequality rows): it needs method "
                        "hqp or weighted"
                    )
    backend = (solver if solver is not None else c.solver) if method in QP_METHODS else None
    return method, backend, _seed(mission, seed)


def _seed(mission: Any, seed: int | None) -> int:
    return mission.simulation.seed if seed is None else seed


class MissionControl(Control):
    """A mission file's supervisor, tasks and coordination, under ``method`` and back-end ``solver``."""

    def __init__(self, mission: Any, method: str, solver: str | None) -> None:
        spec = self._robots_of(mission)
        stacks, self._moving = self._stacks()
        c = mission.coordination
        self.coordinator = Coordinator(
            stacks,
            method,
            solver,
            dict(c.alphas),
            c.scheme,
            c.fulfilled_tolerance,
            lb=self.lb,
            ub=self.ub,
            recover=c.recover,
            activation_passes=c.activation_passes,
        )
        # holonomic points have no bounds on u (lb, ub are infinite): a robot's speed limit would clip
        # its own desired velocity only, and the team's tasks would lose their directions; a team's u
        # is scaled instead, by the paper's saturation, so that the fastest robot is at v_max
        holonomic = self.team and spec.control_point.type == "holonomic"
        self._speed_limit = spec.v_max if holonomic else None

    def _robots_of(self, mission: Any) -> Any:
        """The robots' control points, bounds, names, supervisor and moving goals; returns the robot spec."""
        self.mission = mission
        spec, members = mission.robot_members()
        parts = [assemble(spec) for _ in members]
        self.control_points = [point for point, _ in parts]
        #: the control point every robot has, when a team's points can be made at once (None: robot by robot)
        self._shared = shared_point(self.control_points) if mission.team is not None else None
        self.drives = [model.drive for _, model in parts]  # the presets' wheels (None without one)
        bounds = [cp.bounds() for cp in self.control_points]
        self.lb, self.ub = np.concatenate([b[0] for b in bounds]), np.concatenate([b[1] for b in bounds])
        self._sizes = [b[0].size for b in bounds]
        self._splits = np.cumsum(self._sizes)[:-1]
        self._equal = min(self._sizes) == max(self._sizes)
        self.team = mission.team is not None
        self.names = [name for name, _ in members]
        self.supervisor = Supervisor(mission)
        self._moving_goals = {n: s for n, s in mission.tasks.items() if s.moves and s.has_goal}
        return spec

    @property
    def state(self) -> str:  # type: ignore[override]
        return self.supervisor.state

    def _stacks(self) -> tuple[dict[str, list[list[Task]]], dict[str, list[tuple[Any, Task]]]]:
        """Per state: its levels of task objects (built once), its ``(type, task)`` pairs that move with the world."""
        m = self.mission
        stacks: dict[str, list[list[Task]]] = {}
        moving: dict[str, list[tuple[Any, Task]]] = {}
        for state, spec in m.supervisor.states.items():
            stacks[state], moving[state] = [], []
            for level in spec.stack:
                stacks[state].append([])
                for name in level:
                    task_type = m.tasks[name]
                    task = task_type.build(m, name=name, gain=spec.gains.get(name))
                    if task_type.moves:
                        moving[state].append((task_type, task))
                    if self.team and not task_type.team_only:  # one robot's task, on each robot it names
                        task = EachRobot(task=task, robots=member_indices(m, task_type.robots), name=name)
                    stacks[state][-1].append(task)
        return stacks, moving

    def _robots(self, poses: Array) -> tuple[PointState | TeamState, Array]:
        """The state the tasks read (one point, or the team's) and the controlled points, ``(N, 2)`` [m]."""
        if not self.team:
            point = PointState.of(self.control_points[0], poses[0])
            return point, point.position.reshape(1, 2)
        arrays = self._team_points(poses)
        if arrays is not None:  # one robot kind: every point at once (a PointState a robot: 7 ms a step at 1000)
            P, J, Jt = arrays
            return TeamState.from_arrays(P, J, np.asarray(poses, dtype=np.float64)[:, 2].copy(), Jt), P
        team = TeamState.from_points([PointState.of(cp, pose) for cp, pose in zip(self.control_points, poses)])
        return team, team.positions

    def _team_points(self, poses: Array) -> tuple[Array, Array, Array] | None:
        """Every robot's control point (N, 2), Jacobian (N, 2, n) and heading Jacobian (N, n) at once.

        For a team whose robots all have the same control point of a kind that computes them
        at once (:func:`hqp.robots.control_points.shared_point`, found once); ``None`` otherwise.
        """
        cp = self._shared
        return None if cp is None else cp.team(np.asarray(poses, dtype=np.float64))

    def step(self, sensed: Sensed, truth: Any) -> Step:
        robots, points = self._robots(sensed.poses)
        state = self.supervisor.step(sensed.t, points, sensed, truth)
        for task_type, task in self._moving[state]:
            task_type.update(task, self.mission, sensed, points)
        decision = self.coordinator.decide(state, robots)
        u, scale = decision.u, 1.0
        if self._speed_limit is not None:  # the team's saturation, as the paper's for one robot
            fastest = float(np.max(np.hypot(u[0::2], u[1::2])))
            if fastest > self._speed_limit:
                scale = self._speed_limit / fastest
                u = scale * u
        if self.team:
            # one robot kind: equal blocks, each a row of u reshaped (np.split: 4 ms at 1000 robots)
            parts = u.reshape(len(self._sizes), -1) if self._equal else np.split(u, self._splits)
            commands = [cp.command(pose, ui) for cp, pose, ui in zip(self.control_points, sensed.poses, parts)]
        else:
            commands = [self.control_points[0].command(sensed.poses[0], u)]
        return Step(
            finite_commands(commands, self.names),
            ">".join(decision.active),
            decision.recovered,
            decision.unsettled,
            scale,
        )

    def zeros(self) -> list[Array]:
        return [np.zeros(size) for size in self._sizes]

    def goals(self, sensed: Sensed) -> dict[str, Array]:
        if not self._moving_goals:  # most missions: no goal moves (a comprehension's frame, every step, for nothing)
            return {}
        return {name: spec.goal_point(self.mission, sensed) for name, spec in self._moving_goals.items()}


class BuiltinIrsimControl(Control):
    """An IR-SIM mission's built-in hierarchy over the world's robots (``controller:`` of the file)."""

    def __init__(self, mission: Any, method: str, solver: str | None) -> None:
        self.mission, self.method, self.solver = mission, method, solver
        self.state = "go"
        self.controller: Any = None

    def attach(self, world: World) -> None:
        from ..integrations.irsim import IrsimController

        options = self.mission.controller.model_dump()  # its keys are the controller's arguments
        env = world.env  # type: ignore[attr-defined]
        self.controller = IrsimController.from_env(env, **options, method=self.method, solver=self.solver)
        self.names = list(world.names)
        self._count = len(world.names)

    def step(self, sensed: Sensed, truth: Any) -> Step:
        controller = self.controller
        commands = finite_commands(controller.commands(sensed.poses, sensed.goals, sensed.scans), self.names)
        top = controller.controller.active[0] if controller.controller.active else []
        solution = controller.solution
        return Step(commands, ">".join(top), solution.recovered, solution.activation_unsettled)

    def zeros(self) -> list[Array]:
        return [np.zeros(2) for _ in range(self._count)]

    def finished(self, arrived: int, robots: int) -> bool:
        """Every robot at its IR-SIM goal: the run ends (its state ``arrived``, its robots stopped)."""
        if arrived == robots:
            self.state = "arrived"
            return True
        return False
