"""The layers of the package: no import circle, the engine free of missions, worlds and the CLI.

The module graph is read from the source — every import, at module level or inside a
function (a deferred import that closes a circle is a circle all the same), ``if
TYPE_CHECKING:`` blocks left out: they never run — independently of the package's own code.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).parent.parent
PACKAGES = {"hqp": ROOT / "hqp", "hqp.robots": ROOT / "robots"}

#: the engine: what a user's control loop imports; it knows nothing of files, worlds or the command line
ENGINE = (
    "hqp.level",
    "hqp.solver",
    "hqp.solution",
    "hqp.controller",
    "hqp.geometry",
    "hqp.linalg",
    "hqp.problem",
    "hqp.errors",
    "hqp.threads",
    "hqp.methods",
    "hqp.backends",
    "hqp.tasks",
    "hqp.robots",
)
ABOVE_THE_ENGINE = ("hqp.mission", "hqp.sim", "hqp.worlds", "hqp.cli", "hqp.entry", "hqp.bench", "hqp.integrations")


def modules() -> dict[str, Path]:
    out = {}
    for name, folder in PACKAGES.items():
        for path in folder.rglob("*.py"):
            parts = path.relative_to(folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join((name, *parts))] = path
    return out


def _runs(node: ast.AST) -> bool:
    """Not an ``if TYPE_CHECKING:`` block."""
    return not (isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test))


def imports(tree: ast.Module):
    """Every import statement of a module, outside ``if TYPE_CHECKING:`` blocks."""
    stack = [n for n in tree.body if _runs(n)]
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        else:
            stack += [n for n in ast.iter_child_nodes(node) if _runs(n)]


def graph() -> dict[str, set[str]]:
    known = modules()
    edges: dict[str, set[str]] = {m: set() for m in known}
    for name, path in known.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        for node in imports(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                base = package
                for _ in range(node.level - 1):
                    base = base.rsplit(".", 1)[0]
                base = (base + "." + node.module if node.module else base) if node.level else node.module
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
            edges[name] |= {t for t in targets if t in known and t != name}
    return edges


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while True:
                w = stack.pop()
                on.discard(w)
                part.append(w)
                if w == v:
                    break
            if len(part) > 1:
                out.append(sorted(part))

    for v in edges:
        if v not in index:
            visit(v)
    return out


def test_the_checker_finds_a_circle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_module_imports_itself_back():
    assert cycles(graph()) == []


def test_the_engine_imports_nothing_above_it():
    edges = graph()
    wrong = [
        (m, t)
        for m, targets in edges.items()
        if m.startswith(ENGINE)
        for t in targets
        if t.startswith(ABOVE_THE_ENGINE)
    ]
    assert wrong == []


def test_worlds_know_nothing_of_tasks_stacks_or_solvers():
    edges = graph()
    wrong = [
        (m, t)
        for m, targets in edges.items()
        if m.startswith("hqp.worlds")
        for t in targets
        if t.startswith(("hqp.tasks", "hqp.solver", "hqp.controller", "hqp.methods", "hqp.backends", "hqp.sim"))
    ]
    assert wrong == []


def test_every_public_name_of_hqp_resolves():
    """hqp's names are imported on first use: each one of __all__ must come (a name left out of the map would not)."""
    import hqp

    for name in hqp.__all__:
        assert getattr(hqp, name) is not None, name
