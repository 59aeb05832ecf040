"""Load and check a mission file: safe YAML, the schema, then the cross-references.

A mission file is data. It is parsed with PyYAML's safe loader (no tag can build a
Python object, let alone run code) and validated by :mod:`hqp.mission.schema`.
Every problem is reported with the file, the key path, the line where it can be
found, what was expected and what was found; unknown keys and dangling names come
with the nearest known name.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from ..errors import InputError
from . import schema
from .schema import MissionSpec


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
    for obj in vars(schema).values():
        if isinstance(obj, type) and issubclass(obj, BaseModel):
            for name, field in obj.model_fields.items():
                names.add(field.alias or name)
    return sorted(names)


VOCABULARY = _vocabulary()


def _near(word: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(str(word), choices, n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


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
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _clean(loc: tuple[Any, ...]) -> tuple[Any, ...]:
    """The YAML key path of a pydantic location: drop the union branches and tags pydantic inserts."""
    out = []
    for i, part in enumerate(loc):
        if isinstance(part, str) and ("[" in part or part.startswith("function-")):
            continue  # a union branch such as 'tuple[float, float]'
        if i == 2 and loc[0] == "tasks" and part in _TASK_TYPES:
            continue  # the discriminator tag of tasks.NAME
        out.append(part)
    return tuple(out)


_TASK_TYPES = {"obstacle_avoidance", "obstacle_clearance", "move_to_goal", "execute_kick", "stay_in_field"}


def _from_pydantic(err: ValidationError, root: yaml.Node | None) -> list[Problem]:
    problems = []
    for e in err.errors():
        clean = _clean(tuple(e["loc"]))
        kind = e["type"]
        if kind == "extra_forbidden":
            key = clean[-1] if clean else "?"
            msg = f"unknown key {key!r}{_near(key, VOCABULARY)}"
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
    obstacles = [o.name for o in m.world.obstacles]
    w = m.world

    def need(cond: bool, loc: tuple[Any, ...], msg: str) -> None:
        if not cond:
            out.append((loc, msg))

    need(
        m.supervisor.initial in states,
        ("supervisor", "initial"),
        f"no state named {m.supervisor.initial!r}{_near(m.supervisor.initial, states)}",
    )
    set_based = {"obstacle_clearance", "stay_in_field"}
    for sname, state in m.supervisor.states.items():
        for k, level in enumerate(state.stack):
            need(bool(level), ("supervisor", "states", sname, "stack", k), "expected at least one task name")
            for j, tname in enumerate(level):
                need(
                    tname in tasks,
                    ("supervisor", "states", sname, "stack", k, j),
                    f"no task named {tname!r}{_near(tname, tasks)}",
                )
                if tname in tasks and m.tasks[tname].type in set_based:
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
                f"no task named {tname!r}{_near(tname, tasks)}",
            )
    for i, tr in enumerate(m.supervisor.transitions):
        need(
            tr.from_ in states,
            ("supervisor", "transitions", i, "from"),
            f"no state named {tr.from_!r}{_near(tr.from_, states)}",
        )
        need(tr.to in states, ("supervisor", "transitions", i, "to"), f"no state named {tr.to!r}{_near(tr.to, states)}")
        _check_condition(tr.when, ("supervisor", "transitions", i, "when"), m, need)
    for tname, t in m.tasks.items():
        loc = ("tasks", tname)
        if t.type in ("obstacle_avoidance", "obstacle_clearance"):
            if t.obstacle == "ball":
                need(w.ball is not None, (*loc, "obstacle"), "obstacle 'ball' needs world.ball")
            else:
                need(
                    t.obstacle in obstacles,
                    (*loc, "obstacle"),
                    f"no obstacle named {t.obstacle!r} in world.obstacles{_near(t.obstacle, obstacles)}",
                )
        if t.type == "obstacle_avoidance":
            need(
                t.detection_distance >= t.safe_distance,
                (*loc, "detection_distance"),
                f"expected detection_distance >= safe_distance ({t.safe_distance}), found {t.detection_distance}",
            )
        if t.type == "move_to_goal" and t.target == "kick_point":
            need(
                w.ball is not None and w.goal is not None,
                (*loc, "target"),
                "target 'kick_point' needs world.ball and world.goal",
            )
        if t.type == "move_to_goal" and t.target == "rest":
            need(w.rest is not None, (*loc, "target"), "target 'rest' needs world.rest")
        if t.type == "execute_kick":
            need(w.ball is not None and w.goal is not None, loc, "execute_kick needs world.ball and world.goal")
        if t.type == "stay_in_field":
            need(w.field is not None, loc, "stay_in_field needs world.field")
    for tname in m.coordination.weights:
        need(tname in tasks, ("coordination", "weights", tname), f"no task named {tname!r}{_near(tname, tasks)}")
    if m.coordination.solver is not None:
        need(
            m.coordination.method in ("hqp", "weighted"),
            ("coordination", "solver"),
            f"a solver applies to methods hqp and weighted, found method {m.coordination.method}",
        )
    if m.robot.model == "differential_drive" or m.robot.control_point.type == "wheels" or m.robot.quantized:
        need(
            m.robot.preset is not None,
            ("robot", "preset"),
            "a differential drive, wheel-speed control or quantisation needs a preset (khepera_ii)",
        )
    return out


def _check_condition(c: schema.Condition, loc: tuple[Any, ...], m: MissionSpec, need: Any) -> None:
    if c.reached is not None:
        t = m.tasks.get(c.reached.task)
        need(
            t is not None and t.type == "move_to_goal",
            (*loc, "reached", "task"),
            f"expected the name of a move_to_goal task, found {c.reached.task!r}{_near(c.reached.task, list(m.tasks))}",
        )
    if c.ball_in_goal is not None:
        need(
            m.world.ball is not None and m.world.goal is not None,
            (*loc, "ball_in_goal"),
            "needs world.ball and world.goal",
        )
    if c.ball_out_of_field is not None:
        need(
            m.world.ball is not None and m.world.field is not None,
            (*loc, "ball_out_of_field"),
            "needs world.ball and world.field",
        )
    if c.ball_stopped is not None:
        need(m.world.ball is not None, (*loc, "ball_stopped"), "needs world.ball")
    for key in ("all", "any"):
        for i, sub in enumerate(getattr(c, key) or []):
            _check_condition(sub, (*loc, key, i), m, need)
    if c.not_ is not None:
        _check_condition(c.not_, (*loc, "not"), m, need)


def parse_mission(text: str, file: str = "<mission>") -> MissionSpec:
    """Validate mission text; raises :class:`MissionError` listing every problem found."""
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.load(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        line = exc.problem_mark.line + 1 if exc.problem_mark else None
        what = exc.problem or str(exc)
        if "could not determine a constructor" in str(exc):
            what = f"tags that build objects are not allowed in a mission file ({what})"
        raise MissionError(file, [Problem("", line, f"not valid YAML: {what}")]) from None
    except yaml.YAMLError as exc:
        raise MissionError(file, [Problem("", None, f"not valid YAML: {exc}")]) from None
    if data is None:
        raise MissionError(file, [Problem("", None, "the file is empty: expected a mapping of sections")])
    if not isinstance(data, dict):
        raise MissionError(file, [Problem("", 1, f"expected a mapping of sections, found {type(data).__name__}")])
    try:
        mission = MissionSpec.model_validate(data)
    except ValidationError as err:
        raise MissionError(file, _from_pydantic(err, root)) from None
    refs = _cross_references(mission)
    if refs:
        raise MissionError(file, [Problem(_path(loc), _line(root, loc), msg) for loc, msg in refs])
    return mission


def load_mission(path: str | Path) -> MissionSpec:
    """Read and validate a mission file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MissionError(str(p), [Problem("", None, "no such file")]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MissionError(str(p), [Problem("", None, f"cannot read: {exc}")]) from None
    return parse_mission(text, str(p))
