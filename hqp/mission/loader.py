"""Load and check a mission file: safe YAML, the schema, then the cross-references.

A mission file is data. It is parsed with PyYAML's safe loader (no tag can build a
Python object, let alone run code) and validated by :mod:`hqp.mission.schema`.
Every problem is reported with the file, the key path, the line where it can be
found, what was expected and what was found; unknown keys and dangling names come
with the nearest known name.

Hostile or sloppy files are refused before they can cost time or memory: a file
larger than :data:`MAX_BYTES`, more than :data:`MAX_NODES` YAML nodes (counted on
the parser's event stream, before anything is built), aliases that expand to more
than :data:`MAX_NODES` nodes (a "billion laughs": the expansion is counted on the
shared node graph, never performed), and a key given twice in one mapping (YAML
would silently keep the last). Messages show values through a bounded ``repr``.
"""

from __future__ import annotations

import math
import reprlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import BaseModel, ValidationError

from ..errors import InputError
from . import schema
from .conditions import condition
from .irsim_schema import IrsimControllerSpec, IrsimMissionSpec, IrsimTeamMissionSpec
from .names import near
from .schema import MissionSpec
from .task_types import TASK_TYPES


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a mission file."""

    path: str
    line: int | None
    message: str

    def format(self, file: str) -> str:
        where = f"{file}:{self.line}" if self.line else file
        return f"{where}: {self.path or '(top level)'}: {self.message}"


class MissionError(InputError):
    """A mission file is malformed; ``problems`` lists what and where."""

    def __init__(self, file: str, problems: list[Problem]) -> None:
        self.file = file
        self.problems = problems
        super().__init__("\n".join(p.format(file) for p in problems))


def _vocabulary() -> list[str]:
    names: set[str] = set()
    for obj in [*vars(schema).values(), *TASK_TYPES.values()]:
        if isinstance(obj, type) and issubclass(obj, BaseModel):
            for name, field in obj.model_fields.items():
                names.add(field.alias or name)
    return sorted(names)


VOCABULARY = _vocabulary()

#: largest mission file read [bytes]: the shipped ones are a few KB, a 1000-robot team listed
#: robot by robot is about 100 KB
MAX_BYTES = 1_000_000
#: most YAML nodes a mission may have, as written and with its aliases expanded (the
#: shipped ones have a few hundred); parsing and validating this many takes about a second
MAX_NODES = 100_000
#: most problems listed in one error
MAX_PROBLEMS = 20
#: the parser: libyaml's when PyYAML was built with it (ten times faster, and it bounds
#: nesting depth itself), else the pure-Python one
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

_REPR = reprlib.Repr()  # keyword arguments need Python 3.12
_REPR.maxlevel, _REPR.maxdict, _REPR.maxlist, _REPR.maxtuple, _REPR.maxstring, _REPR.maxother = 2, 4, 4, 4, 50, 50


def _path(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _line(node: yaml.Node | None, loc: tuple[Any, ...]) -> int | None:
    """Line of the deepest node along ``loc`` (1-based)."""
    best = node.start_mark.line + 1 if node is not None else None
    for part in loc:
        if isinstance(node, yaml.MappingNode):
            match = next((v for k, v in node.value if k.value == str(part)), None)
            if match is None:
                key = next((k for k, _ in node.value if k.value == str(part)), None)
                return key.start_mark.line + 1 if key is not None else best
            node = match
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int) and part < len(node.value):
            node = node.value[part]
        else:
            continue  # a discriminator tag or a union branch: not a YAML level
        best = node.start_mark.line + 1
    return best


def _found(value: Any) -> str:
    """A short view of a value: bounded in depth and length, whatever its size (aliases share subtrees)."""
    text = _REPR.repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _clean(loc: tuple[Any, ...]) -> tuple[Any, ...]:
    """The YAML key path of a pydantic location: drop the union branches and tags pydantic inserts."""
    out = []
    for i, part in enumerate(loc):
        if isinstance(part, str) and ("[" in part or part.startswith("function-")):
            continue  # a union branch such as 'tuple[float, float]'
        if i == 2 and loc[0] == "tasks" and part in TASK_TYPES:
            continue  # the discriminator tag of tasks.NAME
        out.append(part)
    return tuple(out)


def _from_pydantic(err: ValidationError, root: yaml.Node | None) -> list[Problem]:
    problems = []
    for e in err.errors():
        clean = _clean(tuple(e["loc"]))
        kind = e["type"]
        if kind == "extra_forbidden":
            key = clean[-1] if clean else "?"
            msg = f"unknown key {key!r}{near(key, VOCABULARY)}"
        elif kind == "missing":
            msg = "missing key"
        else:
            msg = e["msg"].removeprefix("Value error, ").replace("Input should be", "expected")
            if "found" not in msg and "input" in e:
                msg += f", found {_found(e['input'])}"
        problems.append(Problem(_path(clean), _line(root, clean), msg))
    return problems


def _cross_references(m: MissionSpec) -> list[tuple[tuple[Any, ...], str]]:
    """Names that must exist elsewhere in the file, and combinations that cannot work."""
    out: list[tuple[tuple[Any, ...], str]] = []
    tasks, states = list(m.tasks), list(m.supervisor.states)

    def need(cond: bool, loc: tuple[Any, ...], msg: str) -> None:
        if not cond:
            out.append((loc, msg))

    need(
        m.supervisor.initial in states,
        ("supervisor", "initial"),
        f"no state named {m.supervisor.initial!r}{near(m.supervisor.initial, states)}",
    )
    for sname, state in m.supervisor.states.items():
        for k, level in enumerate(state.stack):
            need(bool(level), ("supervisor", "states", sname, "stack", k), "expected at least one task name")
            for j, tname in enumerate(level):
                need(
                    tname in tasks,
                    ("supervisor", "states", sname, "stack", k, j),
                    f"no task named {tname!r}{near(tname, tasks)}",
                )
                if tname in tasks and m.tasks[tname].set_based:
                    need(
                        m.coordination.method in ("hqp", "weighted"),
                        ("supervisor", "states", sname, "stack", k, j),
                        f"task {tname!r} is set-based (inequality rows): it needs coordination.method hqp or "
                        f"weighted, found {m.coordination.method}",
                    )
        for tname in state.gains:
            need(
                tname in tasks,
                ("supervisor", "states", sname, "gains", tname),
                f"no task named {tname!r}{near(tname, tasks)}",
            )
    for i, tr in enumerate(m.supervisor.transitions):
        need(
            tr.from_ in states,
            ("supervisor", "transitions", i, "from"),
            f"no state named {tr.from_!r}{near(tr.from_, states)}",
        )
        need(tr.to in states, ("supervisor", "transitions", i, "to"), f"no state named {tr.to!r}{near(tr.to, states)}")
        for path, ok, message in condition(tr.when).problems(m):
            need(ok, ("supervisor", "transitions", i, "when", *path), message)
    for tname, t in m.tasks.items():
        out += [(("tasks", tname, *loc), msg) for loc, msg in t.check(m)]
    for tname in m.coordination.weights:
        need(tname in tasks, ("coordination", "weights", tname), f"no task named {tname!r}{near(tname, tasks)}")
    if m.coordination.solver is not None:
        need(
            m.coordination.method in ("hqp", "weighted"),
            ("coordination", "solver"),
            f"a solver applies to methods hqp and weighted, found method {m.coordination.method}",
        )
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
    if robot.model == "differential_drive" or robot.control_point.type == "wheels" or robot.quantized:
        need(
            robot.preset is not None,
            (*where, "preset"),
            "a differential drive, wheel-speed control or quantisation needs a preset (khepera_ii)",
        )
    out += _team_references(m)
    return out


def _team_references(m: MissionSpec) -> list[tuple[tuple[Any, ...], str]]:
    """A team's names, and which tasks may be used with or without one."""
    out: list[tuple[tuple[Any, ...], str]] = []
    if m.team is None:
        for tname, t in m.tasks.items():
            if t.team_only:
                out.append((("tasks", tname, "type"), f"a {t.type} task is a team task: it needs team, not robot"))
            if t.robots is not None:
                out.append((("tasks", tname, "robots"), "robots applies to team missions (this one has robot)"))
        return out
    names = m.team.names()
    if m.team.robots is not None:
        first: dict[str, int] = {}
        for i, name in enumerate(names):
            if name in first:
                out.append(
                    (("team", "robots", i, "name"), f"duplicate robot name {name!r}, first at robots[{first[name]}]")
                )
            first.setdefault(name, i)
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
    safety circle is pushed out at the task's rate from the first step.
    """
    if isinstance(mission, IrsimMissionSpec):
        return []  # the world's robots and obstacles are IR-SIM's to check
    safe = mission.safe_distances()
    obstacles = [(k, o) for k, o in enumerate(mission.world.obstacles) if o.name in safe]
    points = [(k, o) for k, o in obstacles if not o.is_shape]  # the circles' overlap: point obstacles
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
    if mission.robot is not None:
        starts = [("robot.pose", "the robot", mission.robot.pose[:2])]
    else:
        key = "team.robots[{}].pose" if mission.team.robots is not None else "team.pattern ({})"
        starts = [(key.format(i), f"robot {name!r}", pose[:2]) for i, (name, pose) in enumerate(mission.team.members())]
    for where, who, xy in starts:
        for k, o in obstacles:
            d = float(o.distances(xy))
            if d < safe[o.name]:
                out.append(
                    f"{where}: {who} starts {100 * d:.1f} cm from {o.name!r} (world.obstacles[{k}]), inside "
                    f"its {100 * safe[o.name]:g} cm safe distance"
                )
    robot = mission.vehicle
    offset = robot.control_point.offset if robot.control_point.type != "holonomic" else 0.0
    top = math.hypot(robot.v_max, offset * robot.omega_max)  # the controlled point's top speed [m/s]
    for name, t in mission.tasks.items():
        det = getattr(t, "detection_distance", None)
        if t.set_based and det is not None:
            closing = t.closing_bodies * top  # two robots of a pair close on each other
            if t.gain * (det - t.safe_distance) < closing * (1 - 1e-9):
                out.append(
                    f"tasks.{name}.detection_distance: a row appears at {100 * det:g} cm where it allows "
                    f"{t.gain * (det - t.safe_distance):.3g} m/s toward the bound, less than the "
                    f"{closing:.3g} m/s the robots can close at: it may bind the moment it appears (a jolt); "
                    f"detection_distance >= {t.safe_distance + closing / t.gain:.3g} m makes it slack then"
                )
    apart = [d for d in (t.robot_distance() for t in mission.tasks.values()) if d is not None]
    if mission.team is not None and apart:
        d_min = max(apart)
        xy = np.array([pose[:2] for _, pose in mission.team.members()])
        names = mission.team.names()
        gaps = np.linalg.norm(xy[:, None] - xy[None], axis=2)
        for i, j in zip(*np.nonzero(np.triu(gaps < d_min, k=1))):
            if len(out) >= MAX_PROBLEMS:
                out.append("... and more robots start too close (the run pushes them apart)")
                break
            out.append(
                f"team: robots {names[i]!r} and {names[j]!r} start {100 * gaps[i, j]:.1f} cm apart, inside the "
                f"{100 * d_min:g} cm they keep from each other (the run pushes them apart)"
            )
    return out


def _yaml(text: str, file: str) -> tuple[yaml.Node | None, Any]:
    """The node graph and the data of ``text``, once the limits of the module docstring hold."""
    try:
        for events, _ in enumerate(yaml.parse(text, Loader=_LOADER), start=1):
            if events > MAX_NODES:
                raise MissionError(
                    file, [Problem("", None, f"more than {MAX_NODES} YAML nodes; a mission file has hundreds")]
                )
        loader = _LOADER(text)
        try:
            root = loader.get_single_node()
            _check_graph(root, file)
            data = loader.construct_document(root) if root is not None else None
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as exc:
        line = exc.problem_mark.line + 1 if exc.problem_mark else None
        what = exc.problem or str(exc)
        if "could not determine a constructor" in str(exc):
            what = f"tags that build objects are not allowed in a mission file ({what})"
        raise MissionError(file, [Problem("", line, f"not valid YAML: {what}")]) from None
    except yaml.YAMLError as exc:
        raise MissionError(file, [Problem("", None, f"not valid YAML: {_found(str(exc))}")]) from None
    except RecursionError:
        raise MissionError(file, [Problem("", None, "not valid YAML: nested too deeply")]) from None
    return root, data


def _check_graph(root: yaml.Node | None, file: str) -> None:
    """Refuse duplicate keys and alias expansions beyond :data:`MAX_NODES` (the graph is walked once)."""
    if root is None:
        return
    sizes: dict[int, int] = {}
    problems: list[Problem] = []

    def size(node: yaml.Node, path: str) -> int:
        """Nodes in ``node`` with its aliases expanded; records duplicate keys on the way."""
        known = sizes.get(id(node))
        if known is not None:
            return known
        sizes[id(node)] = 1  # a cycle (impossible in YAML, cheap to guard) counts once
        total = 1
        if isinstance(node, yaml.MappingNode):
            seen: dict[str, int] = {}
            for key, value in node.value:
                name = key.value if isinstance(key, yaml.ScalarNode) else None
                where = f"{path}.{name}" if path else str(name)
                if name is not None and name != "<<":
                    if name in seen:
                        problems.append(
                            Problem(where, key.start_mark.line + 1, f"duplicate key, first at line {seen[name]}")
                        )
                    else:
                        seen[name] = key.start_mark.line + 1
                total += size(key, where) + size(value, where)
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                total += size(item, f"{path}[{i}]")
        sizes[id(node)] = total
        return total

    expanded = size(root, "")
    if problems:
        raise MissionError(file, problems[:MAX_PROBLEMS])
    if expanded > MAX_NODES:
        # name the top-level section that expands the most
        where, line, most = "", None, 0
        if isinstance(root, yaml.MappingNode):
            for key, value in root.value:
                if sizes[id(value)] > most:
                    where, line, most = str(key.value), value.start_mark.line + 1, sizes[id(value)]
        raise MissionError(
            file,
            [
                Problem(
                    where,
                    line,
                    f"its aliases expand to {most:.3g} YAML nodes, more than the {MAX_NODES} a mission file may have",
                )
            ],
        )


def parse_override(text: str) -> tuple[tuple[str | int, ...], Any]:
    """``"key.path=value"`` (``--set``): the key path (list items by index) and the value, read as YAML data."""
    key, sep, value = text.partition("=")
    parts = tuple(int(p) if p.isdigit() else p for p in key.strip().split("."))
    if not sep or not key.strip() or any(p == "" for p in parts):
        raise MissionError("--set", [Problem("", None, f"expected key.path=value, found {_found(text)}")])
    root, data = _yaml(value, "--set")
    del root
    return parts, data


def _apply(data: dict, key: tuple[str | int, ...], value: Any) -> str | None:
    """Set ``data[key] = value``, making missing mappings on the way; a message when the path cannot exist."""
    node: Any = data
    for i, part in enumerate(key[:-1]):
        if isinstance(node, dict):
            node = node.setdefault(part, {}) if not isinstance(part, int) else None
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            node = node[part]
        else:
            node = None
        if node is None or not isinstance(node, (dict, list)):
            return f"{_path(key[: i + 1])} is not a mapping or a list in the file"
    last = key[-1]
    in_mapping = isinstance(node, dict) and not isinstance(last, int)
    if not (in_mapping or (isinstance(node, list) and isinstance(last, int) and last < len(node))):
        what = "a list" if isinstance(node, list) else "a mapping"
        return f"{_path(key[:-1]) or 'the file'} is {what}, which has no item {last!r}"
    node[last] = value
    return None


def parse_mission(text: str, file: str = "<mission>", overrides: Sequence[str] = ()) -> MissionSpec | IrsimMissionSpec:
    """Validate mission text; raises :class:`MissionError` listing every problem found.

    ``overrides`` are ``--set key.path=value`` strings, applied to the file's data
    before it is validated; a problem they cause is reported as ``--set``'s, not the file's.
    """
    if len(text) > MAX_BYTES:
        raise MissionError(
            file, [Problem("", None, f"the file has {len(text)} characters; mission files are limited to {MAX_BYTES}")]
        )
    root, data = _yaml(text, file)
    if data is None:
        raise MissionError(file, [Problem("", None, "the file is empty: expected a mapping of sections")])
    if not isinstance(data, dict):
        raise MissionError(file, [Problem("", 1, f"expected a mapping of sections, found {type(data).__name__}")])
    changed = []
    for text_ in overrides:
        key, value = parse_override(text_)
        why = _apply(data, key, value)
        if why is not None:
            raise MissionError(file, [Problem(_path(key), None, f"--set {text_}: {why}")])
        changed.append(_path(key))
    sim = data.get("simulation")
    irsim = isinstance(sim, dict) and sim.get("engine") == "irsim"
    if irsim and ("tasks" in data or "supervisor" in data):
        return _irsim_team(data, root, file, changed)
    mission = _validated(IrsimMissionSpec if irsim else MissionSpec, data, root, file, changed)
    if irsim:
        return _irsim_world(mission, root, file, changed)
    refs = _cross_references(mission)
    if refs:
        problems = [_from_override(Problem(_path(loc), _line(root, loc), msg), changed) for loc, msg in refs]
        raise MissionError(file, problems[:MAX_PROBLEMS])
    return mission


def _irsim_world(mission: IrsimMissionSpec, root: yaml.Node | None, file: str, changed: list[str]) -> IrsimMissionSpec:
    """The mission with its world's path made absolute (relative to the mission file); the file must exist."""
    world = Path(mission.simulation.world)
    if not world.is_absolute():
        world = (Path(file).parent if file not in ("<mission>", "--set") else Path.cwd()) / world
    if not world.is_file():
        loc = ("simulation", "world")
        problem = Problem(_path(loc), _line(root, loc), f"no IR-SIM world file at {world}")
        raise MissionError(file, [_from_override(problem, changed)])
    return mission.model_copy(update={"simulation": mission.simulation.model_copy(update={"world": str(world)})})


def _validated(model: type, data: dict, root: yaml.Node | None, file: str, changed: list[str]) -> Any:
    """``model.model_validate(data)``, its problems named by the file's key paths and lines."""
    try:
        return model.model_validate(data)
    except ValidationError as err:
        problems = [_from_override(p, changed) for p in _from_pydantic(err, root)]
        if len(problems) > MAX_PROBLEMS:
            more = len(problems) - MAX_PROBLEMS
            problems = [*problems[:MAX_PROBLEMS], Problem("", None, f"... and {more} more problems")]
        raise MissionError(file, problems) from None


#: the team-mission sections an IR-SIM mission with tasks takes from the file as they are
_TEAM_SECTIONS = ("tasks", "supervisor", "coordination")


def _irsim_team(data: dict, root: yaml.Node | None, file: str, changed: list[str]) -> IrsimTeamMissionSpec:
    """An IR-SIM mission with tasks: the team mission of its tasks on the world's robots and circles.

    The file's own keys are checked as an IR-SIM mission's; its ``tasks``, ``supervisor``
    and ``coordination`` as a team mission's, with a team and obstacles read from the
    world (IR-SIM's names; a robot template of the body-velocity point ``controller.offset``
    ahead, the world's velocity range), so that a task naming a robot or an obstacle
    the world lacks is named.
    """
    problems = []
    for key in ("tasks", "supervisor"):
        if key not in data:
            problems.append(Problem(key, None, f"missing key: an IR-SIM mission with {_other(key)} needs {key} too"))
    controller = data.get("controller") if isinstance(data.get("controller"), dict) else {}
    for key in controller:  # the controller's own keys that do nothing here (an unknown key: the schema's message)
        if key != "offset" and key in IrsimControllerSpec.model_fields:
            loc = ("controller", key)
            why = "applies to the built-in hierarchy; with tasks only controller.offset does (the control point)"
            problems.append(_from_override(Problem(_path(loc), _line(root, loc), why), changed))
    if problems:
        raise MissionError(file, problems)
    own = _validated(IrsimMissionSpec, {k: v for k, v in data.items() if k not in _TEAM_SECTIONS}, root, file, changed)
    own = _irsim_world(own, root, file, changed)
    robots, obstacles, step_time = _irsim_contents(own, root, file)
    where = ("simulation", "world")
    if not robots:
        msg = "a mission with tasks drives the world's robots: the world has none"
        raise MissionError(file, [_from_override(Problem(_path(where), _line(root, where), msg), changed)])
    limits = {(r["v_max"], r["omega_max"]) for r in robots}
    if len(limits) > 1:
        msg = f"a mission with tasks takes one velocity range for every robot, the world's have {sorted(limits)}"
        raise MissionError(file, [_from_override(Problem(_path(where), _line(root, where), msg), changed)])
    ((v_max, omega_max),) = limits
    team_data = {
        "name": own.name,
        "description": own.description,
        "team": {
            "robot": {
                "model": "unicycle",
                "control_point": {"type": "body_velocity", "offset": own.controller.offset},
                "v_max": v_max,
                "omega_max": omega_max,
                "radius": max(r["radius"] for r in robots),
            },
            "robots": [{"name": r["name"], "pose": r["pose"]} for r in robots],
        },
        "world": {"obstacles": [_world_obstacle(o) for o in obstacles]},
        "lidar_robots": [r["name"] for r in robots if r["lidar"]],
        "simulation": {"dt": step_time, "duration": own.simulation.duration, "seed": own.simulation.seed},
        **{key: data[key] for key in _TEAM_SECTIONS if key in data},
        "outputs": data.get("outputs", {}),
        "irsim": own,
    }
    mission = _validated(IrsimTeamMissionSpec, team_data, root, file, changed)
    refs = _cross_references(mission)
    if refs:
        # the team and the obstacles are the world's: say so, with their names
        obstacle_names = ", ".join(o["name"] for o in obstacles) or "none"
        theirs = {
            "in world.obstacles": f"among the IR-SIM world's obstacles ({obstacle_names})",
            "in the team": f"among the IR-SIM world's robots ({', '.join(r['name'] for r in robots)})",
        }
        problems = []
        for loc, msg in refs:
            for ours, world in theirs.items():
                msg = msg.replace(ours, world)
            problems.append(_from_override(Problem(_path(loc), _line(root, loc), msg), changed))
        raise MissionError(file, problems[:MAX_PROBLEMS])
    return mission


def _world_obstacle(o: dict) -> dict:
    """An IR-SIM obstacle as a world.obstacles entry: a circle at its centre, a shape by its vertices."""
    if "vertices" in o:
        return {"name": o["name"], "vertices": o["vertices"], "closed": o["closed"]}
    return {"name": o["name"], "center": o["center"]}


def _other(key: str) -> str:
    return "a supervisor" if key == "tasks" else "tasks"


def _irsim_contents(
    mission: IrsimMissionSpec, root: yaml.Node | None, file: str
) -> tuple[list[dict], list[dict], float]:
    """The world's robots, obstacles and step [s] (:func:`hqp.integrations.irsim.read_world`), read by IR-SIM."""
    try:
        from ..integrations.irsim import import_irsim, read_world

        import_irsim()
    except ModuleNotFoundError:
        loc = ("simulation", "engine")
        why = "an IR-SIM mission needs the 'irsim' extra: pip install 'hqp-control[irsim]'"
        raise MissionError(file, [Problem(_path(loc), _line(root, loc), why)]) from None
    sim = mission.simulation  # the run's seed: the same robots where the world draws them at random
    return read_world(sim.world, sim.seed)


def _from_override(problem: Problem, changed: list[str]) -> Problem:
    """A problem at or under a key ``--set`` replaced: no file line (the value is not the file's)."""
    for key in changed:
        if problem.path == key or problem.path.startswith((key + ".", key + "[")):
            return Problem(problem.path, None, f"{problem.message} (the value given by --set)")
    return problem


def load_mission(path: str | Path, overrides: Sequence[str] = ()) -> MissionSpec | IrsimMissionSpec:
    """Read and validate a mission file (at most :data:`MAX_BYTES`), with ``--set`` overrides."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_BYTES:
            limit = f"mission files are limited to {MAX_BYTES / 1e6:g} MB"
            raise MissionError(str(p), [Problem("", None, f"the file is {size / 1e6:.1f} MB; {limit}")])
        with p.open("rb") as f:
            raw = f.read(MAX_BYTES + 1)
        text = raw.decode("utf-8")
    except FileNotFoundError:
        raise MissionError(str(p), [Problem("", None, "no such file")]) from None
    except IsADirectoryError:
        raise MissionError(str(p), [Problem("", None, "a directory, not a mission file")]) from None
    except UnicodeDecodeError as exc:
        raise MissionError(str(p), [Problem("", None, f"not UTF-8 text (byte {exc.start})")]) from None
    except OSError as exc:
        raise MissionError(str(p), [Problem("", None, f"cannot read: {exc.strerror or exc}")]) from None
    return parse_mission(text, str(p), overrides)
