"""The benchmark runner: cells (problem, method, back-end, preset), resumable results, local or Dask workers.

Each cell solves every hierarchy of its problem, checks it against the reference
(the cascade on quadprog at high accuracy, computed once per problem), counts the
hierarchies where the back-end missed a QP and the cascade's recovery answered
(``recovered``), and times it, recovery included as a user pays it: the median over
repeats after a warm-up, build and solve apart, and for a
sequence (or a repeated solve) the total time with one persistent solver (warm)
against a new solver each time (cold).
"""

from __future__ import annotations

import contextlib
import csv
import io
import os
import statistics
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import HQPError, InputError
from ..solution import SMALL, SMALL_COMPILED
from ..solver import HierarchySolver
from .metrics import TOLERANCE, lexicographic_success
from .problems import Hier, Problem

COLUMNS = [
    "problem",
    "set",
    "n",
    "levels",
    "steps",
    "method",
    "solver",
    "preset",
    "solved",
    "recovered",
    "small_cascade",
    "success_rate",
    "max_level_error",
    "hard_violation",
    "time_median",
    "build_median",
    "solve_median",
    "warm_total",
    "cold_total",
    "note",
]
REFERENCE_SOLVER = "quadprog"


@dataclass(frozen=True)
class Cell:
    """One unit of work."""

    problem: str
    method: str
    solver: str
    preset: str

    @property
    def key(self) -> tuple[str, str, str, str]:
        return (self.problem, self.method, self.solver, self.preset)


def reference_costs(problem: Problem) -> list[np.ndarray | None]:
    """Level costs of the lexicographic optimum of each hierarchy (None where the reference fails)."""
    out = []
    for hr in problem.hierarchies:
        try:
            out.append(
                HierarchySolver("hqp", REFERENCE_SOLVER, structure="dense").solve(hr.as_levels(), **hr.bounds()).costs
            )
        except HQPError:
            try:
                out.append(
                    HierarchySolver("hqp", "clarabel", structure="dense").solve(hr.as_levels(), **hr.bounds()).costs
                )
            except HQPError:
                out.append(None)
    return out


def _make(cell: Cell) -> HierarchySolver:
    if cell.method in ("nsb", "strict"):
        return HierarchySolver(cell.method)
    # the back-ends compared inside the dense cascade; the sparse path is `hqp scaling`'s
    structure = {"structure": "dense"} if cell.method == "hqp" else {}
    return HierarchySolver(cell.method, cell.solver, accuracy=cell.preset, **structure)


def _hard_violation(hr: Hier, u: np.ndarray) -> float:
    v = 0.0
    if hr.lb is not None:
        v = max(v, float(np.max(hr.lb - u)), float(np.max(u - hr.ub)))
    if hr.G is not None and hr.G.shape[0]:
        v = max(v, float(np.max(hr.G @ u - hr.h)))
    return v


#: a cell stops checking a sequence after this long [s]; the hierarchies not reached count as failed
CHECK_BUDGET = 30.0


def run_cell(cell: Cell, problem: Problem, reference: list, *, budget: float = 2.0) -> dict:
    """Solve, check and time one cell; never raises for a failing back-end (it is counted)."""
    hiers = problem.hierarchies
    warm_solver = _make(cell)
    checks = _check(cell, warm_solver, hiers, reference)
    # timing: the first hierarchy (or, for sequences, a sample of them), repeated after a warm-up
    sample = hiers if len(hiers) == 1 else hiers[:: max(1, len(hiers) // 20)]
    per_call, builds, solves = _warm_times(warm_solver, sample, budget)
    # cold: a new solver for every hierarchy of the sample (what a one-shot hqp.solve pays)
    t_cold = 0.0
    cold_n = 0
    for hr in sample[: max(1, len(per_call))]:
        t0 = time.perf_counter()
        with contextlib.suppress(Exception):
            _make(cell).solve(hr.as_levels(), **hr.bounds())
        t_cold += time.perf_counter() - t0
        cold_n += 1
    nan = float("nan")
    return {
        **_identity(cell, problem),
        **checks,
        "success_rate": checks["success_rate"] / len(hiers),
        "time_median": statistics.median(per_call) if per_call else nan,
        "build_median": statistics.median(builds) if builds else nan,
        "solve_median": statistics.median(solves) if solves else nan,
        "cold_total": t_cold / cold_n if cold_n else nan,
        "note": "",
    }


def _check(cell: Cell, warm_solver, hiers: list, reference: list) -> dict:
    """Every hierarchy solved once by the cell's solver (within :data:`CHECK_BUDGET`) and judged against its reference.

    ``success_rate`` here counts the successes (the caller divides by the hierarchies).
    """
    tol = TOLERANCE.get(cell.preset, TOLERANCE["high"])  # closed forms: judged at the high tolerance
    solved = successes = recovered = small = checked = 0
    worst = hard = t_warm = 0.0
    for hr, ref in zip(hiers, reference):
        if t_warm > CHECK_BUDGET:
            break
        checked += 1
        levels, bounds = hr.as_levels(), hr.bounds()
        t0 = time.perf_counter()
        try:
            sol = warm_solver.solve(levels, **bounds)
        except Exception:
            t_warm += time.perf_counter() - t0
            continue
        t_warm += time.perf_counter() - t0
        solved += 1
        recovered += bool(sol.recovered)
        small += sol.cascade in (SMALL, SMALL_COMPILED)  # hqp on DAQP: the small cascade's answer, C or Python
        hard = max(hard, _hard_violation(hr, sol.u))
        if ref is not None:
            ok, err = lexicographic_success(sol.costs, ref, tol)
            successes += ok and hard <= max(tol, 1e-6)
            worst = max(worst, err)
    return {
        "solved": solved,
        "recovered": recovered,
        "small_cascade": small,
        "success_rate": successes,
        "max_level_error": worst,
        "hard_violation": hard,
        "warm_total": t_warm / max(checked, 1),
    }


def _warm_times(warm_solver, sample: list, budget: float) -> tuple[list[float], list[float], list[float]]:
    """Per hierarchy of ``sample``, the medians of up to 7 solves after a warm-up, within ``budget`` [s] in all.

    Three lists: the time per solve, the time of its back-end calls (``Solution.solve_time``)
    and the rest (``Solution.build_time``), each from the same timed solves — so that the
    framework's share (time / back-end) compares the same calls, warm both.
    """
    per_call: list[float] = []
    builds: list[float] = []
    solves: list[float] = []
    start = time.perf_counter()
    for hr in sample:
        levels, bounds = hr.as_levels(), hr.bounds()
        try:
            warm_solver.solve(levels, **bounds)  # warm-up
        except Exception:
            continue
        reps, inside, around = [], [], []
        for _ in range(7):
            t0 = time.perf_counter()
            try:
                sol = warm_solver.solve(levels, **bounds)
            except Exception:
                break
            reps.append(time.perf_counter() - t0)
            inside.append(sol.solve_time)
            around.append(sol.build_time)
            if time.perf_counter() - start > budget:
                break
        if reps:
            per_call.append(statistics.median(reps))
            solves.append(statistics.median(inside))
            builds.append(statistics.median(around))
        if time.perf_counter() - start > budget:
            break
    return per_call, builds, solves


def _identity(cell: Cell, problem: Problem) -> dict:
    """The columns that say which cell a row is."""
    return {
        "problem": problem.id,
        "set": problem.set,
        "n": problem.n,
        "levels": problem.depth,
        "steps": len(problem.hierarchies),
        "method": cell.method,
        "solver": cell.solver,
        "preset": cell.preset,
    }


def crashed_row(cell: Cell, problem: Problem) -> dict:
    """The row of a cell whose back-end killed its worker process (a native crash)."""
    nan = float("nan")
    return {
        **_identity(cell, problem),
        "solved": 0,
        "recovered": 0,
        "small_cascade": 0,
        "success_rate": 0.0,
        "max_level_error": nan,
        "hard_violation": nan,
        "time_median": nan,
        "build_median": nan,
        "solve_median": nan,
        "warm_total": nan,
        "cold_total": nan,
        "note": "the back-end crashed the worker process",
    }


# -- the results file -------------------------------------------------------------------------
def read_results(path: Path) -> list[dict]:
    """Rows of a results file; a truncated last line (an interrupted write) is dropped and cut off."""
    if not path.exists():
        return []
    text = path.read_text(encoding="utf-8")
    if text and not text.endswith("\n"):  # interrupted mid-row: cut the partial line
        text = text[: text.rfind("\n") + 1]
        path.write_text(text, encoding="utf-8")
    rows = list(csv.DictReader(io.StringIO(text)))
    return [r for r in rows if None not in r.values() and len(r) == len(COLUMNS)]


def check_resumable(path: Path) -> None:
    """An existing results file is resumed only with this version's columns (rows of others would mix in)."""
    if not path.exists() or path.stat().st_size == 0:
        return
    with path.open(encoding="utf-8") as fh:
        header = fh.readline().strip().split(",")
    if header != COLUMNS:
        raise InputError(
            f"{path}: written with other columns than this version's (missing: {sorted(set(COLUMNS) - set(header))}, "
            f"extra: {sorted(set(header) - set(COLUMNS))}): it cannot be resumed; give another --out, or pass "
            "it as --compare"
        )


class ResultsFile:
    """Append-only CSV: one row per finished cell, flushed and synced, so a crash loses at most one row."""

    def __init__(self, path: Path) -> None:
        self.path = path
        check_resumable(path)
        existing = read_results(path)
        self.done = {(r["problem"], r["method"], r["solver"], r["preset"]) for r in existing}
        new = not path.exists() or path.stat().st_size == 0
        self.handle = path.open("a", encoding="utf-8", newline="")
        self.writer = csv.DictWriter(self.handle, fieldnames=COLUMNS, lineterminator="\n")
        if new:
            self.writer.writeheader()
            self._sync()

    def _sync(self) -> None:
        self.handle.flush()
        os.fsync(self.handle.fileno())

    def add(self, row: dict) -> None:
        self.writer.writerow({k: row[k] for k in COLUMNS})
        self._sync()

    def close(self) -> None:
        self.handle.close()


def _work(args: tuple[Cell, Problem, list]) -> dict:
    cell, problem, reference = args
    return run_cell(cell, problem, reference)


def run_cells(
    cells: Iterable[Cell],
    problems: dict[str, Problem],
    references: dict[str, list],
    results: ResultsFile,
    *,
    workers: int = 2,
    dask: str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> int:
    """Run the cells not yet in ``results``; returns how many ran.

    ``dask`` is a scheduler address (or a ``distributed.Client``); otherwise a local
    process pool of ``workers`` (1: in this process). Rows are written as cells finish,
    whatever the order.
    """
    todo = [c for c in cells if c.key not in results.done]
    jobs = [(c, problems[c.problem], references[c.problem]) for c in todo]
    done = 0
    for row in _finished(jobs, workers, dask):
        results.add(row)
        done += 1
        if progress:
            progress(done, len(jobs))
    return done


def _finished(jobs: list, workers: int, dask: Any) -> Iterator[dict]:
    """Rows of ``jobs`` in the order they finish."""
    if dask:
        from distributed import Client
        from distributed import as_completed as dask_completed

        client = Client(dask) if isinstance(dask, str) else dask
        for fut in dask_completed(client.map(_work, jobs, pure=False)):
            yield fut.result()
    elif workers <= 1:
        yield from map(_work, jobs)
    else:
        yield from _pool(jobs, workers)


def _pool(jobs: list, workers: int) -> Iterator[dict]:
    """A process pool that survives a native crash in a back-end.

    When a worker dies, the cells that were in flight are run again one by one, each
    in a pool of its own: the one that crashes again is recorded as crashed, the
    others give their rows, and the remaining cells go on in a new pool.
    """
    pending = list(jobs)
    while pending:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(_work, job): job for job in pending}
            finished: set = set()
            try:
                for fut in as_completed(futures):
                    row = fut.result()
                    finished.add(id(futures[fut]))
                    yield row
                pending = []
            except BrokenProcessPool:
                unfinished = [job for fut, job in futures.items() if id(job) not in finished]
                for job in unfinished[:workers]:  # the ones that were running
                    yield _isolated(job)
                pending = unfinished[workers:]


def _isolated(job: tuple) -> dict:
    try:
        with ProcessPoolExecutor(max_workers=1) as pool:
            return pool.submit(_work, job).result()
    except BrokenProcessPool:
        return crashed_row(job[0], job[1])
