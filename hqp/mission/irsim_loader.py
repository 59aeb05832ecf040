"""An IR-SIM mission file (``simulation.engine: irsim``): its world found, checked and read; its tasks a team mission.

The world is checked as a mission file is, before IR-SIM reads it: a relative path must
stay inside the mission file's folder (an absolute one is the user's own choice); the
file at most 1 MB of safe YAML, with IR-SIM's sections only; at most
:data:`~hqp.mission.schema.MAX_CENTRAL` robots and :data:`MAX_OBSTACLES` obstacles; a
step time > 0 of which the duration is a whole number of steps. IR-SIM then reads it
(:func:`hqp.integrations.irsim.read_world`); whatever IR-SIM raises is said as a problem
of ``simulation.world``, never a traceback. The world must have a robot, and a robot with
a ``lidar2d`` where the controller senses by LiDAR. ``hqp validate`` runs every one of
these checks, so it says what ``hqp run`` would.

A file with ``tasks`` and a ``supervisor`` becomes an
:class:`~hqp.mission.irsim_schema.IrsimTeamMissionSpec`: the team and obstacles are
read from the world, so that a task naming a robot or an obstacle the world lacks is named.
"""

from __future__ import annotations

from pathlib import Path

from .checks import cross_references
from .irsim_schema import IrsimControllerSpec, IrsimMissionSpec, IrsimTeamMissionSpec
from .problems import MissionError, Problem, Where

#: the team-mission sections an IR-SIM mission with tasks takes from the file as they are
TEAM_SECTIONS = ("tasks", "supervisor", "coordination")
WORLD = ("simulation", "world")


#: most obstacles an IR-SIM world may have (its shipped examples have a few dozen)
MAX_OBSTACLES = 2000
#: IR-SIM's top-level sections (its env_config)
SECTIONS = ("world", "gui", "robot", "obstacle", "custom")


def irsim_mission(data: dict, where: Where) -> IrsimMissionSpec | IrsimTeamMissionSpec:
    """The IR-SIM mission of the file's ``data``: the built-in hierarchy's, or (with tasks) a team mission."""
    if "tasks" in data or "supervisor" in data:
        return _with_tasks(data, where)
    mission = _world_found(where.validated(IrsimMissionSpec, data), where)
    robots, _, _ = _contents(mission, where)
    if not robots:
        raise where.error([(WORLD, "the world has no robot to drive")])
    _kinds_driven(robots, None, where)
    if mission.controller.sensing == "lidar" and not any(r["lidar"] for r in robots):
        raise where.error([(("controller", "sensing"), "lidar: no robot of the world carries a lidar2d sensor")])
    return mission


def _world_found(mission: IrsimMissionSpec, where: Where) -> IrsimMissionSpec:
    """The mission with its world's path made absolute (relative to the mission file); the file must exist."""
    given = Path(mission.simulation.world)
    base = Path(where.file).parent if where.file not in ("<mission>", "--set") else Path.cwd()
    world = given if given.is_absolute() else base / given
    if not given.is_absolute() and not world.resolve().is_relative_to(base.resolve()):
        raise where.error([(WORLD, f"{given}: a relative world path must stay inside the mission's folder, {base}")])
    if not world.is_file():
        raise where.error([(WORLD, f"no IR-SIM world file at {world}")])
    return mission.model_copy(update={"simulation": mission.simulation.model_copy(update={"world": str(world)})})


def _world_file_checked(mission: IrsimMissionSpec, where: Where) -> None:
    """The world file as data (module docstring), before IR-SIM reads it."""
    from .safe_yaml import read_text, read_yaml

    path = Path(mission.simulation.world)
    try:
        _, data = read_yaml(read_text(path), str(path))
    except MissionError as exc:
        raise where.error([(WORLD, f"{path}: {p.message}") for p in exc.problems]) from None
    if isinstance(data, dict) and isinstance(data.get("irsim"), dict):
        data = data["irsim"]  # IR-SIM's blocks may sit under 'irsim' in a file shared with another simulator
    if not isinstance(data, dict):
        raise where.error([(WORLD, f"{path}: not an IR-SIM world (expected a mapping of {', '.join(SECTIONS)})")])
    unknown = [key for key in data if key not in SECTIONS]
    if unknown:
        raise where.error(
            [(WORLD, f"{path}: not an IR-SIM world: sections {unknown} (IR-SIM's: {', '.join(SECTIONS)})")]
        )
    problems = _counts(data, path) + _step(data, path, mission.simulation.duration)
    if problems:
        raise where.error([(WORLD, message) for message in problems])


def _counts(data: dict, path: Path) -> list[str]:
    from .schema import MAX_CENTRAL as MAX_ROBOTS

    out = []
    for section, most in (("robot", MAX_ROBOTS), ("obstacle", MAX_OBSTACLES)):
        groups = data.get(section) or []
        groups = [groups] if isinstance(groups, dict) else groups
        if not isinstance(groups, list) or not all(isinstance(g, dict) for g in groups):
            out.append(f"{path}: {section}: expected a list of {section} groups")
            continue
        count = 0
        for g in groups:
            number = g.get("number", 1)
            if isinstance(number, bool) or not isinstance(number, int) or number < 0:
                out.append(f"{path}: {section}: number: expected a whole number >= 0, found {number!r}")
                number = 0
            count += number
        if count > most:
            out.append(f"{path}: {count} {section}s, more than the {most} a world may have here")
    return out


def _step(data: dict, path: Path, duration: float) -> list[str]:
    import math

    from .schema import MAX_STEPS

    world = data.get("world") or {}
    step = world.get("step_time", 0.1) if isinstance(world, dict) else 0.1
    if isinstance(step, bool) or not isinstance(step, (int, float)) or not math.isfinite(step) or step <= 0:
        return [f"{path}: world.step_time: expected a number > 0 [s], found {step!r}"]
    steps = duration / step
    if steps > MAX_STEPS:
        return [f"{path}: {steps:.3g} steps of {step} s in {duration} s, more than {MAX_STEPS:.0e}"]
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        lower, upper = math.floor(steps) * step, math.ceil(steps) * step
        return [
            f"simulation.duration: {duration} s is not a whole number of the world's {step} s steps; "
            f"use {lower:.6g} or {upper:.6g}"
        ]
    return []


def _with_tasks(data: dict, where: Where) -> IrsimTeamMissionSpec:
    """An IR-SIM mission with tasks: the team mission of its tasks on the world's robots and obstacles.

    The file's own keys are checked as an IR-SIM mission's; its ``tasks``, ``supervisor``
    and ``coordination`` as a team mission's, with a team and obstacles read from the
    world (IR-SIM's names; a robot template of the body-velocity point ``controller.offset``
    ahead, the world's velocity range).
    """
    _only_what_applies(data, where)
    own = _world_found(
        where.validated(IrsimMissionSpec, {k: v for k, v in data.items() if k not in TEAM_SECTIONS}), where
    )
    robots, obstacles, step_time = _contents(own, where)
    if not robots:
        raise MissionError(
            where.file, [where.problem(WORLD, "a mission with tasks drives the world's robots: the world has none")]
        )
    _kinds_driven(robots, ("diff",), where, "a mission with tasks drives diff robots (unicycles)")
    _obstacles_as_tasks_see_them(obstacles, where)
    limits = {(r["v_max"], r["omega_max"]) for r in robots}
    if len(limits) > 1:
        why = f"a mission with tasks takes one velocity range for every robot, the world's have {sorted(limits)}"
        raise MissionError(where.file, [where.problem(WORLD, why)])
    mission = where.validated(IrsimTeamMissionSpec, _team_data(data, own, robots, obstacles, step_time))
    refs = cross_references(mission)
    if refs:  # the team and the obstacles are the world's: say so, with their names
        obstacle_names = ", ".join(o["name"] for o in obstacles) or "none"
        theirs = {
            "in world.obstacles": f"among the IR-SIM world's obstacles ({obstacle_names})",
            "in the team": f"among the IR-SIM world's robots ({', '.join(r['name'] for r in robots)})",
        }
        for ours, world in theirs.items():
            refs = [(loc, msg.replace(ours, world)) for loc, msg in refs]
        raise where.error(refs)
    return mission


def _kinds_driven(robots: list[dict], kinds: tuple[str, ...] | None, where: Where, why: str = "") -> None:
    """Every robot of a kinematics in ``kinds`` (the built-in hierarchy's: None), or a problem naming each other one."""
    from ..integrations.irsim import KINDS, unsupported_kind

    kinds = KINDS if kinds is None else kinds

    problems = []
    for r in robots:
        if r["kinematics"] not in kinds:
            problems.append(
                (
                    WORLD,
                    f"{why}: robot {r['name']!r} is {r['kinematics']!r}"
                    if why
                    else unsupported_kind(r["name"], r["kinematics"]),
                )
            )
    if problems:
        raise where.error(problems)


def _obstacles_as_tasks_see_them(obstacles: list[dict], where: Where) -> None:
    """No grid map and no moving obstacle: a mission's tasks read ``world.obstacles`` once (the built-in takes both)."""
    problems = []
    for o in obstacles:
        if o["shape"] == "map":
            problems.append(
                (
                    WORLD,
                    f"obstacle {o['name']!r} is a grid map: a mission with tasks takes circles, "
                    "polygons and lines; the built-in hierarchy (no tasks) takes grid maps",
                )
            )
        elif o["moves"]:
            problems.append(
                (
                    WORLD,
                    f"obstacle {o['name']!r} moves: a mission's obstacle tasks hold still; the "
                    "built-in hierarchy (no tasks) reads moving obstacles every step",
                )
            )
    if problems:
        raise where.error(problems)


def _only_what_applies(data: dict, where: Where) -> None:
    """Both tasks and a supervisor; of the controller's keys only ``offset`` (the others drive the built-in one)."""
    problems = []
    for key in ("tasks", "supervisor"):
        if key not in data:
            other = "a supervisor" if key == "tasks" else "tasks"
            problems.append(Problem(key, None, f"missing key: an IR-SIM mission with {other} needs {key} too"))
    controller = data.get("controller") if isinstance(data.get("controller"), dict) else {}
    for key in controller:  # the controller's own keys that do nothing here (an unknown key: the schema's message)
        if key != "offset" and key in IrsimControllerSpec.model_fields:
            why = "applies to the built-in hierarchy; with tasks only controller.offset does (the control point)"
            problems.append(where.problem(("controller", key), why))
    if problems:
        raise MissionError(where.file, problems)


def _team_data(data: dict, own: IrsimMissionSpec, robots: list[dict], obstacles: list[dict], step_time: float) -> dict:
    """The team mission's data: the world's robots as a team, its obstacles, its step; the file's tasks."""
    ((v_max, omega_max),) = {(r["v_max"], r["omega_max"]) for r in robots}
    return {
        "name": own.name,
        "description": own.description,
        "team": {
            "robot": {
                "model": "unicycle",
                "control_point": {"type": "body_velocity", "offset": own.controller.offset},
                "v_max": v_max,
                "omega_max": omega_max,
                "radius": max(r["radius"] for r in robots),
            },
            "robots": [{"name": r["name"], "pose": r["pose"]} for r in robots],
        },
        "world": {"obstacles": [_world_obstacle(o) for o in obstacles]},
        "lidar_robots": [r["name"] for r in robots if r["lidar"]],
        "simulation": {"dt": step_time, "duration": own.simulation.duration, "seed": own.simulation.seed},
        **{key: data[key] for key in TEAM_SECTIONS if key in data},
        "outputs": data.get("outputs", {}),
        "irsim": own,
    }


def _world_obstacle(o: dict) -> dict:
    """An IR-SIM obstacle as a world.obstacles entry: a circle at its centre, a shape by its vertices."""
    if "vertices" in o:
        return {"name": o["name"], "vertices": o["vertices"], "closed": o["closed"]}
    return {"name": o["name"], "center": o["center"]}


def _contents(mission: IrsimMissionSpec, where: Where) -> tuple[list[dict], list[dict], float]:
    """The world's robots, obstacles and step [s] (:func:`hqp.integrations.irsim.read_world`), read by IR-SIM."""
    try:
        from ..integrations.irsim import import_irsim, read_world

        import_irsim()
    except ModuleNotFoundError:
        why = "an IR-SIM mission needs the 'irsim' extra: pip install 'hqp-control[irsim]'"
        raise MissionError(where.file, [where.problem(("simulation", "engine"), why)]) from None
    _world_file_checked(mission, where)
    sim = mission.simulation  # the run's seed: the same robots where the world draws them at random
    try:
        return read_world(sim.world, sim.seed)
    except Exception as exc:  # IR-SIM's own errors, whatever they are: the world file's problem
        raise where.error([(WORLD, f"IR-SIM could not read {sim.world}: {type(exc).__name__}: {exc}")]) from None
