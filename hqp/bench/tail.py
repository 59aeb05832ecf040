r"""A run's tail: its controller steps' p99 over p50, and what the machine alone makes of it.

``hqp run`` prints a run's median step (p50), its 99th percentile (p99) and its
largest. In a run of 401 steps the p99 is the fifth slowest step: four slow steps
leave it at the level of the others, a fifth sets it. What a step's time holds beyond
its work is partly the run's (the first step, the first step of a task's code) and
partly the machine's: whatever takes the CPU away (the scheduler's timer, the other
processes, a virtual machine's host) lands in some step, which pays for it. So
:func:`measure` gives, for ``missions/move_to_goal.yaml``:

* **fresh processes**, one run each, as ``hqp run`` pays it (first uses, cold caches);
* **later runs** in this process, with and without the loop's warm-up
  (:mod:`hqp.sim.loop`);
* **the run's own steps** (the *profile*): each step's median over several runs, the
  interruptions filtered out; its p99 over p50 is the run's own tail;
* **the machine's on top** (the *floor*): the profile replayed as fixed work of those
  lengths, made of the same controller step at one pose (:func:`floor_times`), just
  before each later run. Its p99 over p50 is the run's own tail with what the machine's
  interruptions alone add to it: where the runs' figure is the floor's, the rest of
  their tail is the machine's;
* **the interruptions themselves** (:func:`interruptions`): a loop that only reads
  the clock, for a fraction of a second; every gap between two reads longer than
  :data:`GAP` is time the CPU spent elsewhere. How often they come and how long they
  last say how many steps of a run they reach.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: what ``hqp run`` is held to: p99 at most this many times p50
GOAL = 3.0
#: a gap between two clock reads longer than this is an interruption [s] (a read itself: under 0.1 µs)
GAP = 15e-6


@dataclass
class Tail:
    """p99 over p50 of runs of one mission, run by run, and the machine's interruptions (module docstring)."""

    fresh: list[float]  #: fresh processes' runs
    runs: list[float]  #: later runs in this process
    cold: list[float]  #: later runs without the warm-up (``Simulation(warm_up=False)``)
    floor: list[float]  #: the run's own steps replayed as fixed work (:func:`floor_times`), before each later run
    profile: list[float]  #: the run's own steps: each step's median over runs in this process [s]
    fresh_profile: list[float]  #: the same over the fresh processes' runs [s]
    #: :func:`interruptions` (their number, median and 90th percentile [s]) and the seconds watched
    gaps: tuple[int, float, float, float] = (0, 0.0, 0.0, 0.0)

    def lines(self) -> list[str]:
        """The report's lines: per kind of run, the median and range, and how many met :data:`GOAL`."""

        def spread(values: list[float]) -> str:
            met = sum(v <= GOAL for v in values)
            median, low, high = statistics.median(values), min(values), max(values)
            return f"{median:.2f} (runs {low:.2f}-{high:.2f}), at most {GOAL:g} in {met} of {len(values)}"

        count, median, p90, seconds = self.gaps
        every = f"one every {1e3 * seconds / count:.2f} ms" if count else "none"

        def own(profile: list[float]) -> str:
            slowest = int(np.argmax(profile))
            return (
                f"{tail_ratio(profile):.2f} (p50 {statistics.median(profile) * 1e6:.0f} us, the slowest "
                f"{profile[slowest] * 1e6:.0f} us at step {slowest})"
            )

        return [
            "tail: missions/move_to_goal.yaml's controller steps, p99 / p50 of each run (hqp run's figures)",
            f"  fresh processes, as hqp run:  {spread(self.fresh)}",
            f"    their own steps (each step's median over them): {own(self.fresh_profile)}",
            f"  later runs in this process:  {spread(self.runs)}",
            f"    the same without the warm-up:  {spread(self.cold)}",
            f"    their own steps (each step's median over runs made just before): {own(self.profile)}",
            f"    replayed as fixed work of those lengths, the machine's interruptions on top:  {spread(self.floor)}",
            f"  the machine's interruptions (gaps over {GAP * 1e6:.0f} us in {seconds:g} s of clock reads): {count}, "
            f"{every}, median {median * 1e6:.0f} us, 90th percentile {p90 * 1e6:.0f} us",
        ]


def steps(times: Sequence[float]) -> list[float]:
    """Step times as a list of floats [s]."""
    return [float(t) for t in times]


def tail_ratio(step_times: Sequence[float]) -> float:
    """p99 over p50 of a run's step times, as ``summary.json`` gives them (``step_time_p99 / step_time_p50``)."""
    from ..sim.summary import step_time_quantiles

    q = step_time_quantiles(step_times)
    return q["step_time_p99"] / q["step_time_p50"]


def interruptions(seconds: float = 0.2) -> tuple[int, float, float]:
    """Gaps longer than :data:`GAP` in a loop of clock reads for ``seconds``: their number, median, 90th pct [s]."""
    clock = time.perf_counter
    gaps: list[float] = []
    last = start = clock()
    while last - start < seconds:
        now = clock()
        if now - last > GAP:
            gaps.append(now - last)
        last = now
    if not gaps:
        return 0, 0.0, 0.0
    median, p90 = np.percentile(gaps, [50, 90])
    return len(gaps), float(median), float(p90)


#: a fresh interpreter's run of the mission at argv[1], with what ``hqp run`` imports: its step times, as JSON
_FRESH = """
import json, sys
import hqp.cli
from hqp.mission import load_mission
from hqp.sim import Simulation
print(json.dumps(Simulation(load_mission(sys.argv[1])).run().step_times))
"""


def fresh_run(path: Path) -> list[float]:
    """A run's step times [s] in a fresh interpreter (what ``hqp run`` pays: nothing of the run has run before)."""
    done = subprocess.run([sys.executable, "-c", _FRESH, str(path)], capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"a fresh run of {path}: {done.stderr.strip().splitlines()[-1:]}")
    return json.loads(done.stdout)


def floor_times(durations: Sequence[float]) -> list[float]:
    """One timing [s] per entry of ``durations`` [s], of a fixed work that long.

    The work is the library's own control step (:func:`hqp.bench.overhead.library_step`:
    the paper's two tasks through :class:`hqp.Controller`) at the paper's start pose,
    repeated while a whole step fits, then clock reads up to the duration: the same code
    as the mission's steps. Without interruptions every timing is its duration; an
    interruption lengthens the one it lands in, by its own time and the caches it cost.
    """
    from .overhead import library_step, median_time

    step, pose = library_step("nsb"), np.zeros(3)
    one = median_time(lambda: step(pose), repeat=5, number=200)
    clock, out = time.perf_counter, []
    for duration in durations:
        start = clock()
        end = start + duration
        while clock() + one < end:
            step(pose)
        while clock() < end:
            pass
        out.append(clock() - start)
    return out


def measure(path: Path, runs: int, fresh: int = 6, watch: float = 0.2, profile_runs: int = 9) -> Tail:
    """The module docstring's figures: ``fresh`` fresh runs, ``runs`` rounds of later runs, ``watch`` [s] of gaps.

    The run's own steps (:attr:`Tail.profile`) are each step's median over ``profile_runs``
    runs made first; each round then times the floor on them, a run, and a run without
    the warm-up.
    """
    from ..mission import load_mission
    from ..sim import Simulation

    firsts = [fresh_run(path) for _ in range(fresh)]
    mission = load_mission(path)
    Simulation(mission).run()  # this process's first run: what is first in a process is the fresh runs'
    profile = np.median([Simulation(mission).run().step_times for _ in range(profile_runs)], axis=0)
    tail = Tail([tail_ratio(t) for t in firsts], [], [], [], steps(profile), steps(np.median(firsts, axis=0)))
    for _ in range(runs):
        tail.floor.append(tail_ratio(floor_times(tail.profile)))
        tail.runs.append(tail_ratio(Simulation(mission).run().step_times))
        tail.cold.append(tail_ratio(Simulation(mission, warm_up=False).run().step_times))
    tail.gaps = (*interruptions(watch), watch)
    return tail
