"""Benchmarks: the engine's overhead (``hqp overhead``) and the solver comparison (``hqp bench``).

Python entry point of the comparison::

    from hqp.bench import run_benchmark
    report = run_benchmark("out/bench", quick=True)
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .sets import SETS

if TYPE_CHECKING:
    from .runner import Cell

__all__ = ["Cell", "lexicographic_success", "run_benchmark", "shifted_geometric_mean"]

#: the names this package exports from its modules, imported when first asked for: the CLI imports the
#: package for SETS on every command (``hqp run`` too), and the runner and problems cost it 0.3 s
_LAZY = {"Cell": "runner", "lexicographic_success": "metrics", "shifted_geometric_mean": "metrics"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


QUICK_SOLVERS = ["daqp", "quadprog", "proxqp", "osqp", "clarabel"]
FULL_SOLVERS = [
    "daqp",
    "quadprog",
    "proxqp",
    "osqp",
    "clarabel",
    "piqp",
    "highs",
    "qpsolvers:daqp",
    "qpsolvers:quadprog",
    "qpsolvers:proxqp",
    "qpsolvers:osqp",
]


def cells_for(problems, solvers: list[str], presets: list[str]) -> list[Cell]:
    """Every (method, back-end, preset) that applies to each problem."""
    from ..backends import installed_solvers
    from .runner import Cell

    have = set(installed_solvers())
    out = []
    for pb in problems:
        if pb.set == "feasible":  # a robustness set: the engine's default preset, the cascade only
            out += [Cell(pb.id, "hqp", s, "high") for s in solvers if s in have]
            if "daqp_hierarchical" in have:
                out.append(Cell(pb.id, "hqp", "daqp_hierarchical", "high"))
            continue
        if all(h.equality_only for h in pb.hierarchies):
            out += [Cell(pb.id, "nsb", "numpy", "n/a"), Cell(pb.id, "strict", "numpy", "n/a")]
        for preset in presets:
            out += [Cell(pb.id, "hqp", s, preset) for s in solvers if s in have]
            if "daqp_hierarchical" in have:
                out.append(Cell(pb.id, "hqp", "daqp_hierarchical", preset))
        out.append(Cell(pb.id, "weighted", "daqp", "high"))
    return out


def run_benchmark(
    out: str | Path,
    *,
    quick: bool = False,
    sets: tuple[str, ...] = SETS,
    solvers: list[str] | None = None,
    presets: list[str] | None = None,
    workers: int = 2,
    dask: str | None = None,
    compare_with: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    command: str = "hqp bench",
) -> Path:
    """Run (or resume) the benchmark into ``out``; returns the report's path."""
    from .problems import problem_set
    from .report import write_report
    from .runner import ResultsFile, reference_costs, run_cells

    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    problems = [p for s in sets for p in problem_set(s, quick=quick)]
    by_id = {p.id: p for p in problems}
    solvers = solvers or (QUICK_SOLVERS if quick else FULL_SOLVERS)
    presets = presets or (["default", "high"] if quick else ["default", "low", "mid", "high"])
    cells = cells_for(problems, solvers, presets)
    results = ResultsFile(folder / "results.csv")
    try:
        pending = {c.problem for c in cells if c.key not in results.done}
        references = {pid: (reference_costs(by_id[pid]) if pid in pending else []) for pid in by_id}
        run_cells(cells, by_id, references, results, workers=workers, dask=dask, progress=progress)
    finally:
        results.close()
    return write_report(
        folder / "results.csv", folder, command=command, compare_with=Path(compare_with) if compare_with else None
    )
