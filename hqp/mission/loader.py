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

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from .checks import cross_references, warnings_of
from .irsim_loader import irsim_mission
from .irsim_schema import IrsimMissionSpec
from .problems import MAX_PROBLEMS, MissionError, Problem, Where, found, key_path
from .schema import MissionSpec

__all__ = ["MissionError", "Problem", "load_mission", "parse_mission", "parse_override", "warnings_of"]


#: largest mission file read [bytes]: the shipped ones are a few KB, a 1000-robot team listed
#: robot by robot is about 100 KB
MAX_BYTES = 1_000_000
#: most YAML nodes a mission may have, as written and with its aliases expanded (the
#: shipped ones have a few hundred); parsing and validating this many takes about a second
MAX_NODES = 100_000
#: the parser: libyaml's when PyYAML was built with it (ten times faster, and it bounds
#: nesting depth itself), else the pure-Python one
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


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
        raise MissionError(file, [Problem("", None, f"not valid YAML: {found(str(exc))}")]) from None
    except RecursionError:
        raise MissionError(file, [Problem("", None, "not valid YAML: nested too deeply")]) from None
    except ValueError as exc:  # a constructor's own limit, e.g. an integer of more than 4300 digits
        what = str(exc).split(";")[0][:150]
        raise MissionError(file, [Problem("", None, f"not valid YAML data: {what}")]) from None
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
        raise MissionError("--set", [Problem("", None, f"expected key.path=value, found {found(text)}")])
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
            return f"{key_path(key[: i + 1])} is not a mapping or a list in the file"
    last = key[-1]
    in_mapping = isinstance(node, dict) and not isinstance(last, int)
    if not (in_mapping or (isinstance(node, list) and isinstance(last, int) and last < len(node))):
        what = "a list" if isinstance(node, list) else "a mapping"
        return f"{key_path(key[:-1]) or 'the file'} is {what}, which has no item {last!r}"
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
            raise MissionError(file, [Problem(key_path(key), None, f"--set {text_}: {why}")])
        changed.append(key_path(key))
    where = Where(file, root, changed)
    sim = data.get("simulation")
    if isinstance(sim, dict) and sim.get("engine") == "irsim":
        return irsim_mission(data, where)
    mission = where.validated(MissionSpec, data)
    refs = cross_references(mission)
    if refs:
        raise where.error(refs)
    return mission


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
