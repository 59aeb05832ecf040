r"""Teams at scale: the dense and the sparse cascade on the same team hierarchies, N robots (``hqp scaling``).

Each size gets the three levels of :func:`hqp.bench.problems.team_hierarchy_levels`
(pair clearance, a neighbour-graph formation, the barycenter; bounds), built sparse
once. A persistent :class:`hqp.HierarchySolver` per path (``structure="dense"`` and
``"sparse"``) solves it once to warm up, then ``repeat`` times; the figure is the
median. Both answers are compared level by level (the lexicographic costs). The
growth exponent is the least-squares slope of :math:`\log t` against :math:`\log N`
over the sizes measured; the crossover is the smallest size where the sparse path is
faster. :func:`density_crossover` then holds the size and fills the rows: where the
sparse path stops paying, which ``structure="auto"`` follows. The dense path is the
baseline, measured in the same run; it is left out above ``dense_up_to`` robots (at
1000 robots one dense step takes over a minute).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..problem import build_hierarchy
from ..solver import HierarchySolver
from .problems import team_hierarchy_levels


@dataclass
class Size:
    """One team size's figures [s]; ``None`` where a path was not run."""

    robots: int
    n: int
    rows: int
    build: float
    dense: float | None
    sparse: float
    cost_gap: float | None  #: the largest relative difference of the level costs, dense vs sparse


def _median_time(solver: HierarchySolver, hierarchy, repeat: int) -> tuple[float, object]:
    solution = solver.solve_hierarchy(hierarchy)  # warm-up: workspaces, first factorisations
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        solution = solver.solve_hierarchy(hierarchy)
        times.append(time.perf_counter() - t)
    return statistics.median(times), solution


def measure(sizes: Sequence[int], *, repeat: int = 5, dense_up_to: int = 300, progress=None) -> list[Size]:
    """The figures of the module docstring for each team size."""
    out = []
    for robots in sizes:
        if progress is not None:
            progress(f"N = {robots} ...")
        t = time.perf_counter()
        levels, lb, ub = team_hierarchy_levels(robots)
        hierarchy = build_hierarchy(levels, lb=lb, ub=ub)
        build = time.perf_counter() - t
        sparse_t, sparse_sol = _median_time(HierarchySolver("hqp", structure="sparse"), hierarchy, repeat)
        dense_t = gap = None
        if robots <= dense_up_to:
            dense_t, dense_sol = _median_time(HierarchySolver("hqp", structure="dense"), hierarchy, repeat)
            a, b = np.array(dense_sol.costs), np.array(sparse_sol.costs)
            gap = float(np.max(np.abs(a - b) / (1.0 + np.abs(a))))
        rows = sum(level.m + level.p for level in levels)
        out.append(Size(robots, 2 * robots, rows, build, dense_t, sparse_t, gap))
    return out


def exponent(sizes: list[Size], path: str) -> float | None:
    """The slope of log(time) against log(N) over the sizes measured on ``path`` (``None`` with fewer than 2)."""
    span = fitted_span(sizes, path)
    if span is None:
        return None
    pts = [(s.robots, getattr(s, path)) for s in sizes if getattr(s, path)]
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def fitted_span(sizes: list[Size], path: str) -> tuple[int, int] | None:
    """The smallest and largest team measured on ``path``: what :func:`exponent` fits over."""
    robots = [s.robots for s in sizes if getattr(s, path)]
    return (min(robots), max(robots)) if len(robots) >= 2 else None


def crossover(sizes: list[Size]) -> int | None:
    """The smallest team size at which the sparse path is faster than the dense one."""
    return next((s.robots for s in sizes if s.dense is not None and s.sparse < s.dense), None)


def format_report(sizes: list[Size]) -> str:
    """The table, the growth exponents and the crossover, as text."""
    lines = [
        f"{'robots':>6} {'n':>5} {'rows':>6} {'build [ms]':>10} {'dense [ms]':>11} {'sparse [ms]':>11} "
        f"{'dense/sparse':>12} {'cost gap':>9}",
        "-" * 80,
    ]
    for s in sizes:
        dense = f"{1e3 * s.dense:11.1f}" if s.dense is not None else f"{'-':>11}"
        ratio = f"{s.dense / s.sparse:12.1f}" if s.dense is not None else f"{'-':>12}"
        gap = f"{s.cost_gap:9.1e}" if s.cost_gap is not None else f"{'-':>9}"
        lines.append(
            f"{s.robots:6d} {s.n:5d} {s.rows:6d} {1e3 * s.build:10.1f} {dense} {1e3 * s.sparse:11.1f} {ratio} {gap}"
        )
    lines.append("")
    for path in ("dense", "sparse"):
        e, span = exponent(sizes, path), fitted_span(sizes, path)
        lines.append(f"{path}: time grows as N^{e:.2f} from N = {span[0]} to {span[1]}" if span else f"{path}: -")
    c = crossover(sizes)
    lines.append(f"crossover: the sparse path is faster from N = {c} robots" if c else "crossover: not reached")
    lines.append(
        "times: median of the solves of a persistent HierarchySolver after one warm-up; build: the levels made "
        "sparse (hqp.bench.problems.team_hierarchy_levels); cost gap: the largest relative difference of the "
        "level costs between the two paths"
    )
    return "\n".join(lines)


def plot(sizes: list[Size], path: Path) -> None:
    """Time per solve against N, both paths, log-log."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    N = [s.robots for s in sizes]
    ax.loglog(N, [1e3 * s.sparse for s in sizes], "o-", label=f"sparse (N^{exponent(sizes, 'sparse') or 0:.2f})")
    dense = [(s.robots, 1e3 * s.dense) for s in sizes if s.dense is not None]
    if dense:
        ax.loglog(*zip(*dense), "s--", label=f"dense (N^{exponent(sizes, 'dense') or 0:.2f})")
    ax.axhline(50.0, color="0.6", lw=0.8, ls=":", label="50 ms: the paper's sampling time")
    ax.set(xlabel="robots N", ylabel="time per solve [ms]", title="the team hierarchy: dense vs sparse cascade")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


@dataclass
class Density:
    """One random hierarchy of ``n`` variables whose rows have ``per_row`` nonzeros: both paths [s], auto's pick."""

    n: int
    per_row: int
    dense: float
    sparse: float
    auto: str


def random_sparse_levels(n: int, per_row: int, seed: int = 0):
    """Three levels of ``n // 2`` rows, each with ``per_row`` nonzeros at random columns: set-based, then equalities.

    Returns ``(levels, lb, ub)``; ``u = 0`` meets the first level and the bounds.
    """
    from ..level import Level

    rng = np.random.default_rng([n, per_row, seed])
    m = n // 2
    levels = []
    for k in range(3):
        M = np.zeros((m, n))
        for i in range(m):
            M[i, rng.choice(n, size=per_row, replace=False)] = rng.standard_normal(per_row)
        levels.append(Level(G=M, h=rng.random(m)) if k == 0 else Level(A=M, b=rng.standard_normal(m)))
    return levels, -np.ones(n), np.ones(n)


def density_crossover(
    n: int = 200, per_row: Sequence[int] = (2, 4, 8, 16, 32), *, repeat: int = 3, progress=None
) -> list[Density]:
    """Dense and sparse cascade on random hierarchies of ``n`` variables as their rows fill up (and fully dense)."""
    out = []
    for k in [*per_row, n]:
        if progress is not None:
            progress(f"n = {n}, {k} nonzeros per row ...")
        levels, lb, ub = random_sparse_levels(n, k)
        hierarchy = build_hierarchy(levels, lb=lb, ub=ub)
        dense, _ = _median_time(HierarchySolver("hqp", structure="dense"), hierarchy, repeat)
        sparse, _ = _median_time(HierarchySolver("hqp", structure="sparse"), hierarchy, repeat)
        auto = "sparse" if HierarchySolver("hqp").uses_sparse(hierarchy) else "dense"
        out.append(Density(n, k, dense, sparse, auto))
    return out


def format_density(rows: list[Density]) -> str:
    """The density table ``hqp scaling`` prints after the team sizes."""
    head = f"{'n':>5} {'nonzeros/row':>12} {'dense [ms]':>11} {'sparse [ms]':>11} {'faster':>7} {'auto':>7}"
    lines = [head, "-" * 58]
    for r in rows:
        faster = "sparse" if r.sparse < r.dense else "dense"
        lines.append(f"{r.n:5d} {r.per_row:12d} {1e3 * r.dense:11.1f} {1e3 * r.sparse:11.1f} {faster:>7} {r.auto:>7}")
    lines.append(
        "random hierarchies (three levels of n/2 rows, set-based then equalities, bounds); auto: "
        "structure='auto' takes the sparse path from 100 variables on for at most 8 nonzeros per row"
    )
    return "\n".join(lines)
