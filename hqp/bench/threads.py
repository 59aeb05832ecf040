"""BLAS threads under load (``hqp threads``): dense team hierarchies with OpenBLAS's own threads against the engine's.

While ``load`` processes keep the cores busy (what a robot's computer or a shared runner
does), each team hierarchy (:func:`hqp.bench.problems.team_hierarchy_levels`, its levels
made dense, the dense cascade on DAQP) is solved with BLAS left as it is (OpenBLAS starts a
thread per core) and with the engine's default (:mod:`hqp.threads`), in batches taken in
turn; the ratio is the median of the batch-by-batch ratios.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ..level import Level
from ..solver import HierarchySolver
from .overhead import interleaved_batches, paired_ratio
from .problems import team_hierarchy_levels


@dataclass
class ThreadRow:
    """One team size: seconds per solve with BLAS as it is and with the engine's limit, and their paired ratio."""

    robots: int
    as_is: float
    limited: float
    ratio: float


def run(
    sizes: Sequence[int] = (60, 100),
    *,
    load: int = 2,
    repeat: int = 7,
    number: int = 3,
    progress: Callable[[str], None] | None = None,
) -> list[ThreadRow]:
    """Measure each size under ``load`` busy processes (module docstring)."""
    say = progress or (lambda what: None)
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(load)]
    try:
        rows = []
        for robots in sizes:
            say(f"{robots} robots")
            levels, lb, ub = team_hierarchy_levels(robots)
            dense = [Level(A=lv.A, b=lv.b, G=lv.G, h=lv.h, name=lv.name) for lv in levels]
            solves = [
                _solve(HierarchySolver("hqp", "daqp", structure="dense", blas_threads=threads), dense, lb, ub)
                for threads in (None, "default")
            ]
            a, b = interleaved_batches(solves, repeat=repeat, number=number)
            rows.append(ThreadRow(robots, statistics.median(a), statistics.median(b), paired_ratio(a, b)))
        return rows
    finally:
        for p in busy:
            p.kill()
            p.wait()


def _solve(solver: HierarchySolver, levels: list[Level], lb, ub) -> Callable[[], object]:
    return lambda: solver.solve(levels, lb=lb, ub=ub)


def format_report(rows: list[ThreadRow], load: int, threads: int | None) -> str:
    """The table ``hqp threads`` prints."""
    lines = [
        f"{'robots':>6} {'BLAS as is [ms]':>16} {'engine default [ms]':>20} {'as is / default':>16}",
        "-" * 62,
    ]
    for r in rows:
        lines.append(f"{r.robots:6d} {1e3 * r.as_is:16.1f} {1e3 * r.limited:20.1f} {r.ratio:16.2f}")
    lines.append("")
    said = "BLAS as it is" if threads is None else f"{threads} BLAS thread{'s' if threads > 1 else ''}"
    lines.append(
        f"under {load} busy processes; engine default: {said} (HQP_BLAS_THREADS); "
        "dense team hierarchies, the dense cascade on DAQP; ratio: median of batch-by-batch ratios"
    )
    return "\n".join(lines)
