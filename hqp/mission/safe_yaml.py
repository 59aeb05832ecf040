"""YAML read as data, within limits: safe tags only, a bounded size, a bounded node graph, no duplicate keys.

A mission file and an IR-SIM world file are read here before anything else looks at
them: PyYAML's safe loader (no tag can build a Python object), at most :data:`MAX_BYTES`,
at most :data:`MAX_NODES` nodes as written and with its aliases expanded (a "billion
laughs" is counted on the shared node graph, never expanded), and a key given twice in
a mapping refused (YAML would silently keep the last).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from .problems import MAX_PROBLEMS, MissionError, Problem, found

#: largest mission file read [bytes]: the shipped ones are a few KB, a 1000-robot team listed
#: robot by robot is about 100 KB
MAX_BYTES = 1_000_000
#: most YAML nodes a mission may have, as written and with its aliases expanded (the
#: shipped ones have a few hundred); parsing and validating this many takes about a second
MAX_NODES = 100_000
#: the parser: libyaml's when PyYAML was built with it (ten times faster, and it bounds
#: nesting depth itself), else the pure-Python one
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def read_yaml(text: str, file: str) -> tuple[yaml.Node | None, Any]:
    """The node graph and the data of ``text`` (from ``file``), once the limits of the module docstring hold."""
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
    except MissionError:  # the graph's own check (a duplicate key, an alias bomb): as it is
        raise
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


def read_text(path: Path, label: str | None = None) -> str:
    """The UTF-8 text of the file at ``path``, at most :data:`MAX_BYTES`; a :class:`MissionError` else.

    ``label`` names the file in the message (default: its path).
    """
    file = label or str(path)
    try:
        size = path.stat().st_size
        if size > MAX_BYTES:
            limit = f"files are limited to {MAX_BYTES / 1e6:g} MB"
            raise MissionError(file, [Problem("", None, f"the file is {size / 1e6:.1f} MB; {limit}")])
        with path.open("rb") as f:
            raw = f.read(MAX_BYTES + 1)
        return raw.decode("utf-8")
    except FileNotFoundError:
        raise MissionError(file, [Problem("", None, "no such file")]) from None
    except IsADirectoryError:
        raise MissionError(file, [Problem("", None, "a directory, not a file")]) from None
    except UnicodeDecodeError as exc:
        raise MissionError(file, [Problem("", None, f"not UTF-8 text (byte {exc.start})")]) from None
    except OSError as exc:
        raise MissionError(file, [Problem("", None, f"cannot read: {exc.strerror or exc}")]) from None
