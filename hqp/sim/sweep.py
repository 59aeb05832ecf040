"""One mission over many seeds: a row of results per seed, and the counts a paper reports.

``hqp sweep missions/kick_to_goal.yaml --seeds 0-29`` runs the file once per seed
(the sensors' noise and the link's late packets change with it) and writes
``sweep.csv``: per seed, why the run stopped (empty when it ran its duration), the
final state, the final error to its goal and whether it was reached, the kicks and
whether the ball was scored, the closest approach to each obstacle and how far the
path went inside a safe distance, and the controller's mean time per step.
"""

from __future__ import annotations

import csv
import re
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from ..errors import InputError
from . import outputs
from .runner import RunFailed, Simulation

#: at most this many seeds in one sweep (a typo like 0-1000000 is refused, not run for a day)
MAX_SEEDS = 10_000


def parse_seeds(text: str) -> list[int]:
    """``"0-29"``, ``"3,5,8"``, ``"0-4,10"``: the seeds, in order, each once."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not m:
            raise InputError(f"--seeds: expected seeds like 0-29 or 3,5,8, found {part!r} in {text!r}")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if hi < lo:
            raise InputError(f"--seeds: the range {part!r} runs backwards")
        if hi - lo + 1 + len(seeds) > MAX_SEEDS:
            raise InputError(f"--seeds: more than {MAX_SEEDS} seeds in {text!r}")
        seeds.extend(s for s in range(lo, hi + 1) if s not in seeds)
    return seeds


def row_of(seed: int, summary: dict) -> dict[str, object]:
    """The flat sweep row of one run's ``summary.json``."""
    r = summary["result"]
    row: dict[str, object] = {
        "seed": seed,
        "stopped": summary["stopped"] or "",
        "final_state": r.get("final_state", ""),
        "goal_reached": r.get("goal_reached", ""),
        "final_error": r.get("final_error", ""),
        "kicks": r.get("kicks", ""),
        "scored": r.get("scored", ""),
    }
    for name, c in r.get("min_clearance", {}).items():
        row[f"min_clearance_{name}"] = c
    inside = r.get("inside_safe_distance", {})
    row["inside_safe_distance"] = max(inside.values()) if inside else 0.0
    row["mean_step_time"] = summary["timing"]["mean_step_time"]
    return row


Job = tuple[str, tuple[str, ...], int, "str | None", "str | None"]


def run_seed(job: Job) -> dict[str, object]:
    """One seed's row: ``job`` is ``(mission file, overrides, seed, coordination, solver)`` (picklable)."""
    from ..mission import load_mission

    path, overrides, seed, coordination, solver = job
    mission = load_mission(path, overrides)
    sim = Simulation(mission, seed=seed, coordination=coordination, solver=solver)
    stopped = None
    try:
        sim.run()
    except RunFailed as exc:
        stopped = str(exc)
    return row_of(seed, outputs.summarize(mission, sim.trace, sim.method, sim.solver_name, seed, stopped=stopped))


def sweep(
    path: str | Path,
    seeds: Sequence[int],
    *,
    overrides: Sequence[str] = (),
    coordination: str | None = None,
    solver: str | None = None,
    workers: int = 1,
    dask: Any = None,
) -> Iterator[dict[str, object]]:
    """One row per seed (:func:`row_of`), yielded as each run ends.

    In this process (``workers=1``), in a pool of ``workers`` processes, or on a Dask
    cluster (``dask``: a scheduler address or a ``distributed.Client``); rows come in
    the order runs finish, and a seed's row is the same wherever it ran (one
    generator per seed). A run that stops on a failed step (``on_solver_failure:
    stop``) is a row with its ``stopped``; the sweep goes on. The caller keeps what
    it was given if it stops the sweep (Ctrl-C).
    """
    jobs: list[Job] = [(str(path), tuple(overrides), seed, coordination, solver) for seed in seeds]
    if dask is not None:
        from distributed import Client
        from distributed import as_completed as dask_completed

        client = Client(dask) if isinstance(dask, str) else dask
        for fut in dask_completed(client.map(run_seed, jobs, pure=False)):
            yield fut.result()
    elif workers <= 1:
        yield from map(run_seed, jobs)
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = [pool.submit(run_seed, job) for job in jobs]
            try:
                for fut in as_completed(futures):
                    yield fut.result()
            finally:
                for fut in futures:  # Ctrl-C or an error: no new runs
                    fut.cancel()


def write_csv(rows: Iterable[dict[str, object]], path: Path) -> None:
    """``sweep.csv``: a header of every column any row has, a line per row (missing cells empty)."""
    rows = list(rows)
    columns = list(dict.fromkeys(key for row in rows for key in row))
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=columns, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)


def counts(rows: Sequence[dict[str, object]]) -> str:
    """``goal reached 26/30, scored 23/30, ...``: the yes/no columns counted."""
    parts = [f"{len(rows)} runs"]
    stopped = sum(1 for r in rows if r["stopped"])
    if stopped:
        parts.append(f"stopped early {stopped}")
    for key in ("goal_reached", "scored"):
        values = [r[key] for r in rows if r[key] != ""]
        if values:
            parts.append(f"{key.replace('_', ' ')} {sum(bool(v) for v in values)}/{len(values)}")
    inside = sum(1 for r in rows if r["inside_safe_distance"])
    parts.append(f"inside a safe distance {inside}/{len(rows)}")
    return ", ".join(parts)
