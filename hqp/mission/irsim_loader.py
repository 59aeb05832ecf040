"""An IR-SIM mission file (``simulation.engine: irsim``): its world found and read, or its tasks made a team mission.

The world's path is relative to the mission file and must exist. A file with ``tasks``
and a ``supervisor`` becomes an :class:`~hqp.mission.irsim_schema.IrsimTeamMissionSpec`:
the team and obstacles are read from the world (by IR-SIM, :func:`hqp.integrations.irsim.read_world`),
so that a task naming a robot or an obstacle the world lacks is named.
"""

from __future__ import annotations

from pathlib import Path

from .checks import cross_references
from .irsim_schema import IrsimControllerSpec, IrsimMissionSpec, IrsimTeamMissionSpec
from .problems import MissionError, Problem, Where

#: the team-mission sections an IR-SIM mission with tasks takes from the file as they are
TEAM_SECTIONS = ("tasks", "supervisor", "coordination")
WORLD = ("simulation", "world")


def irsim_mission(data: dict, where: Where) -> IrsimMissionSpec | IrsimTeamMissionSpec:
    """The IR-SIM mission of the file's ``data``: the built-in hierarchy's, or (with tasks) a team mission."""
    if "tasks" in data or "supervisor" in data:
        return _with_tasks(data, where)
    return _world_found(where.validated(IrsimMissionSpec, data), where)


def _world_found(mission: IrsimMissionSpec, where: Where) -> IrsimMissionSpec:
    """The mission with its world's path made absolute (relative to the mission file); the file must exist."""
    world = Path(mission.simulation.world)
    if not world.is_absolute():
        world = (Path(where.file).parent if where.file not in ("<mission>", "--set") else Path.cwd()) / world
    if not world.is_file():
        raise MissionError(where.file, [where.problem(WORLD, f"no IR-SIM world file at {world}")])
    return mission.model_copy(update={"simulation": mission.simulation.model_copy(update={"world": str(world)})})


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
    sim = mission.simulation  # the run's seed: the same robots where the world draws them at random
    return read_world(sim.world, sim.seed)
