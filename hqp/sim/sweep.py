r"""One mission over many seeds and parameter values: a row per run, success rates with their intervals.

``hqp sweep missions/kick_to_goal.yaml --seeds 0:30 --grid tasks.execute_kick.gain=0.5,1,2``
runs the file once per combination of a seed (the sensors' noise and the link's
late packets change with it) and a value of each ``--grid`` key, and writes

* ``sweep.csv`` — a row per run: the seed, the grid values, why the run stopped
  (empty when it ran its duration), the final state, the final error to its goal
  and whether it was reached, the kicks and whether the ball was scored, the
  closest approach to each obstacle and how far the path went inside a safe
  distance, the controller's mean time per step. Rows are appended as runs end, so
  a second call with the same ``--out`` skips the runs already there (a torn last
  line is dropped);
* ``report.md`` — per grid value, the success rates with their 95 % Wilson
  intervals, :math:`\big(\hat p + \tfrac{z^2}{2n} \pm z\sqrt{\hat p(1-\hat p)/n + z^2/4n^2}\big)
  / (1 + z^2/n)`, :math:`z = 1.96`; and ``sweep.png`` when one key is swept.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import os
import re
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from ..errors import InputError
from . import simulation_for
from .summary import summarize
from .trace import RunFailed

#: at most this many runs in one sweep (a typo like 0:1000000 is refused, not run for a day)
MAX_RUNS = 10_000

#: the yes/no columns a report gives rates of
RATES = ("goal_reached", "scored")

#: z of a two-sided 95 % interval
Z95 = 1.959963984540054


def parse_seeds(text: str) -> list[int]:
    """``"0:30"`` (0 to 29), ``"0-29"`` (both ends in), ``"3,5,8"``, mixed: the seeds, in order, each once."""
    seeds: list[int] = []
    seen: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:([-:])(\d+))?", part)
        if not m:
            raise InputError(f"--seeds: expected seeds like 0:30, 0-29 or 3,5,8, found {part!r} in {text!r}")
        lo = int(m.group(1))
        hi = lo if m.group(3) is None else int(m.group(3)) - (m.group(2) == ":")
        if hi < lo:
            raise InputError(f"--seeds: the range {part!r} is empty or runs backwards")
        if hi - lo + 1 + len(seeds) > MAX_RUNS:
            raise InputError(f"--seeds: more than {MAX_RUNS} seeds in {text!r}")
        for s in range(lo, hi + 1):
            if s not in seen:
                seen.add(s)
                seeds.append(s)
    return seeds


def parse_grid(text: str) -> tuple[str, list[str]]:
    """``"key.path=v1,v2,..."`` (``--grid``): the key and its values, each a ``--set`` value."""
    key, sep, values = text.partition("=")
    items = [v.strip() for v in values.split(",")]
    if not sep or not key.strip() or not values.strip() or any(v == "" for v in items):
        raise InputError(f"--grid: expected key.path=v1,v2,..., found {text!r}")
    return key.strip(), items


def row_of(seed: int, summary: dict, grid: dict[str, str] | None = None) -> dict[str, object]:
    """The flat sweep row of one run's ``summary.json`` (``grid``: the swept keys' values)."""
    r = summary["result"]
    row: dict[str, object] = {"seed": seed, **(grid or {})}
    row.update(
        stopped=summary["stopped"] or "",
        final_state=r.get("final_state", ""),
        goal_reached=r.get("goal_reached", ""),
        final_error=r.get("final_error", ""),
        kicks=r.get("kicks", ""),
        scored=r.get("scored", ""),
    )
    for name, c in r.get("min_clearance", {}).items():
        row[f"min_clearance_{name}"] = c
    inside = r.get("inside_safe_distance", {})
    row["inside_safe_distance"] = max(inside.values()) if inside else 0.0
    for key in ("formation_error", "min_robot_distance"):  # a team's
        if key in r:
            row[key] = r[key]
    row["mean_step_time"] = summary["timing"]["mean_step_time"]
    return row


#: one run: (mission file, overrides, seed, coordination, solver, grid values) — picklable
Job = tuple[str, tuple[str, ...], int, "str | None", "str | None", tuple[tuple[str, str], ...]]


def jobs_of(
    path: str | Path,
    seeds: Sequence[int],
    grid: Sequence[tuple[str, list[str]]] = (),
    *,
    overrides: Sequence[str] = (),
    coordination: str | None = None,
    solver: str | None = None,
) -> list[Job]:
    """Every combination of a seed and a value per grid key, grid values outermost."""
    keys = [k for k, _ in grid]
    combos = list(itertools.product(*(values for _, values in grid))) if grid else [()]
    if len(combos) * len(seeds) > MAX_RUNS:
        raise InputError(f"--seeds and --grid: {len(combos) * len(seeds)} runs, more than {MAX_RUNS}")
    out: list[Job] = []
    for combo in combos:
        values = tuple(zip(keys, combo))
        sets = (*overrides, *(f"{k}={v}" for k, v in values))
        out.extend((str(path), sets, seed, coordination, solver, values) for seed in seeds)
    return out


def key_of(row: dict[str, object], grid_keys: Sequence[str]) -> tuple[str, ...]:
    """What identifies a run among a sweep's rows: its seed and grid values, as text."""
    return (str(row["seed"]), *(str(row[k]) for k in grid_keys))


def run_one(job: Job) -> dict[str, object]:
    """One run's row; a run that cannot even start (its grid value's mission fails) is a row that says why."""
    from ..mission import load_mission

    path, overrides, seed, coordination, solver, values = job
    try:
        mission = load_mission(path, overrides)
        sim = simulation_for(mission, seed=seed, coordination=coordination, solver=solver)
        stopped = None
        try:
            sim.run()
        except RunFailed as exc:
            stopped = str(exc)
        summary = summarize(mission, sim.trace, sim.method, sim.solver_name, seed, stopped=stopped)
    except Exception as exc:  # the sweep goes on, and the report counts it failed
        summary = {"stopped": f"failed: {type(exc).__name__}: {exc}", "result": {}, "timing": {"mean_step_time": ""}}
    return row_of(seed, summary, dict(values))


def _end_with_parent(parent: int) -> None:
    """A pool worker's start: it ends itself once its parent is gone (a killed sweep leaves none running)."""
    import threading

    def watch() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="hqp-parent-watch").start()


def run(jobs: Sequence[Job], *, workers: int = 1, dask: Any = None) -> Iterator[dict[str, object]]:
    """The rows of ``jobs`` as their runs end: in this process, a pool of ``workers``, or on Dask.

    ``dask`` is a scheduler address or a ``distributed.Client``. A run's row is the
    same wherever it ran. A run that stops on a failed step (``on_solver_failure:
    stop``) is a row with its ``stopped``; the sweep goes on. The caller keeps what
    it was given if it stops the sweep (Ctrl-C).
    """
    if not jobs:
        return
    if dask is not None:
        from distributed import Client
        from distributed import as_completed as dask_completed

        client = Client(dask) if isinstance(dask, str) else dask
        for fut in dask_completed(client.map(run_one, list(jobs), pure=False)):
            yield fut.result()
    elif workers <= 1:
        yield from map(run_one, jobs)
    else:
        with ProcessPoolExecutor(max_workers=workers, initializer=_end_with_parent, initargs=(os.getpid(),)) as pool:
            futures = [pool.submit(run_one, job) for job in jobs]
            try:
                for fut in as_completed(futures):
                    yield fut.result()
            finally:
                for fut in futures:  # Ctrl-C or an error: no new runs
                    fut.cancel()


def read_rows(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    """An existing ``sweep.csv``: its columns and its whole rows (a torn last line is dropped)."""
    if not path.exists():
        return [], []
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):  # the run was stopped while writing it
        lines = lines[:-1]
    reader = csv.DictReader(lines)
    columns = list(reader.fieldnames or [])
    rows = [r for r in reader if None not in r and all(v is not None for v in r.values())]
    return columns, rows


class CsvAppender:
    """``sweep.csv`` written as runs end: the header once, a whole line per row, flushed.

    A row of a run that failed before it ran has no result columns: its missing fields are
    written empty (and if it comes first, it waits for a run's row to give the columns).
    """

    def __init__(self, path: Path, columns: list[str] | None) -> None:
        self.path, self.columns = path, columns
        self._file = None
        self._writer: csv.DictWriter | None = None
        self._waiting: list[dict[str, object]] = []

    def write(self, row: dict[str, object]) -> None:
        if self._writer is None and self.columns is None and _failed(row):
            self._waiting.append(row)  # no columns yet: a run's row gives them
            return
        if self._writer is None:
            self._open(list(row))
        missing = set(row) - set(self.columns)
        if missing:
            raise InputError(
                f"{self.path}: its columns are another sweep's ({', '.join(self.columns)}); use another --out"
            )
        for waiting in self._waiting:
            self._writer.writerow(waiting)
        self._waiting = []
        self._writer.writerow(row)
        self._file.flush()

    def _open(self, columns: list[str]) -> None:
        if self.columns is None:  # a new file
            self.columns = columns
            self._file = self.path.open("w", newline="", encoding="utf-8")
            self._writer = csv.DictWriter(self._file, fieldnames=self.columns, lineterminator="\n", restval="")
            self._writer.writeheader()
        else:
            self._file = self.path.open("a", newline="", encoding="utf-8")
            self._writer = csv.DictWriter(self._file, fieldnames=self.columns, lineterminator="\n", restval="")

    def close(self) -> None:
        if self._waiting:  # only failed runs: their own columns
            self._open(list(dict.fromkeys(k for row in self._waiting for k in row)))
            self._writer.writerows(self._waiting)
            self._waiting = []
        if self._file is not None:
            self._file.close()


def _failed(row: dict[str, object]) -> bool:
    return str(row.get("stopped", "")).startswith("failed: ")


def settings_of(
    mission: str | Path,
    overrides: Sequence[str],
    coordination: str | None,
    solver: str | None,
    *,
    grid_keys: Sequence[str] = (),
    reads: Sequence[str | Path] = (),
) -> dict:
    """Everything that makes the sweep's runs: recorded beside ``sweep.csv`` (``sweep.json``), compared on resume.

    The mission file's bytes and those of every other file it reads (``reads``: an IR-SIM
    world), the overrides, the method, the back-end and the keys the grid sweeps. A run is
    its seed and grid values (the rows' key): a resume may add seeds and values, and runs
    only those not yet in ``sweep.csv``.
    """
    return {
        "mission": Path(mission).name,
        "mission_sha256": _sha256(mission),
        "reads_sha256": {Path(p).name: _sha256(p) for p in reads},
        "overrides": list(overrides),
        "coordination": coordination,
        "solver": solver,
        "grid_keys": list(grid_keys),
    }


def _sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def files_read(mission: Any) -> list[str]:
    """The files a loaded mission reads besides itself: an IR-SIM world."""
    own = getattr(mission, "irsim", None) or mission
    world = getattr(own.simulation, "world", None)
    return [world] if isinstance(world, str) else []


def resume(
    path: Path, jobs: Sequence[Job], grid_keys: Sequence[str], settings: dict | None = None
) -> tuple[list[Job], CsvAppender]:
    """The jobs not yet in ``path`` and a writer appending to it.

    An existing file is rewritten without its torn last line (a run stopped while
    writing). One with other columns than this sweep's, or made with other
    ``settings`` (the mission file's bytes, the overrides, the method and the
    back-end, kept in ``sweep.json``), or with no ``sweep.json`` beside it, is refused:
    its rows are not (known to be) this sweep's runs.
    """
    columns, old = read_rows(path)
    if columns and not {"seed", *grid_keys} <= set(columns):
        raise InputError(f"{path}: another sweep's rows (columns {', '.join(columns)}); use another --out")
    recorded = path.with_suffix(".json")
    if settings is not None:
        if columns and not recorded.exists():
            raise InputError(
                f"{path}: rows of a sweep with no {recorded.name} (its settings are unknown); use another --out"
            )
        if columns:
            before = json.loads(recorded.read_text(encoding="utf-8"))
            changed = sorted(k for k in settings.keys() | before.keys() if settings.get(k) != before.get(k))
            if changed:
                raise InputError(f"{path}: made with other settings ({', '.join(changed)} differ); use another --out")
        recorded.write_text(json.dumps(settings, indent=2) + "\n", encoding="utf-8")
    if columns:
        with path.open("w", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, fieldnames=columns, lineterminator="\n")
            writer.writeheader()
            writer.writerows(old)
    done = {key_of(r, grid_keys) for r in old}
    todo = [job for job in jobs if (str(job[2]), *(v for _, v in job[5])) not in done]
    return todo, CsvAppender(path, columns or None)


def finished_rows(path: Path, jobs: Sequence[Job], grid_keys: Sequence[str]) -> list[dict[str, str]]:
    """The rows of ``path`` that are runs of ``jobs``, one per run, in the order of ``jobs``."""
    order = {(str(job[2]), *(v for _, v in job[5])): n for n, job in enumerate(jobs)}
    _, rows = read_rows(path)
    mine: dict[tuple[str, ...], dict[str, str]] = {}
    for row in rows:
        key = key_of(row, grid_keys)
        if key in order:
            mine.setdefault(key, row)
    return sorted(mine.values(), key=lambda r: order[key_of(r, grid_keys)])


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a rate ``successes / n`` (module docstring)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = p + z * z / (2 * n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (centre - half) / (1 + z * z / n), (centre + half) / (1 + z * z / n)


def _yes(value: object) -> bool:
    return value is True or str(value) == "True"


def groups(rows: Sequence[dict[str, Any]], grid_keys: Sequence[str]) -> dict[tuple[str, ...], list[dict[str, Any]]]:
    """The rows by their grid values, in the order they first appear."""
    out: dict[tuple[str, ...], list[dict[str, Any]]] = {}
    for row in rows:
        out.setdefault(tuple(str(row[k]) for k in grid_keys), []).append(row)
    return out


def report(rows: Sequence[dict[str, Any]], grid_keys: Sequence[str], title: str) -> str:
    """``report.md``: per grid value, runs, the rates with their 95 % intervals, the mean final error."""
    lines = [f"# Sweep: {title}", "", f"{len(rows)} runs.", ""]
    rates = [k for k in RATES if any(str(r.get(k, "")) not in ("", "None") for r in rows)]
    head = [*grid_keys, "runs", *(f"{k.replace('_', ' ')} (95 % interval)" for k in rates), "mean final error [m]"]
    lines += ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for values, group in groups(rows, grid_keys).items():
        cells = [*values, str(len(group))]
        for k in rates:
            answered = [r for r in group if str(r.get(k, "")) not in ("", "None")]
            yes = sum(_yes(r[k]) for r in answered)
            lo, hi = wilson(yes, len(answered))
            cells.append(f"{yes}/{len(answered)} ({100 * lo:.0f}–{100 * hi:.0f} %)")
        errors = [float(r["final_error"]) for r in group if str(r.get("final_error", "")) not in ("", "None")]
        cells.append(f"{sum(errors) / len(errors):.4f}" if errors else "")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot(rows: Sequence[dict[str, Any]], key: str, path: Path) -> None:
    """``sweep.png``: each rate against the one swept key's values, with its 95 % interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by = groups(rows, [key])
    labels = [values[0] for values in by]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for k, marker in zip(RATES, "os"):
        points = []
        for group in by.values():
            answered = [r for r in group if str(r.get(k, "")) not in ("", "None")]
            if answered:
                yes = sum(_yes(r[k]) for r in answered)
                lo, hi = wilson(yes, len(answered))
                points.append((yes / len(answered), lo, hi))
        if len(points) == len(labels):
            x = range(len(labels))
            rate = [p for p, _, _ in points]
            err = [[max(p - lo, 0.0) for p, lo, _ in points], [max(hi - p, 0.0) for p, _, hi in points]]  # round-off
            ax.errorbar(x, rate, yerr=err, marker=marker, capsize=4, label=f"{k.replace('_', ' ')} (95 % interval)")
    ax.set_xticks(range(len(labels)), labels)
    ax.set(xlabel=key, ylabel="rate", ylim=(-0.05, 1.05))
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def counts(rows: Sequence[dict[str, Any]]) -> str:
    """``goal reached 26/30, scored 23/30, ...``: the yes/no columns counted."""
    parts = [f"{len(rows)} runs"]
    stopped = sum(1 for r in rows if r["stopped"])
    if stopped:
        parts.append(f"stopped early {stopped}")
    for key in RATES:
        values = [r[key] for r in rows if str(r.get(key, "")) not in ("", "None")]
        if values:
            parts.append(f"{key.replace('_', ' ')} {sum(_yes(v) for v in values)}/{len(values)}")
    inside = sum(1 for r in rows if float(r["inside_safe_distance"] or 0) > 0)
    parts.append(f"inside a safe distance {inside}/{len(rows)}")
    return ", ".join(parts)
