r"""Decentralised solving (``coordination.solving: decentralised``): each robot solves its own hierarchy.

A team's central hierarchy has every robot's inputs as its variables. Here robot
:math:`i` solves a hierarchy of its own inputs only, built from the mission's stack:

* its own tasks (a goal, its obstacles) as they are;
* each pair task (``robot_avoidance``, ``robot_clearance``) as its half of the rows of
  the neighbours it senses within the detection distance (a spatial index,
  :class:`scipy.spatial.cKDTree`, finds them: no all-pairs search), the reciprocal rule of
  :mod:`hqp.tasks.shares`;
* the team-wide levels (``barycenter``, ``spread``, ``formation``) composed once per
  step by Eq. (6) on the points' velocities (:func:`hqp.tasks.shares.team_velocity`) —
  the estimate a consensus would give every robot — and tracked by each robot,
  :math:`J_i u_i = \bar v_i`, at the priority of the first team-wide level (the later
  team-wide levels are in :math:`\bar v`, in their order).

The robots' hierarchies share nothing but the positions they sense. Each is solved by
its own :class:`hqp.Controller` (its back-end's workspace, its tasks' activations), one
after the other, as each robot's computer would — or, for large teams whose tasks are
all of the kinds :mod:`hqp.sim.batch` builds (point-obstacle clearance, pair clearance,
the tracking rows) under method ``hqp``, all at once: the robots' hierarchies side by
side are one block-diagonal hierarchy, whose lexicographic optimum is each robot's own
(its costs add up robot by robot, its constraints are robot by robot), solved by the
sparse cascade, one sparse QP per level for the whole team. ``summary.json``'s
``solving`` says which.

What changes against the central solve (docs/teams.md compares them): a pair row is
split in halves, so a robot held by its obstacle does not get its neighbour to take
the whole pair (the central QP can); the team-wide levels are composed without the
levels above them, which each robot's hierarchy then puts first. A holonomic robot's
speed is capped at ``v_max`` by itself (the central run scales the whole team).
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..controller import Controller
from ..errors import InputError
from ..mission.checks import DECENTRALISED_METHODS
from ..mission.task_types import member_indices
from ..tasks import PointState, Task
from ..tasks.shares import NeighbourAvoidance, NeighbourClearance, TrackVelocity, team_velocity
from ..worlds import Sensed
from .batch import BATCH_FROM, Batch, batch_refusal
from .control import MissionControl, Step, finite_commands

Array = NDArray[np.float64]

#: the team-wide task types, composed once per step and tracked by each robot
TEAM_WIDE = ("barycenter", "spread", "formation")
#: the pair task types, split in halves between the neighbours
PAIRS = {"robot_avoidance": NeighbourAvoidance, "robot_clearance": NeighbourClearance}


class _Pairs:
    """One pair task of a state: its robots and each one's half of the rows (``None``: not one of its robots)."""

    def __init__(self, members: Array, detection: float, tasks: list[Task | None]) -> None:
        self.members, self.detection, self.tasks = members, detection, tasks

    def sense(self, positions: Array) -> None:
        """Give each robot the positions of its robots within the detection distance (the others' only)."""
        p = positions[self.members]
        bad = ~np.isfinite(p).all(axis=1)
        if bad.any():
            raise InputError(f"robot {int(self.members[np.argmax(bad)])}: its control point is not finite (NaN or inf)")
        from scipy.spatial import cKDTree  # here, not at import: a run without a team never loads scipy.spatial

        near = cKDTree(p).query_ball_point(p, r=self.detection)
        for k, i in enumerate(self.members):
            others = [j for j in near[k] if j != k]
            self.tasks[i].neighbours = p[others] if others else np.zeros((0, 2))


class _State:
    """A supervisor state's hierarchies: a :class:`~hqp.Controller` per robot (``None``: no task), team-wide levels."""

    def __init__(self) -> None:
        self.controllers: list[Controller | None] = []
        self.team_levels: list[list[Task]] = []
        self.trackers: list[TrackVelocity | None] = []
        self.pairs: list[_Pairs] = []
        self.moving: list[tuple[Any, list[Task]]] = []  # (task type, its objects: the team's or each robot's)
        self.names: list[str] = []  # the state's task names, highest priority first
        #: per level of the stack, per task (its name), each robot's object of it (``None``: not its task)
        self.levels: list[list[tuple[str, list[Task | None]]]] = []


class DecentralisedControl(MissionControl):
    """A team mission whose robots each solve their own hierarchy (module docstring).

    ``batch``: solve the robots' hierarchies at once (``True``), one after the other
    (``False``), or at once from :data:`BATCH_FROM` robots when the tasks allow (``None``).
    """

    def __init__(self, mission: Any, method: str, solver: str | None, *, batch: bool | None = None) -> None:
        if method not in DECENTRALISED_METHODS:
            raise InputError(
                f"--coordination {method}: decentralised solving (coordination.solving) takes method "
                f"{', '.join(DECENTRALISED_METHODS)}"
            )
        spec = self._robots_of(mission)
        if not self.team:
            raise InputError("coordination.solving: decentralised solving needs a team, found one robot")
        # each robot finds its neighbours by a k-d tree, whatever the team's size: scipy.spatial (170 ms to
        # import) with the control, not in its first step (there it was a 100-robot flock's whole first step)
        import scipy.spatial  # noqa: F401

        self._speed_limit = spec.v_max if spec.control_point.type == "holonomic" else None
        c = mission.coordination
        make: dict[str, Any] = {"method": method, "activation_passes": c.activation_passes}
        if method == "hqp":
            make.update(solver=solver, recover=c.recover)
        bounds = list(zip(np.split(self.lb, self._splits), np.split(self.ub, self._splits)))
        self.states = {name: self._state(name, make, bounds) for name in mission.supervisor.states}
        self.coordinator = None  # no central coordinator: each robot has its own controllers
        self.batches: dict[str, Batch | None] = {}
        for name, s in self.states.items():
            why = batch_refusal(s.levels, method)
            use = (len(self.names) >= BATCH_FROM) if batch is None else batch
            if batch and why:
                raise InputError(f"supervisor state {name!r}: its robots' hierarchies cannot be solved at once: {why}")
            self.batches[name] = Batch(s.levels, self.lb, self.ub) if use and not why else None
        self.solving = {
            name: "all robots at once (one block-diagonal sparse hierarchy)"
            if b is not None
            else "robot by robot (a hierarchy each)"
            for name, b in self.batches.items()
        }

    def _state(self, state: str, make: dict[str, Any], bounds: list[tuple[Array, Array]]) -> _State:
        m, N = self.mission, len(self.names)
        out, stacks = _State(), [[] for _ in range(N)]  # per robot, its levels of tasks
        spec = m.supervisor.states[state]
        tracking = False
        for level in spec.stack:
            out.levels.append([])
            for stack in stacks:
                stack.append([])
            team_wide = [name for name in level if m.tasks[name].type in TEAM_WIDE]
            if team_wide:
                out.team_levels.append([m.tasks[n].build(m, name=n, gain=spec.gains.get(n)) for n in team_wide])
                for n, task in zip(team_wide, out.team_levels[-1]):
                    if m.tasks[n].moves:
                        out.moving.append((m.tasks[n], [task]))
            if team_wide and not tracking:  # the first team-wide level: each robot's part of them all
                tracking = True
                members = _members(m, [m.tasks[n] for s in spec.stack for n in s if m.tasks[n].type in TEAM_WIDE], N)
                out.trackers = [TrackVelocity(name=team_wide[0]) if i in members else None for i in range(N)]
                out.levels[-1].append((team_wide[0], list(out.trackers)))
                for i, tracker in enumerate(out.trackers):
                    if tracker is not None:
                        stacks[i][-1].append(tracker)
            for name in level:
                task_type = m.tasks[name]
                if task_type.type in TEAM_WIDE:
                    continue
                tasks = self._robot_tasks(out, name, task_type, spec.gains.get(name))
                out.levels[-1].append((name, tasks))
                for i, task in enumerate(tasks):
                    if task is not None:
                        stacks[i][-1].append(task)
        out.names = [name for level in spec.stack for name in level]
        for i, stack in enumerate(stacks):
            levels = [level for level in stack if level]
            lb, ub = bounds[i]
            out.controllers.append(Controller(levels, lb=lb, ub=ub, **make) if levels else None)
        return out

    def _robot_tasks(self, out: _State, name: str, task_type: Any, gain: float | None) -> list[Task | None]:
        """Each robot's object of a task that is not team-wide (``None`` for a robot it does not name)."""
        m, N = self.mission, len(self.names)
        robots = member_indices(m, task_type.robots)
        members = set(range(N)) if robots is None else set(robots)
        if task_type.type in PAIRS:  # its half of each pair row, for the neighbours it senses
            kind = PAIRS[task_type.type]
            kw = {"safe_distance": task_type.safe_distance, "detection_distance": task_type.detection_distance}
            tasks = [kind(**kw, gain=gain or task_type.gain, name=name) if i in members else None for i in range(N)]
            out.pairs.append(_Pairs(np.array(sorted(members)), task_type.detection_distance, tasks))
            return tasks
        built = task_type.build(m, name=name, gain=gain)  # a copy each: activations are per robot
        tasks = [copy.deepcopy(built) if i in members else None for i in range(N)]
        if task_type.moves:
            out.moving.append((task_type, [t for t in tasks if t is not None]))
        return tasks

    def step(self, sensed: Sensed, truth: Any) -> Step:
        team = self._team_points(sensed.poses)
        if team is None:
            points = [PointState.of(cp, pose) for cp, pose in zip(self.control_points, sensed.poses)]
            positions = np.array([p.position for p in points], dtype=np.float64).reshape(-1, 2)
        else:  # one robot kind: every point and Jacobian at once (a PointState each was 7 us a robot)
            positions = team[0]
        state = self.supervisor.step(sensed.t, positions, sensed, truth)
        s = self.states[state]
        for task_type, tasks in s.moving:
            for task in tasks:
                task_type.update(task, self.mission, sensed, positions)
        if s.team_levels:
            v = team_velocity(s.team_levels, positions)
            for i, tracker in enumerate(s.trackers):
                if tracker is not None:
                    tracker.velocity = v[i]
        batch = self.batches[state]
        if batch is not None:
            P, J = _stacked(points) if team is None else team[:2]
            return self._batch_step(batch, s, P, J, sensed)
        if team is not None:  # robot by robot: each its PointState, from the arrays made at once
            P, J, Jt = team
            headings = np.asarray(sensed.poses, dtype=np.float64)[:, 2].tolist()
            points = [PointState(p, j, h, jt) for p, j, h, jt in zip(P, J, headings, Jt)]
        for pairs in s.pairs:
            pairs.sense(positions)
        parts, active, recovered, unsettled = [], set(), [], False
        for ctrl, point in zip(s.controllers, points):
            if ctrl is None:
                parts.append(np.zeros(point.n))
                continue
            sol = ctrl.solve(point)
            parts.append(sol.u)
            for level in ctrl.active:
                active.update(level)
            recovered.extend(sol.recovered)
            unsettled = unsettled or sol.activation_unsettled
        return self._commands(s, sensed, parts, active, tuple(recovered), unsettled)

    def _batch_step(self, batch: Batch, s: _State, P: Array, J: Array, sensed: Sensed) -> Step:
        """Every robot's hierarchy at once (module docstring), from their points ``P`` and Jacobians ``J``."""
        sol, active = batch.solve(P, J)
        parts = list(sol.u.reshape(P.shape[0], -1))  # one robot kind in a batch: equal blocks (np.split: 0.4 ms)
        return self._commands(s, sensed, parts, active, sol.recovered, False)

    def _commands(self, s: _State, sensed: Sensed, parts, active: set[str], recovered, unsettled: bool) -> Step:
        """Each robot's command; a holonomic robot's ``u`` capped at ``v_max`` by itself (the least factor said)."""
        scale = 1.0
        if self._speed_limit is not None:  # each its own cap: no robot knows the team's fastest
            parts, factors = zip(*(_capped(u, self._speed_limit) for u in parts))
            scale = min(factors)
        if s.trackers and any(t is not None and t.label in active for t in s.trackers):
            active.update(n for level in s.team_levels for n in (t.label for t in level))
        commands = [cp.command(pose, ui) for cp, pose, ui in zip(self.control_points, sensed.poses, parts)]
        names = ">".join(n for n in s.names if n in active)
        return Step(finite_commands(commands, self.names), names, tuple(recovered), unsettled, scale)


def _stacked(points: list[PointState]) -> tuple[Array, Array]:
    """The points (N, 2) and Jacobians (N, 2, n) of a list of PointStates (one robot kind: one ``n``)."""
    P = np.array([p.position for p in points], dtype=np.float64).reshape(-1, 2)
    return P, np.array([p.jacobian for p in points], dtype=np.float64)


def _capped(u: Array, limit: float) -> tuple[Array, float]:
    """``u`` (a holonomic robot's velocity) scaled down to ``limit`` [m/s] when faster, and the factor (1: kept)."""
    speed = float(np.hypot(u[0], u[1]))
    return (u, 1.0) if speed <= limit else (u * (limit / speed), limit / speed)


def _members(mission: Any, specs: list[Any], N: int) -> set[int]:
    """The robots any of the task types ``specs`` acts on."""
    out: set[int] = set()
    for spec in specs:
        robots = member_indices(mission, spec.robots)
        out.update(range(N) if robots is None else robots)
    return out
