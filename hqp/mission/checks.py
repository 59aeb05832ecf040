"""The checks across a mission file, once its sections are valid each on its own.

:func:`cross_references` — names that must exist elsewhere in the file and combinations
that cannot work — gives ``(key path, message)`` problems, which make the file invalid;
:func:`warnings_of` says what is valid but likely not meant.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .conditions import condition
from .fields import same_names
from .irsim_schema import IrsimMissionSpec
from .names import near
from .problems import MAX_PROBLEMS
from .schema import MAX_CENTRAL, MissionSpec

Found = list[tuple[tuple[Any, ...], str]]

#: the coordination methods that take set-based rows (and a QP back-end)
QP_METHODS = ("hqp", "weighted")
#: what decentralised solving takes: the priority methods, and the team tasks it knows how to split
DECENTRALISED_METHODS = ("hqp", "nsb", "strict")
DECENTRALISED_TEAM_TASKS = ("barycenter", "spread", "formation", "robot_avoidance", "robot_clearance")


class _Need:
    """The problems of one check: ``need(holds, key path, message)`` keeps those that do not hold."""

    def __init__(self) -> None:
        self.found: Found = []

    def __call__(self, holds: bool, loc: tuple[Any, ...], message: str) -> None:
        if not holds:
            self.found.append((loc, message))


def cross_references(m: MissionSpec) -> Found:
    """Names that must exist elsewhere in the file, and combinations that cannot work."""
    out = _states(m) + _transitions(m) + _obstacles(m) + _coordination(m) + _robot(m) + team_references(m)
    out += _world_start(m)
    for tname, t in m.tasks.items():
        out += [(("tasks", tname, *loc), msg) for loc, msg in t.check(m)]
    return out


def _world_start(m: MissionSpec) -> Found:
    """What the mission's world refuses of its start (a physics world: bodies inside each other)."""
    from ..worlds.base import world_class

    problems = getattr(world_class(m.simulation.engine), "start_problems", None)
    return [] if problems is None else problems(m)


def _states(m: MissionSpec) -> Found:
    """The initial state; each state's stack and gains name tasks, set-based ones under a QP method."""
    need, tasks, states = _Need(), list(m.tasks), list(m.supervisor.states)
    initial = m.supervisor.initial
    need(initial in states, ("supervisor", "initial"), f"no state named {initial!r}{near(initial, states)}")
    method = m.coordination.method
    for sname, state in m.supervisor.states.items():
        where = ("supervisor", "states", sname)
        need(bool(state.stack), (*where, "stack"), "expected at least one level (a list of task names)")
        seen: dict[str, tuple[int, int]] = {}
        for k, level in enumerate(state.stack):
            for j, tname in enumerate(level):
                need(
                    tname not in seen,
                    (*where, "stack", k, j),
                    f"task {tname!r} is in this stack already, at {seen.get(tname)}",
                )
                seen.setdefault(tname, (k, j))
        for k, level in enumerate(state.stack):
            need(bool(level), (*where, "stack", k), "expected at least one task name")
            for j, tname in enumerate(level):
                need(tname in tasks, (*where, "stack", k, j), f"no task named {tname!r}{near(tname, tasks)}")
                need(
                    tname not in tasks or not m.tasks[tname].set_based or method in QP_METHODS,
                    (*where, "stack", k, j),
                    f"task {tname!r} is set-based (inequality rows): it needs coordination.method hqp or weighted, "
                    f"found {method}",
                )
        for tname in state.gains:
            need(tname in tasks, (*where, "gains", tname), f"no task named {tname!r}{near(tname, tasks)}")
    return need.found


def _transitions(m: MissionSpec) -> Found:
    """Each transition's states, and what its condition needs of the file."""
    need, states = _Need(), list(m.supervisor.states)
    for i, tr in enumerate(m.supervisor.transitions):
        where = ("supervisor", "transitions", i)
        need(tr.from_ in states, (*where, "from"), f"no state named {tr.from_!r}{near(tr.from_, states)}")
        need(tr.to in states, (*where, "to"), f"no state named {tr.to!r}{near(tr.to, states)}")
        for path, ok, message in condition(tr.when).problems(m):
            need(ok, (*where, "when", *path), message)
    return need.found


def _obstacles(m: MissionSpec) -> Found:
    """Every obstacle a name of its own (a task names one)."""
    names = [o.name for o in m.world.obstacles]
    return [
        (("world", "obstacles", i, "name"), f"duplicate obstacle name {names[i]!r}, first at world.obstacles[{j}]")
        for i, j in same_names(names)
    ]


def _coordination(m: MissionSpec) -> Found:
    """The weights name tasks; a back-end only for the methods that solve QPs."""
    need, tasks, c = _Need(), list(m.tasks), m.coordination
    key = "weights" if c.renamed else "alphas"  # the file's own key
    for tname in c.alphas:
        need(tname in tasks, ("coordination", key, tname), f"no task named {tname!r}{near(tname, tasks)}")
    need(
        c.solver is None or c.method in QP_METHODS,
        ("coordination", "solver"),
        f"a solver applies to methods hqp and weighted, found method {c.method}",
    )
    size = len(m.team.names()) if m.team is not None else 1
    need(
        c.solving == "decentralised" or size <= MAX_CENTRAL,
        ("coordination", "solving"),
        f"a central hierarchy takes at most {MAX_CENTRAL} robots (its team rows are dense), found {size}: "
        "solving: decentralised takes up to 10 000",
    )
    if c.solving == "decentralised":
        need(m.team is not None, ("coordination", "solving"), "decentralised solving needs a team, found one robot")
        need(
            c.method in DECENTRALISED_METHODS,
            ("coordination", "solving"),
            f"decentralised solving takes method {', '.join(DECENTRALISED_METHODS)}, found {c.method}",
        )
        for tname, spec in m.tasks.items():
            need(
                not spec.team_only or spec.type in DECENTRALISED_TEAM_TASKS,
                ("tasks", tname, "type"),
                f"decentralised solving splits the team tasks {', '.join(DECENTRALISED_TEAM_TASKS)}, found {spec.type}",
            )
    return need.found


def _robot(m: MissionSpec) -> Found:
    """What a robot's model and control point need of each other."""
    need = _Need()
    robot, where = (m.robot, ("robot",)) if m.robot is not None else (m.team.robot, ("team", "robot"))
    need(
        robot.motor_time_constant is None or robot.model == "differential_drive",
        (*where, "motor_time_constant"),
        f"a motor lag needs robot.model differential_drive, found {robot.model}",
    )
    need(
        robot.control_point.type != "body_velocity" or robot.control_point.offset > 0,
        (*where, "control_point", "offset"),
        "a body_velocity control point needs an offset > 0 (u = (v, offset * omega)), found 0",
    )
    wheels = robot.model == "differential_drive" or robot.control_point.type == "wheels" or robot.quantized
    need(
        not wheels or robot.preset is not None,
        (*where, "preset"),
        "a differential drive, wheel-speed control or quantisation needs a preset (khepera_ii)",
    )
    return need.found


def team_references(m: MissionSpec) -> Found:
    """A team's names, and which tasks may be used with or without one."""
    out: Found = []
    if m.team is None:
        for tname, t in m.tasks.items():
            if t.team_only:
                out.append((("tasks", tname, "type"), f"a {t.type} task is a team task: it needs team, not robot"))
            if t.robots is not None:
                out.append((("tasks", tname, "robots"), "robots applies to team missions (this one has robot)"))
        return out
    names = m.team.names()
    if m.team.robots is not None:
        out += [
            (("team", "robots", i, "name"), f"duplicate robot name {names[i]!r}, first at robots[{j}]")
            for i, j in same_names(names)
        ]
    if m.world.ball is not None:
        out.append((("world", "ball"), "a team mission has no ball (the kick missions are single-robot)"))
    for tname, t in m.tasks.items():
        for i, r in enumerate(t.robots or []):
            if r not in names:
                out.append((("tasks", tname, "robots", i), f"no robot named {r!r} in the team{near(r, names)}"))
            elif t.robots.index(r) != i:
                out.append((("tasks", tname, "robots", i), f"robot {r!r} is listed twice"))
        if t.robots is not None and not t.robots:
            out.append((("tasks", tname, "robots"), "expected at least one robot name"))
    return out


def warnings_of(mission: MissionSpec) -> list[str]:
    """What is valid but likely not meant, as ``key.path: message``.

    Two obstacles whose safety circles overlap leave no passage between them (a
    robot sent between them is pushed both ways); a robot that starts inside a
    safety circle is pushed out at the task's rate from the first step; a set-based
    row that appears where it already binds jolts; robots that start closer than
    they keep apart are pushed apart.
    """
    if isinstance(mission, IrsimMissionSpec):
        return []  # the world's robots and obstacles are IR-SIM's to check
    out = [
        f"coordination.{old}: now coordination.{new} (the old name is read for one release)"
        for old, new in mission.coordination.renamed
    ]
    out += _overlapping_circles(mission) + _starts_inside(mission) + _rows_that_jolt(mission)
    return out + _robots_too_close(mission, MAX_PROBLEMS - len(out))


def _overlapping_circles(mission: MissionSpec) -> list[str]:
    safe = mission.safe_distances()
    points = [(k, o) for k, o in enumerate(mission.world.obstacles) if o.name in safe and not o.is_shape]
    out = []
    for a, (i, p) in enumerate(points):
        for j, q in points[a + 1 :]:
            gap = math.dist(p.center, q.center)
            if gap < safe[p.name] + safe[q.name]:
                out.append(
                    f"world.obstacles[{i}], world.obstacles[{j}]: the safety circles of {p.name!r} "
                    f"({100 * safe[p.name]:g} cm) and {q.name!r} ({100 * safe[q.name]:g} cm) overlap: their centres "
                    f"are {100 * gap:.1f} cm apart, so no path keeps both distances between them"
                )
    return out


def _starts_inside(mission: MissionSpec) -> list[str]:
    safe = mission.safe_distances()
    if mission.robot is not None:
        starts = [("robot.pose", "the robot", mission.robot.pose[:2])]
    else:
        key = "team.robots[{}].pose" if mission.team.robots is not None else "team.pattern ({})"
        starts = [(key.format(i), f"robot {name!r}", pose[:2]) for i, (name, pose) in enumerate(mission.team.members())]
    out = []
    for where, who, xy in starts:
        for k, o in enumerate(mission.world.obstacles):
            d = float(o.distances(xy)) if o.name in safe else math.inf
            if d < safe.get(o.name, 0.0):
                out.append(
                    f"{where}: {who} starts {100 * d:.1f} cm from {o.name!r} (world.obstacles[{k}]), inside "
                    f"its {100 * safe[o.name]:g} cm safe distance"
                )
    return out


def _rows_that_jolt(mission: MissionSpec) -> list[str]:
    robot = mission.vehicle
    offset = robot.control_point.offset if robot.control_point.type != "holonomic" else 0.0
    top = math.hypot(robot.v_max, offset * robot.omega_max)  # the controlled point's top speed [m/s]
    out = []
    for name, t in mission.tasks.items():
        det = getattr(t, "detection_distance", None)
        if not t.set_based or det is None:
            continue
        closing = t.closing_bodies * top  # two robots of a pair close on each other
        if t.gain * (det - t.safe_distance) < closing * (1 - 1e-9):
            out.append(
                f"tasks.{name}.detection_distance: a row appears at {100 * det:g} cm where it allows "
                f"{t.gain * (det - t.safe_distance):.3g} m/s toward the bound, less than the "
                f"{closing:.3g} m/s the robots can close at: it may bind the moment it appears (a jolt); "
                f"detection_distance >= {t.safe_distance + closing / t.gain:.3g} m makes it slack then"
            )
    return out


def _robots_too_close(mission: MissionSpec, room: int) -> list[str]:
    apart = [d for d in (t.robot_distance() for t in mission.tasks.values()) if d is not None]
    if mission.team is None or not apart:
        return []
    d_min = max(apart)
    xy = np.array([pose[:2] for _, pose in mission.team.members()])
    names = mission.team.names()
    out = []
    from scipy.spatial import cKDTree  # here, not at import: a run without a team never loads scipy.spatial

    for i, j in sorted(cKDTree(xy).query_pairs(d_min)):  # a k-d tree: a team of 10 000 has 5e7 pairs
        gap = float(np.hypot(*(xy[i] - xy[j])))
        if gap >= d_min:
            continue
        if len(out) >= max(room, 0):
            out.append("... and more robots start too close (the run pushes them apart)")
            break
        out.append(
            f"team: robots {names[i]!r} and {names[j]!r} start {100 * gap:.1f} cm apart, inside the "
            f"{100 * d_min:g} cm they keep from each other (the run pushes them apart)"
        )
    return out
