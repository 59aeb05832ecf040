"""Team missions from YAML: the reference formation mission's numbers, the team simulator, outputs, bad input.

The mission's results are recomputed here from the trace's control points (the
barycenter, the square's RMS error, the distances), not read from the summary.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from hqp.cli import main
from hqp.mission import load_mission
from hqp.mission.loader import MissionError, parse_mission, warnings_of
from hqp.sim import Simulation, simulation_for
from hqp.sim.summary import summarize
from hqp.tasks import pattern

MISSIONS = Path(__file__).resolve().parent.parent / "missions"
FORMATION = MISSIONS / "formation.yaml"
SQUARE = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])


def closest_pair(p: np.ndarray) -> float:
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    return float(d[np.triu_indices(len(p), 1)].min())


@pytest.fixture(scope="module")
def formation_runs():
    spec = load_mission(FORMATION)
    return spec, {m: simulation_for(spec, coordination=m).run() for m in ("nsb", "motor_schema", "layered")}


def test_formation_mission_meets_its_numbers_under_nsb(formation_runs):
    _, runs = formation_runs
    points = np.array(runs["nsb"].point)  # (steps, 4, 2)
    final = points[-1]
    barycenter = final.mean(axis=0)
    assert np.hypot(*(barycenter - [1.20, 0.0])) <= 0.02
    rms = np.sqrt(np.mean(np.sum((final - barycenter - SQUARE) ** 2, axis=1)))
    assert rms <= 0.01
    to_obstacle = np.linalg.norm(points - [0.60, 0.03], axis=2).min()
    assert to_obstacle >= 0.08 - 0.003  # a few mm of the wheels' quantisation aside
    assert min(closest_pair(p) for p in points) >= 0.06 - 0.003
    # the square did give way near the obstacle: the top robots went round it, then came back
    errors = np.sqrt(np.mean(np.sum((points - points.mean(axis=1, keepdims=True) - SQUARE) ** 2, axis=2), axis=1))
    assert errors.max() > 10 * errors[-1]
    assert errors.max() > 1e-3


def test_the_schemes_differ_as_docs_say(formation_runs):
    spec, runs = formation_runs
    summary = {m: summarize(spec, tr, m, None, 0)["result"] for m, tr in runs.items()}
    # motor schema blends the obstacle's push with the others': it gets there but enters the safe distance
    assert summary["motor_schema"]["goal_reached"]
    assert summary["motor_schema"]["min_clearance"]["obstacle"] < 0.08 - 0.003
    # layered hands the team to one behaviour at a time: at the obstacle the square (never
    # fulfilled there) and the obstacle take turns and the barycenter never moves again
    assert not summary["layered"]["goal_reached"]
    bary = np.array(runs["layered"].point).mean(axis=1)
    half = len(bary) // 2
    assert np.ptp(bary[half:, 0]) < 0.005
    assert summary["nsb"]["goal_reached"]


NOISY = ["simulation.sensors.position_noise=0.001", "simulation.sensors.heading_noise=0.01"]


@pytest.mark.parametrize("center", [[0.60, -0.03], [0.55, 0.10], [0.70, -0.12], [0.60, 0.0], [0.50, -0.10]])
def test_the_team_gets_round_the_obstacle_wherever_it_is(center):
    # strict (augmented null spaces) and 1 mm of vision noise, which breaks the tie of an obstacle
    # dead ahead of a robot; the head-on places are those of the next test
    spec = load_mission(FORMATION, [f"world.obstacles.0.center=[{center[0]}, {center[1]}]", *NOISY])
    points = np.array(simulation_for(spec, coordination="strict").run().point)
    assert np.linalg.norm(points - center, axis=2).min() >= 0.08 - 0.003
    assert min(closest_pair(p) for p in points) >= 0.06 - 0.003
    assert np.hypot(*(points[-1].mean(axis=0) - [1.2, 0.0])) <= 0.02


@pytest.mark.parametrize("center", [[0.55, 0.10], [0.50, -0.10]])
def test_an_obstacle_dead_ahead_of_a_robot_lets_nsb_bring_two_robots_together_where_strict_holds(center):
    # no noise: the obstacle is exactly in a robot's way. The paper's Eq. (6) projects each level
    # on the null space of the one above only, so the robot behind pushes on into the one the
    # obstacle holds: the pair row, below the obstacle's, loses. strict holds it (and stops there:
    # exactly head-on nothing turns the team, which the noise of the test above does)
    spec = load_mission(FORMATION, [f"world.obstacles.0.center=[{center[0]}, {center[1]}]"])
    closest = {
        m: min(closest_pair(p) for p in np.array(simulation_for(spec, coordination=m).run().point))
        for m in ("nsb", "strict")
    }
    assert closest["nsb"] < 0.06 - 0.01
    assert closest["strict"] >= 0.06 - 0.003


def test_patterns_have_the_geometry_they_promise():
    for n in (3, 4, 6, 9):
        p = pattern("polygon", n, 0.2, (1.0, -1.0))
        sides = np.linalg.norm(p - np.roll(p, -1, axis=0), axis=1)
        assert np.allclose(sides, 0.2)
        assert np.allclose(p.mean(axis=0), (1.0, -1.0))
        assert np.isclose(p[:, 1].min(), p[:2, 1].max())  # a side at the bottom: the first two points
    line = pattern("line", 5, 0.1)
    assert np.allclose(line[:, 0], 0.0)
    assert np.allclose(np.diff(line[:, 1]), 0.1)
    grid = pattern("grid", 7, 0.1)
    assert np.allclose(grid.mean(axis=0), 0.0)
    assert np.isclose(closest_pair(grid), 0.1)
    assert len({tuple(q) for q in grid.round(9)}) == 7
    assert np.allclose(pattern("polygon", 4, 0.2), SQUARE)


def _team_yaml(**changes) -> dict:
    data = yaml.safe_load(FORMATION.read_text())
    for key, value in changes.items():
        node = data
        *head, last = key.split(".")
        for part in head:
            node = node[int(part)] if part.isdigit() else node[part]
        node[last] = value
    return data


def _problems(data: dict) -> str:
    with pytest.raises(MissionError) as err:
        parse_mission(yaml.safe_dump(data), "team.yaml")
    return str(err.value)


def test_bad_team_input_is_named():
    listed = [
        {"name": "a", "pose": [0, 0, 0]},
        {"name": "b", "pose": [0.3, 0, 0]},
        {"name": "a", "pose": [0.6, 0, 0]},
        {"name": "d", "pose": [0.9, 0, 0]},
    ]
    data = _team_yaml()
    data["team"].pop("pattern")
    data["team"]["robots"] = listed
    msg = _problems(data)
    assert "team.yaml:" in msg
    assert "team.robots[2].name: duplicate robot name 'a', first at robots[0]" in msg

    data = _team_yaml(**{"tasks.square.offsets": [[0, 0], [0.1, 0], [0, 0.1]]})
    assert "tasks.square.offsets: expected 4 offsets, one per robot of the team, found 3" in _problems(data)

    data = _team_yaml(**{"tasks.square.robots": ["r1", "r2", "r9"]})
    msg = _problems(data)
    assert "tasks.square.robots[2]: no robot named 'r9' in the team" in msg
    assert "tasks.square.offsets: expected 3 offsets" in msg

    data = _team_yaml()
    data["robot"] = {"pose": [0, 0, 0], "v_max": 0.05, "omega_max": 2.0}
    assert "(top level): expected exactly one of robot (one robot) and team (several)" in _problems(data)

    data = _team_yaml()
    data["team"]["robots"] = listed
    assert "team: expected exactly one of robots (a list) and pattern" in _problems(data)

    single = yaml.safe_load((MISSIONS / "move_to_goal.yaml").read_text())
    single["tasks"]["square"] = {"type": "formation", "offsets": [[0, 0], [1, 0]], "gain": 1.0}
    single["tasks"]["move_to_goal"]["robots"] = ["r1"]
    msg = _problems(single)
    assert "tasks.square.type: a formation task is a team task: it needs team, not robot" in msg
    assert "tasks.move_to_goal.robots: robots applies to team missions" in msg


def test_robots_starting_too_close_are_a_warning_and_the_run_pushes_them_apart():
    data = _team_yaml(**{"team.pattern.spacing": 0.04})  # 4 cm apart, inside the 6 cm they keep
    spec = parse_mission(yaml.safe_dump(data), "team.yaml")
    warned = warnings_of(spec)
    assert any("robots 'r1' and 'r2' start 4.0 cm apart, inside the 6 cm" in w for w in warned)
    spec = load_mission(FORMATION, ["team.pattern.spacing=0.04", "simulation.duration=3.0"])
    points = np.array(simulation_for(spec).run().point)
    assert closest_pair(points[0]) < 0.045
    assert closest_pair(points[-1]) > 0.055


def test_cli_writes_a_row_per_robot_per_step(tmp_path):
    short = tmp_path / "formation.yaml"
    data = _team_yaml(**{"simulation.duration": 2.0})
    short.write_text(yaml.safe_dump(data))
    res = CliRunner().invoke(main, ["run", str(short), "--out", str(tmp_path / "out"), "--quiet", "--animation"])
    assert res.exit_code == 0, res.output
    with (tmp_path / "out" / "trajectory.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["t", "robot", "x", "y", "theta", "v", "omega", "state", "active"]
    assert len(rows) == 41 * 4
    assert [r["robot"] for r in rows[:5]] == ["r1", "r2", "r3", "r4", "r1"]
    start = np.array([[float(r["x"]), float(r["y"])] for r in rows[:4]])
    assert np.allclose(start, SQUARE)  # the pattern: a 0.20 m square about (0, 0)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["result"]["robots"] == 4
    assert "formation_error" in summary["result"]
    for name in ("figure.png", "animation.gif"):
        assert (tmp_path / "out" / name).stat().st_size > 1000


def test_a_seed_replays_a_noisy_team_byte_for_byte_and_robots_draw_their_own_errors():
    sets = [
        "simulation.duration=3.0",
        "simulation.sensors.position_noise=0.002",
        "simulation.sensors.period=0.1",
        "simulation.link.late_fraction=0.3",
        "simulation.link.late_delay=0.04",
        "team.robot.quantized=false",  # errors below the wheels' speed unit would round away
    ]
    spec = load_mission(FORMATION, sets)
    a, b = (np.array(Simulation(spec, seed=3).run().pose) for _ in range(2))
    assert np.array_equal(a, b)
    c = np.array(Simulation(spec, seed=4).run().pose)
    assert not np.array_equal(a, c)
    # without noise all four robots move alike at first (the same command); with it they do not
    exact = np.array(Simulation(load_mission(FORMATION, [*sets[:1], sets[-1]])).run().pose)
    assert np.ptp(exact[-1, :, 2]) < 1e-9 < np.ptp(a[-1, :, 2])


def test_escort_switches_formation_and_surrounds_the_moving_target():
    spec = load_mission(MISSIONS / "escort.yaml")
    trace = simulation_for(spec).run()
    assert trace.state[0] == "catch_up"
    assert trace.state[-1] == "surround"
    t = trace.t[-1]
    target = np.array([0.20, 0.0]) + t * np.array([0.01, 0.0])
    final = np.array(trace.point[-1])
    assert np.hypot(*(final.mean(axis=0) - target)) < 0.01
    hexagon = pattern("polygon", 6, 0.15)
    assert np.sqrt(np.mean(np.sum((final - final.mean(axis=0) - hexagon) ** 2, axis=1))) < 0.005
    assert np.allclose(np.linalg.norm(final - target, axis=1), 0.15, atol=0.01)  # on the ring round it


@pytest.mark.slow
def test_flock_crosses_without_a_failed_step_and_keeps_its_distances():
    spec = load_mission(MISSIONS / "flock.yaml")
    trace = simulation_for(spec).run()
    assert not trace.failures
    points = np.array(trace.point)
    for o in spec.world.obstacles:
        assert np.linalg.norm(points - o.center, axis=2).min() >= 0.10 - 1e-3
    # a set-based row bounds the rate of the distance; held over 50 ms steps on arcs, it keeps it to a mm
    assert min(closest_pair(p) for p in points) >= 0.07 - 1e-3
    assert np.hypot(*(points[-1].mean(axis=0) - [3.0, 0.0])) <= 0.02


def test_a_hundred_robots_run_end_to_end_and_report_their_step_time(tmp_path):
    res = CliRunner().invoke(
        main,
        [
            "run",
            str(MISSIONS / "flock.yaml"),
            "--out",
            str(tmp_path),
            "--quiet",
            "--set",
            "team.pattern.size=100",
            "--set",
            "simulation.duration=1.0",
        ],
    )
    assert res.exit_code == 0, res.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["result"]["robots"] == 100
    assert summary["steps"] == 21
    assert summary["timing"]["mean_step_time"] > 0
    assert "us/step" in res.output
    assert summary["result"]["min_robot_distance"] >= 0.07 - 1e-3


def test_activation_passes_go_from_the_file_to_every_state_s_controller():
    spec = load_mission(FORMATION, ["coordination.activation_passes=3"])
    sim = simulation_for(spec, coordination="nsb")
    assert {c.activation_passes for c in sim.coordinator.controllers.values()} == {3}
    msg = _problems(_team_yaml(**{"coordination.activation_passes": 0}))
    assert "coordination.activation_passes" in msg


def test_a_step_whose_activation_did_not_settle_reaches_the_run_s_record():
    """The line of four robots of tests/test_team_tasks.py: two passes leave a pair out, three settle it."""
    from hqp.sim.coordination import Coordinator
    from hqp.tasks import EachRobot, MoveToGoal, RobotAvoidance, TeamState

    p = np.array([[0.0, 0.0], [0.07, 0.0], [0.12, 0.0], [0.17, 0.0]])
    for passes, unsettled in ((2, True), (3, False)):
        stack = [
            [RobotAvoidance(safe_distance=0.06, detection_distance=0.10)],
            [EachRobot(task=MoveToGoal(goal=(0.5, 0.0)), robots=[0])],
        ]
        coordinator = Coordinator({"go": stack}, "nsb", None, {}, "motor_schema", activation_passes=passes)
        assert coordinator.decide("go", TeamState.holonomic(p)).unsettled is unsettled


@pytest.mark.parametrize("overrides", [[], ["simulation.link.delay=0.02", "simulation.link.late_fraction=0.3"]])
def test_a_team_of_plain_unicycles_is_stepped_at_once_as_robot_by_robot(overrides):
    """The kinematic world steps a team of one plain unicycle model at once (robots.unicycle.arc_steps): the same
    poses and rows as each robot's own model and control point, over random commands beyond the limits (to 1e-12:
    bit for bit where numpy's sine and cosine are the C library's, as on the machine this was written on)."""
    from hqp.worlds import world_for

    mission = load_mission(MISSIONS / "flock.yaml", ["simulation.duration=1.0", *overrides])
    at_once, one_by_one = world_for(mission, 7), world_for(mission, 7)
    assert at_once._fleet is not None
    one_by_one._fleet, one_by_one._shared_point = None, None  # each robot's model and control point
    rng = np.random.default_rng(11)
    for k in range(20):
        t = k * mission.simulation.dt
        commands = list(rng.uniform(-4.0, 4.0, (len(at_once.names), 2)))  # past v_max and omega_max
        commands[0] = np.zeros(2)  # omega = 0: the straight line's series
        for w in (at_once, one_by_one):
            w.send(t, commands, last=False)
        a, b = at_once.row(t), one_by_one.row(t)
        np.testing.assert_allclose(a.pose, b.pose, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.point, b.point, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(a.command, b.command)  # clipped, no transcendental
        for w in (at_once, one_by_one):
            w.advance(t)
    assert np.abs(at_once.poses - one_by_one.poses).max() <= 1e-12
