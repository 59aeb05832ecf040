r"""Worlds nobody here tuned for: generated IR-SIM worlds under hqp's controllers and IR-SIM's own (``hqp worlds``).

Five families, each drawn from a seed (the same seed, the same world, whoever drives):

* ``circles_swap`` — 16 robots swap across a 6 m circle through 6 circles at its middle;
* ``clutter`` — 4 robots to the opposite corners of a 20 m square through 40 random
  circles and 8 random polygons (none within 1.2 m of a start or a goal);
* ``passage`` — 6 robots each way through a 1.6 m gap in a wall across the world;
* ``crossing`` — 3 robots across a stream of 8 circles moving at 0.4-0.9 m/s;
* ``crowd`` — 12 robots swap across a 4 m circle at 3 m/s (IR-SIM's collision_avoidance
  world, its positions jittered).

Every robot is a diff robot of radius 0.2 m (1 m/s; the crowd's 3 m/s), IR-SIM steps
them every 0.1 s with ``collision_mode: stop`` (a robot that touches anything stops,
and counts as collided). The drivers: hqp's :class:`~hqp.integrations.irsim.IrsimController`
under ``hqp``, ``nsb`` and ``strict`` (default settings: the grid guidance, the pair
levels, the passing rule), and IR-SIM's behaviours ``dash`` (straight at the goal),
``rvo``, ``orca`` (a group behaviour, needs ``pyrvo``) and ``sfm``. A driver that cannot
run (``orca`` without ``pyrvo``) is a row that says so, never a silent gap.

Per run: robots arrived, robots collided, the time all had arrived (``None``: not within
the family's time), the smallest gap between bodies (robot-robot and robot-obstacle,
from the centres every step: negative is overlap), and the mean time of a step of the
driver (hqp's controller; an IR-SIM behaviour's whole ``env.step``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import yaml

from ..geometry import Circle, Polygon
from ..integrations.irsim_obstacles import Obstacles

#: the families of the module docstring
FAMILIES = ("circles_swap", "clutter", "passage", "crossing", "crowd")
#: hqp's methods, then IR-SIM's behaviours
DRIVERS = ("hqp", "nsb", "strict", "dash", "rvo", "orca", "sfm")
HQP_METHODS = ("hqp", "nsb", "strict")
RADIUS = 0.2  #: every robot's [m]
STEP = 0.1  #: IR-SIM's step [s]
#: how long a family may take [s]
TIME = {"circles_swap": 60.0, "clutter": 90.0, "passage": 90.0, "crossing": 40.0, "crowd": 30.0}


@dataclass
class WorldRun:
    """One world under one driver (module docstring)."""

    family: str
    seed: int
    driver: str
    robots: int
    arrived: int | None
    collided: int | None
    all_arrived_at: float | None  #: [s]
    min_gap: float | None  #: [m]
    step_time: float | None  #: [s]
    note: str = ""  #: why a driver did not run


def _robot(start, goal, v: float, behaviour: dict | None) -> dict:
    entry = {
        "kinematics": {"name": "diff"},
        "shape": {"name": "circle", "radius": RADIUS},
        "state": [float(start[0]), float(start[1]), float(math.atan2(goal[1] - start[1], goal[0] - start[0]))],
        "goal": [float(goal[0]), float(goal[1]), 0.0],
        "vel_max": [v, v],
        "vel_min": [-v, -v],
        "goal_threshold": 0.2,
        "arrive_mode": "position",
    }
    if behaviour is not None:
        entry["behavior"] = behaviour
    return entry


def _circle(center, radius: float) -> dict:
    return {"shape": {"name": "circle", "radius": float(radius)}, "state": [float(center[0]), float(center[1]), 0.0]}


def _polygon(vertices) -> dict:
    return {"shape": {"name": "polygon", "vertices": np.asarray(vertices).tolist()}, "state": [0.0, 0.0, 0.0]}


def _ring(n: int, radius: float, center, rng, jitter: float = 0.0) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` starts on a circle, each going to the opposite point."""
    pairs = []
    for k in range(n):
        a = 2 * math.pi * k / n + rng.uniform(-jitter, jitter)
        start = np.asarray(center) + radius * np.array([math.cos(a), math.sin(a)])
        pairs.append((start, 2 * np.asarray(center) - start))
    return pairs


def _circles_swap(rng) -> tuple[float, list, list]:
    robots = _ring(16, 6.0, (8.0, 8.0), rng, jitter=0.02)
    obstacles = []
    for k in range(6):
        a = 2 * math.pi * k / 6 + rng.uniform(-0.2, 0.2)
        obstacles.append(_circle((8 + 1.6 * math.cos(a), 8 + 1.6 * math.sin(a)), rng.uniform(0.45, 0.65)))
    return 16.0, robots, obstacles


def _clutter(rng) -> tuple[float, list, list]:
    corners = [np.array(c) for c in ((1.5, 1.5), (18.5, 1.5), (18.5, 18.5), (1.5, 18.5))]
    robots = [(c, corners[(k + 2) % 4]) for k, c in enumerate(corners)]
    keep_clear = [p for pair in robots for p in pair]
    obstacles: list[dict] = []
    while len(obstacles) < 48:
        center = rng.uniform(2.5, 17.5, 2)
        if len(obstacles) < 40:
            shape = Circle(center, rng.uniform(0.2, 0.7))
            entry = _circle(center, shape.radius)
        else:
            angles = np.sort(rng.uniform(0, 2 * math.pi, 4))
            radii = rng.uniform(0.4, 1.0, 4)
            vertices = center + np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
            shape = Polygon(vertices)
            entry = _polygon(vertices)
        if min(float(shape.distance(p)) for p in keep_clear) < 1.2:
            continue
        obstacles.append(entry)
    return 20.0, robots, obstacles


def _passage(rng) -> tuple[float, list, list]:
    gap_y = rng.uniform(5.0, 9.0)
    half = 0.8
    wall = [
        {"shape": {"name": "rectangle", "length": 0.3, "width": gap_y - half}, "state": [7.0, (gap_y - half) / 2, 0.0]},
        {
            "shape": {"name": "rectangle", "length": 0.3, "width": 14.0 - gap_y - half},
            "state": [7.0, (14.0 + gap_y + half) / 2, 0.0],
        },
    ]
    robots = []
    for k in range(6):
        y = 2.0 + 2.0 * k + rng.uniform(-0.2, 0.2)
        robots.append((np.array([1.5, y]), np.array([12.5, 12.0 - 2.0 * k])))
        robots.append((np.array([12.5, y + 1.0]), np.array([1.5, 13.0 - 2.0 * k])))
    return 14.0, robots, wall


def _crossing(rng) -> tuple[float, list, list]:
    robots = [(np.array([1.0, y]), np.array([13.0, y])) for y in (4.0, 7.0, 10.0)]
    obstacles = []
    for k in range(8):
        x = 3.0 + 8.0 * k / 7 + rng.uniform(-0.3, 0.3)
        down = k % 2 == 0
        speed = rng.uniform(0.4, 0.9)
        y0, y1 = (13.0, 1.0) if down else (1.0, 13.0)
        y0 += rng.uniform(-4.0, 4.0) * (1 if not down else -1)
        entry = _circle((x, y0), rng.uniform(0.3, 0.5))
        entry.update(kinematics={"name": "omni"}, behavior={"name": "dash"}, goal=[x, y1, 0.0], vel_max=[speed, speed])
        obstacles.append(entry)
    return 14.0, robots, obstacles


def _crowd(rng) -> tuple[float, list, list]:
    return 10.0, _ring(12, 4.0, (5.0, 5.0), rng, jitter=0.03), []


_MAKERS: dict[str, Callable] = {
    "circles_swap": _circles_swap,
    "clutter": _clutter,
    "passage": _passage,
    "crossing": _crossing,
    "crowd": _crowd,
}


def _behaviour(driver: str, v: float) -> tuple[dict | None, dict | None]:
    """``(behavior, group_behavior)`` of IR-SIM's driver ``driver`` (hqp's methods: neither)."""
    if driver == "dash":
        return {"name": "dash"}, None
    if driver == "rvo":
        return {"name": "rvo", "vxmax": v, "vymax": v, "acce": 1.0, "factor": 1.0, "neighbor_threshold": 5.0}, None
    if driver == "sfm":
        return {"name": "sfm", "vmax": v, "neighbor_threshold": 5.0}, None
    if driver == "orca":
        return None, {
            "name": "orca",
            "neighborDist": 10.0,
            "maxNeighbors": 10,
            "timeHorizon": 5.0,
            "timeHorizonObst": 5.0,
            "safe_radius": 0.05,
        }
    return None, None


def world_data(family: str, seed: int, driver: str = "hqp") -> dict:
    """The IR-SIM world of ``family`` drawn from ``seed``, with IR-SIM's ``driver`` as the robots' behaviour."""
    rng = np.random.default_rng([FAMILIES.index(family), seed])
    size, robots, obstacles = _MAKERS[family](rng)
    v = 3.0 if family == "crowd" else 1.0
    behaviour, group = _behaviour(driver, v)
    entries = [_robot(s, g, v, behaviour) for s, g in robots]
    if group is not None:  # one group: IR-SIM gives a group behaviour to a list entry with 'number'
        entries = [
            {
                **entries[0],
                "number": len(entries),
                "distribution": {"name": "manual"},
                "state": [e["state"] for e in entries],
                "goal": [e["goal"] for e in entries],
                "group_behavior": group,
            }
        ]
    data = {
        "world": {"height": size, "width": size, "step_time": STEP, "collision_mode": "stop", "control_mode": "auto"},
        "robot": entries,
    }
    if obstacles:
        data["obstacle"] = obstacles
    return data


def run_world(family: str, seed: int, driver: str, folder: Path) -> WorldRun:
    """``family``'s world of ``seed`` under ``driver`` (module docstring), its file written to ``folder``."""
    from ..integrations.irsim import IrsimController, import_irsim, robot_poses

    if driver == "orca":
        from importlib.util import find_spec

        if find_spec("pyrvo") is None:
            return WorldRun(family, seed, driver, 0, None, None, None, None, None, "needs pyrvo (pip install pyrvo)")
    path = folder / f"{family}_{seed}_{driver}.yaml"
    path.write_text(yaml.safe_dump(world_data(family, seed, driver), sort_keys=False))
    irsim = import_irsim()
    env = irsim.make(str(path), headless=True, display=False, seed=seed, log_level="ERROR")
    try:
        robots = list(env.robot_list)
        controller = IrsimController.from_env(env, method=driver) if driver in HQP_METHODS else None
        obstacles = Obstacles(env.obstacle_list)
        radii = np.array([float(r.radius) for r in robots])
        steps = round(TIME[family] / STEP)
        gap, times, all_at = math.inf, [], None
        for k in range(steps):
            poses = robot_poses(robots)
            gap = min(gap, _closest_gap(poses[:, :2], radii, obstacles))
            t = time.perf_counter()
            if controller is not None:
                action = controller.step(env)
                times.append(time.perf_counter() - t)
                env.step(action)
            else:
                env.step()
                times.append(time.perf_counter() - t)
            obstacles.refresh()
            if all(r.arrive for r in robots):
                all_at = round((k + 1) * STEP, 10)
                break
        return WorldRun(
            family,
            seed,
            driver,
            len(robots),
            sum(bool(r.arrive) for r in robots),
            sum(bool(r.collision) or bool(getattr(r, "stop_flag", False)) for r in robots),
            all_at,
            float(gap),
            float(np.mean(times)) if times else None,
        )
    finally:
        env.end(0)


def _closest_gap(centres: np.ndarray, radii: np.ndarray, obstacles: Obstacles) -> float:
    """The smallest gap [m] between two robots' bodies or a robot's body and an obstacle (negative: overlap)."""
    gap = math.inf
    if len(centres) > 1:
        d = np.linalg.norm(centres[:, None] - centres[None], axis=-1) - radii[:, None] - radii[None]
        gap = float(np.min(d + np.diag(np.full(len(centres), math.inf))))
    for seen in obstacles.seen:
        gap = min(gap, float(np.min(seen.geometry.distances(centres) - seen.radius - radii)))
    return gap


def run_benchmark(
    seeds: Sequence[int],
    families: Sequence[str] = FAMILIES,
    drivers: Sequence[str] = DRIVERS,
    *,
    folder: Path,
    progress: Callable[[str], None] | None = None,
) -> list[WorldRun]:
    """Every family x seed x driver (module docstring); the worlds' files kept in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    rows = []
    for family in families:
        for seed in seeds:
            for driver in drivers:
                if progress is not None:
                    progress(f"{family} seed {seed}: {driver}")
                rows.append(run_world(family, seed, driver, folder))
    return rows


def summary_table(rows: Sequence[WorldRun]) -> str:
    """Markdown, per family and driver over the seeds (:class:`WorldRun`'s figures).

    Robots arrived and collided, the worlds where all arrived, the median time to all
    arrived [s], the smallest gap between bodies [cm] and the mean step [ms].
    """
    lines = [
        "| family | driver | arrived | collided | all arrived | time to all [s] | min gap [cm] | step [ms] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for family in dict.fromkeys(r.family for r in rows):
        for driver in dict.fromkeys(r.driver for r in rows):
            group = [r for r in rows if r.family == family and r.driver == driver]
            if not group:
                continue
            if group[0].note:
                lines.append(f"| {family} | {driver} | {group[0].note} | | | | | |")
                continue
            robots = sum(r.robots for r in group)
            done = [r.all_arrived_at for r in group if r.all_arrived_at is not None]
            cells = [
                family,
                driver,
                f"{sum(r.arrived for r in group)}/{robots}",
                f"{sum(r.collided for r in group)}/{robots}",
                f"{len(done)}/{len(group)}",
                f"{np.median(done):.1f}" if done else "–",
                f"{100 * min(r.min_gap for r in group):.1f}",
                f"{1000 * np.mean([r.step_time for r in group]):.2f}",
            ]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_csv(rows: Sequence[WorldRun], path: Path) -> None:
    """One line per run, the fields of :class:`WorldRun`."""
    import csv

    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(asdict(rows[0])))
        writer.writeheader()
        for r in rows:
            writer.writerow(asdict(r))


def plot(rows: Sequence[WorldRun], path: Path) -> None:
    """Per family, each driver's share of robots arrived (bar) and collided (red, below the axis)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    families = list(dict.fromkeys(r.family for r in rows))
    drivers = list(dict.fromkeys(r.driver for r in rows))
    fig, axes = plt.subplots(1, len(families), figsize=(3.2 * len(families), 3.4), sharey=True, squeeze=False)
    for ax, family in zip(axes[0], families):
        arrived, collided = [], []
        for driver in drivers:
            group = [r for r in rows if r.family == family and r.driver == driver and not r.note]
            robots = sum(r.robots for r in group) or 1
            arrived.append(sum(r.arrived for r in group) / robots if group else 0.0)
            collided.append(-sum(r.collided for r in group) / robots if group else 0.0)
        x = np.arange(len(drivers))
        ax.bar(x, arrived, color=["tab:blue" if d in HQP_METHODS else "tab:gray" for d in drivers])
        ax.bar(x, collided, color="tab:red")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xticks(x, drivers, rotation=60)
        ax.set_title(family)
        ax.set_ylim(-1.05, 1.05)
    axes[0][0].set_ylabel("arrived (up) / collided (down), share of robots")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
