r"""The mission loop at scale (``hqp scaling --missions``): the flock of N robots, central and decentralised.

Each row runs ``missions/flock.yaml`` with ``N`` robots for ``duration`` seconds of
simulated time in a process of its own (so that its peak memory is its own) and reads
its trace: the controller's mean, median and 99th-percentile step (from the robots' poses
to their commands, as ``hqp run`` prints them), the run's wall time per step (the world's
step and the outputs too) and the process's peak resident memory. The flock is the
shipped mission scaled: the grid of ``N`` at the file's spacing, its spread held at the
grid's own, its centre moved left so that the grid starts clear of the obstacles.
The growth exponent is the least-squares slope of :math:`\log t` against :math:`\log N`.

Next to them, where IR-SIM is installed, IR-SIM's own step for the same ``N``
(:func:`run_irsim`), measured on the same machine in the same command: the yardstick
of issue 23 ("the flock at IR-SIM's own 100-robot step") holds or not on the machine
at hand, not on the one that first measured it.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..tasks.team import pattern

#: the shipped flock's grid spacing [m] and the obstacles' left edge [m]
SPACING, OBSTACLES_FROM = 0.12, 1.0
#: IR-SIM's step is timed up to this team size (its own step at 1000 robots is already seconds a run)
IRSIM_UP_TO = 1000
#: the label of IR-SIM's rows
IRSIM = "IR-SIM step"


@dataclass
class MissionSize:
    """One run's figures: step times [s], peak memory [MB]."""

    robots: int
    solving: str
    steps: int
    wall: float  #: the run's wall time per step, world and outputs included
    mean: float
    p50: float
    p99: float
    peak_mb: float


def flock_overrides(robots: int, solving: str, duration: float) -> list[str]:
    """The ``--set`` overrides of the scaled flock (module docstring)."""
    grid = pattern("grid", robots, SPACING)
    variance = float(np.sum((grid - grid.mean(axis=0)) ** 2) / robots)
    half_width = float(grid[:, 0].max() - grid[:, 0].min()) / 2
    centre = min(0.0, OBSTACLES_FROM - 0.3 - half_width)
    return [
        f"team.pattern.size={robots}",
        f"tasks.compact.variance={variance:.6g}",
        f"team.pattern.center=[{centre:.4g}, 0.0]",
        f"simulation.duration={duration:g}",
        f"coordination.solving={solving}",
        "outputs.figures=false",
    ]


_CHILD = """
import json, resource, sys, time
from hqp.mission import load_mission
from hqp.sim import simulation_for
spec = load_mission(sys.argv[1], sys.argv[3:])
sim = simulation_for(spec)
t0 = time.perf_counter()
sim.run()
wall = time.perf_counter() - t0
t = sim.trace.step_times
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
json.dump({"times": t, "wall": wall, "peak_kb": peak}, open(sys.argv[2], "w"))
"""


def run_one(mission: Path, robots: int, solving: str, duration: float) -> MissionSize:
    """One scaled flock run in a child process (module docstring)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "figures.json"
        args = [sys.executable, "-c", _CHILD, str(mission), str(out), *flock_overrides(robots, solving, duration)]
        done = subprocess.run(args, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"flock of {robots} ({solving}): {done.stderr.strip().splitlines()[-1:]}")
        figures = json.loads(out.read_text(encoding="utf-8"))
    t = np.asarray(figures["times"], dtype=np.float64)
    return MissionSize(
        robots,
        solving,
        t.size,
        figures["wall"] / t.size,
        float(t.mean()),
        float(np.percentile(t, 50)),
        float(np.percentile(t, 99)),
        figures["peak_kb"] / 1024.0,
    )


_IRSIM_CHILD = """
import json, resource, sys, time
import irsim
env = irsim.make(sys.argv[1], headless=True, display=False)
assert len(env.robot_list) == int(sys.argv[3]), len(env.robot_list)
import numpy as np
start = [r.state[:2, 0].tolist() for r in env.robot_list]
commands = [np.array([[0.5], [0.2]]) for _ in env.robot_list]  # (v, omega): every robot on an arc
times = []
for _ in range(int(sys.argv[4])):
    t0 = time.perf_counter()
    env.step(commands)
    times.append(time.perf_counter() - t0)
moved = sum(1 for r, p in zip(env.robot_list, start) if r.state[:2, 0].tolist() != p)
env.end(0)
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
json.dump({"times": times, "peak_kb": peak, "moved": moved}, open(sys.argv[2], "w"))
"""


def irsim_world(robots: int, dt: float) -> dict:
    """IR-SIM's circle swap (``missions/irsim/swap.yaml``) with ``robots`` robots, stepped every ``dt`` [s].

    The circle's radius grows with the team (``max(5, N / 10)`` m: about 0.63 m of arc a
    robot, the 100-robot swap's); collisions are counted and passed through.
    """
    radius = max(5.0, robots / 10.0)
    half = radius + 1.0
    return {
        "world": {
            "height": 2 * half,
            "width": 2 * half,
            "step_time": dt,
            "sample_time": dt,
            "offset": [-half, -half],
            "collision_mode": "unobstructed",
            "control_mode": "auto",
        },
        "robot": [
            {
                "number": robots,
                "distribution": {"name": "circle", "radius": radius, "center": [0, 0]},
                "kinematics": {"name": "diff"},
                "shape": {"name": "circle", "radius": 0.2},
                "vel_min": [-1.0, -1.0],
                "vel_max": [1.0, 1.0],
                "goal_threshold": 0.1,
                "arrive_mode": "position",
            }
        ],
    }


def run_irsim(robots: int, duration: float, dt: float = 0.05) -> MissionSize:
    """IR-SIM's own step for ``robots`` robots: ``env.step(commands)``, its kinematics, collisions and arrivals.

    :func:`irsim_world`, ``duration / dt`` steps with every robot commanded along an arc
    (0.5 m/s, 0.2 rad/s), in a child process (its peak memory its own): what IR-SIM costs a
    step when a controller (hqp's, in docs/irsim.md) gives the commands. ``wall`` and
    ``mean`` are both the mean ``env.step``.
    """
    import yaml

    steps = max(1, round(duration / dt))
    with tempfile.TemporaryDirectory() as tmp:
        world, out = Path(tmp) / "world.yaml", Path(tmp) / "figures.json"
        world.write_text(yaml.safe_dump(irsim_world(robots, dt)), encoding="utf-8")
        args = [sys.executable, "-c", _IRSIM_CHILD, str(world), str(out), str(robots), str(steps)]
        done = subprocess.run(args, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"IR-SIM world of {robots}: {done.stderr.strip().splitlines()[-1:]}")
        figures = json.loads(out.read_text(encoding="utf-8"))
    if figures["moved"] < robots:  # a world whose robots stand still would time less than IR-SIM's step does
        raise RuntimeError(f"IR-SIM world of {robots}: only {figures['moved']} robots moved")
    t = np.asarray(figures["times"], dtype=np.float64)
    mean = float(t.mean())
    p50, p99 = float(np.percentile(t, 50)), float(np.percentile(t, 99))
    return MissionSize(robots, IRSIM, t.size, mean, mean, p50, p99, figures["peak_kb"] / 1024.0)


def growth(rows: list[MissionSize], solving: str) -> float | None:
    """The slope of log(mean step) against log(N) for one way of solving (``None`` with fewer than two sizes)."""
    pts = [(r.robots, r.mean) for r in rows if r.solving == solving]
    if len(pts) < 2:
        return None
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def format_missions(rows: list[MissionSize]) -> str:
    """The table and the growth exponents."""
    head = (
        f"{'robots':>6} {'solving':<14} {'steps':>5} {'wall [ms]':>9} {'mean [ms]':>10} {'p50 [ms]':>9} "
        f"{'p99 [ms]':>9} {'peak [MB]':>9}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r.robots:>6} {r.solving:<14} {r.steps:>5} {1e3 * r.wall:>9.1f} {1e3 * r.mean:>10.1f} "
            f"{1e3 * r.p50:>9.1f} {1e3 * r.p99:>9.1f} {r.peak_mb:>9.0f}"
        )
    for solving in ("central", "decentralised", IRSIM):
        k = growth(rows, solving)
        if k is not None and not math.isnan(k):
            sizes = [r.robots for r in rows if r.solving == solving]
            lines.append(f"growth, {solving}: N^{k:.2f} over N = {min(sizes)}..{max(sizes)} (mean step)")
    lines.append(
        "mean, p50, p99: the controller's step (poses to commands), as hqp run prints it; wall: the whole run per "
        "step (world, outputs); peak: the run's process, resident"
    )
    if any(r.solving == IRSIM for r in rows):
        lines.append(
            f"{IRSIM}: IR-SIM's own env.step(commands) for N robots given their commands (kinematics, collisions, "
            "arrivals), measured here in this run"
        )
    return "\n".join(lines)
