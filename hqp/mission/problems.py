"""What is wrong with a mission file, and where: the problem type, its key path and line, pydantic's errors read.

A :class:`Where` carries what locates a problem (the file, its YAML node graph, the keys
``--set`` replaced), so that every check names the file, the key path and the line.
"""

from __future__ import annotations

import reprlib
from dataclasses import dataclass
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from ..errors import InputError
from . import schema
from .names import near
from .task_types import TASK_TYPES

#: most problems listed in one error
MAX_PROBLEMS = 20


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

_REPR = reprlib.Repr()  # keyword arguments need Python 3.12
_REPR.maxlevel, _REPR.maxdict, _REPR.maxlist, _REPR.maxtuple, _REPR.maxstring, _REPR.maxother = 2, 4, 4, 4, 50, 50


def key_path(loc: tuple[Any, ...]) -> str:
    """``tasks.goal.gain``, ``team.robots[2].pose``: a location as the file's key path."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def line_of(node: yaml.Node | None, loc: tuple[Any, ...]) -> int | None:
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


def found(value: Any) -> str:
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


def from_pydantic(err: ValidationError, root: yaml.Node | None) -> list[Problem]:
    """Pydantic's errors as the file's problems: key paths, lines, what was expected and found."""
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
                msg += f", found {found(e['input'])}"
        problems.append(Problem(key_path(clean), line_of(root, clean), msg))
    return problems


def validated(model: type, data: dict, root: yaml.Node | None, file: str, changed: list[str]) -> Any:
    """``model.model_validate(data)``, its problems named by the file's key paths and lines."""
    try:
        return model.model_validate(data)
    except ValidationError as err:
        problems = [from_override(p, changed) for p in from_pydantic(err, root)]
        if len(problems) > MAX_PROBLEMS:
            more = len(problems) - MAX_PROBLEMS
            problems = [*problems[:MAX_PROBLEMS], Problem("", None, f"... and {more} more problems")]
        raise MissionError(file, problems) from None


def from_override(problem: Problem, changed: list[str]) -> Problem:
    """A problem at or under a key ``--set`` replaced: no file line (the value is not the file's)."""
    for key in changed:
        if problem.path == key or problem.path.startswith((key + ".", key + "[")):
            return Problem(problem.path, None, f"{problem.message} (the value given by --set)")
    return problem


@dataclass
class Where:
    """What locates a problem: the file, its YAML node graph, the key paths ``--set`` replaced."""

    file: str
    root: yaml.Node | None
    changed: list[str]

    def problem(self, loc: tuple[Any, ...], message: str) -> Problem:
        """The problem at key path ``loc``, with its line (none for a value ``--set`` gave)."""
        return from_override(Problem(key_path(loc), line_of(self.root, loc), message), self.changed)

    def error(self, found: list[tuple[tuple[Any, ...], str]]) -> MissionError:
        """A :class:`MissionError` of ``(key path, message)`` problems, the first :data:`MAX_PROBLEMS` of them."""
        return MissionError(self.file, [self.problem(loc, msg) for loc, msg in found][:MAX_PROBLEMS])

    def validated(self, model: type, data: dict) -> Any:
        """``model.model_validate(data)``, its problems named by the file's key paths and lines."""
        return validated(model, data, self.root, self.file, self.changed)
