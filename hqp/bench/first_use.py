"""What a fresh process pays before its first answer: ``import hqp`` and the first solve, per back-end.

Each measurement runs in a new interpreter (``sys.executable``), so nothing is
warm but the operating system's file cache: the figures are those of a user's
first ``hqp.solve`` after ``pip install``. The baseline, measured in the same run
and the same way, is a process that only imports numpy — what any numerical
Python program pays anyway.

The child prints one JSON line: the import time, the first and the second solve
on the paper's case (Sect. 5.1: obstacle task over move-to-goal, bounds), all in
seconds, and the first solve's answer; the parent adds the whole process's wall time.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

#: the child: imports, then two solves of the paper's two levels (the second is warm)
_CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import numpy as np
t1 = time.perf_counter()
if sys.argv[1] == "numpy":
    print(json.dumps({"import": t1 - t0, "first": 0.0, "second": 0.0, "u": []}))
    raise SystemExit
import hqp
from hqp.bench.overhead import BOUND, paper_levels
t2 = time.perf_counter()
levels = paper_levels()
lb, ub = np.full(2, -BOUND), np.full(2, BOUND)
method, solver = ("nsb", None) if sys.argv[1] == "nsb" else ("hqp", sys.argv[1])
s = hqp.HierarchySolver(method, solver)
u = s.solve(levels, lb=lb, ub=ub).u
t3 = time.perf_counter()
s.solve(levels, lb=lb, ub=ub)
t4 = time.perf_counter()
print(json.dumps({"import": t2 - t0, "first": t3 - t2, "second": t4 - t3, "u": u.tolist()}))
"""


@dataclass(frozen=True)
class FirstUse:
    """Medians over the repeats [s]: the whole process, its imports, the first and the second solve.

    ``u`` is the first solve's answer in the last process (empty for the numpy baseline).
    """

    what: str
    process: float
    imports: float
    first: float
    second: float
    u: tuple[float, ...]


def measure(what: str, repeat: int = 3) -> FirstUse:
    """``what``: ``"numpy"`` (the baseline), ``"nsb"`` (no back-end) or a back-end name."""
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", _CHILD, what], capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t0
        if done.returncode != 0:
            tail = done.stderr.strip().splitlines()[-1:] or ["no message"]
            raise RuntimeError(f"first use of {what!r}: the child process failed: {tail[0]}")
        runs.append((wall, json.loads(done.stdout.strip().splitlines()[-1])))
    med = statistics.median
    return FirstUse(
        what,
        med(w for w, _ in runs),
        med(r["import"] for _, r in runs),
        med(r["first"] for _, r in runs),
        med(r["second"] for _, r in runs),
        tuple(runs[-1][1]["u"]),
    )


def run(solvers: list[str], repeat: int = 3, progress: Callable[[str], None] | None = None) -> list[FirstUse]:
    """The baseline, the closed form and every back-end of ``solvers``, each in fresh processes."""
    say = progress or (lambda what: None)
    rows = []
    for what in ["numpy", "nsb", *solvers]:
        say(what)
        rows.append(measure(what, repeat))
    return rows


def format_report(rows: list[FirstUse]) -> str:
    """The table printed by ``hqp first-use`` (times in seconds; ratios to the numpy-only process)."""
    base = rows[0].process
    head = (
        f"{'first use of':<20} {'process [s]':>11} {'imports [s]':>11} {'1st solve [s]':>13} "
        f"{'2nd [ms]':>9} {'ratio':>6}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        first = "-" if r.what == "numpy" else f"{r.first:.3f}"
        second = "-" if r.what == "numpy" else f"{1e3 * r.second:.3f}"
        lines.append(
            f"{r.what:<20} {r.process:>11.3f} {r.imports:>11.3f} {first:>13} {second:>9} {r.process / base:>6.2f}"
        )
    lines.append("")
    lines.append(
        "each row: new interpreters (median of the repeats); process = the whole run of one, from start to exit; "
        "ratio = process / that of a process importing numpy only"
    )
    return "\n".join(lines)


if __name__ == "__main__":  # the core install has no CLI: python -m hqp.bench.first_use
    from ..backends import installed_solvers

    names = [s for s in installed_solvers() if not s.startswith("qpsolvers:")]
    print(format_report(run(names, progress=lambda what: print(f"first use of {what} ...", file=sys.stderr))))
