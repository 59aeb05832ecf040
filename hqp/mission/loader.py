"""Load and check a mission file: safe YAML, the schema, then the cross-references.

A mission file is data. It is parsed with PyYAML's safe loader (no tag can build a
Python object, let alone run code) and validated by :mod:`hqp.mission.schema`.
Every problem is reported with the file, the key path, the line where it can be
found, what was expected and what was found; unknown keys and dangling names come
with the nearest known name.

Hostile or sloppy files are refused before they can cost time or memory: a file
larger than 1 MB, more than 100 000 YAML nodes (counted on
the parser's event stream, before anything is built), aliases that expand to more
than that many nodes (a "billion laughs": the expansion is counted on the
shared node graph, never performed), and a key given twice in one mapping (YAML
would silently keep the last). Messages show values through a bounded ``repr``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .checks import cross_references, warnings_of
from .irsim_loader import irsim_mission
from .irsim_schema import IrsimMissionSpec
from .problems import MissionError, Problem, Where, found, key_path
from .safe_yaml import MAX_BYTES, read_text, read_yaml
from .schema import MissionSpec

__all__ = ["MissionError", "Problem", "load_mission", "parse_mission", "parse_override", "warnings_of"]


def parse_override(text: str) -> tuple[tuple[str | int, ...], Any]:
    """``"key.path=value"`` (``--set``): the key path (list items by index) and the value, read as YAML data."""
    key, sep, value = text.partition("=")
    parts = tuple(int(p) if p.isdigit() else p for p in key.strip().split("."))
    if not sep or not key.strip() or any(p == "" for p in parts):
        raise MissionError("--set", [Problem("", None, f"expected key.path=value, found {found(text)}")])
    root, data = read_yaml(value, "--set")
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
    root, data = read_yaml(text, file)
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
    return parse_mission(read_text(p), str(p), overrides)
