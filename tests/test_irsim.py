"""hqp.integrations.irsim: hqp drives IR-SIM's robots; IR-SIM's own flags count arrivals and collisions."""

import warnings
from pathlib import Path

import numpy as np
import pytest

import hqp.integrations.irsim as bridge  # imports no IR-SIM itself

irsim = pytest.importorskip("irsim", reason="needs the irsim extra: pip install 'hqp-control[irsim]'")

WORLDS = Path(__file__).resolve().parent.parent / "missions" / "irsim"


@pytest.fixture
def make_env():
    """``irsim.make``, each environment ended after the test.

    IR-SIM removes an environment's logger sinks in ``end()``, or else in a finalizer when
    the environment is collected; a finalizer run inside a later ``irsim.make`` (loguru's
    ``add`` holds its lock) deadlocks.
    """
    made = []

    def make(world) -> object:
        env = irsim.make(str(world), headless=True, display=False)
        made.append(env)
        return env

    yield make
    for env in made:
        env.end(0)


def run(make_env, world: Path, steps: int, **options):
    env = make_env(world)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        controller = bridge.IrsimController.from_env(env, **options)
    least = np.inf
    collided = set()
    controller.path = []  # the robots' centres, step by step (for the tests)
    for _ in range(steps):
        commands = controller.step(env)
        for r in env.robot_list:  # every command within the robot's own range
            low, high = (np.asarray(v).ravel() for v in r.get_vel_range())
            assert np.all(np.array(commands[r.name]) >= low - 1e-7)
            assert np.all(np.array(commands[r.name]) <= high + 1e-7)
        env.step(commands)
        c = np.array([r.state.ravel()[:2] for r in env.robot_list])
        controller.path.append(c)
        if len(c) > 1:
            d = np.linalg.norm(c[:, None] - c[None], axis=2) + np.eye(len(c)) * 1e9
            least = min(least, float(d.min()))
        collided |= {r.name for r in env.robot_list if r.collision}
        if all(r.arrive for r in env.robot_list):
            break
    return env, controller, least, collided, caught


def test_twenty_robots_swap_across_the_circle_without_a_collision(make_env):
    env, _, least, collided, _ = run(make_env, WORLDS / "swap.yaml", 400)
    assert all(r.arrive for r in env.robot_list)  # IR-SIM's own arrival flags
    assert not collided  # IR-SIM's own collision flags
    assert least >= 2 * 0.2  # the bodies never touched (centres, 0.2 m discs)


@pytest.mark.parametrize("method", ["hqp", "nsb"])
@pytest.mark.parametrize("sensing", ["world", "lidar"])
def test_a_robot_gets_round_a_circle_and_a_polygon_to_its_goal(sensing, method, make_env):
    # world: the obstacles as IR-SIM lists them; lidar: known only from the robot's scan
    import shapely  # the distances, apart from hqp's

    env, controller, _, collided, caught = run(make_env, WORLDS / "obstacles.yaml", 300, sensing=sensing, method=method)
    assert env.robot_list[0].arrive
    assert not collided
    assert not caught  # no warning: both shapes are handled exactly
    circle, square = env.obstacle_list
    disc = shapely.Point(circle.state.ravel()[:2]).buffer(circle.radius, quad_segs=256)
    box = shapely.Polygon(np.asarray(square.vertices).T)
    body = env.robot_list[0].radius
    for shape in (disc, box):  # the body keeps the 5 cm margin, to the step's few mm, all the way
        least = min(shapely.distance(shapely.Point(c[0]), shape) for c in controller.path) - body
        assert least >= 0.05 - 0.005


@pytest.mark.parametrize("method", ["hqp", "nsb"])
def test_alone_the_point_ahead_goes_for_its_goal_within_the_robot_s_range(method, make_env):
    """Out of every obstacle's reach: nsb moves the point ahead along gain (target - point), scaled into the
    robot's range; hqp gives the (v, w) of that range whose point velocity is nearest to it (a grid search).
    Straight at the goal (guidance none): the pull itself is under test, not the path."""
    env = make_env(WORLDS / "obstacles.yaml")
    robot = env.robot_list[0]
    controller = bridge.IrsimController.from_env(env, method=method, offset=0.05, goal_gain=1.0, guidance="none")
    x, y, th = 1.0, 5.0, 0.4  # the robot's pose, turned away from the goal, the circle 3 m off
    robot.set_state(np.array([[x], [y], [th]]))
    v, w = controller.step(env)[robot.name]
    h, h_perp = np.array([np.cos(th), np.sin(th)]), np.array([-np.sin(th), np.cos(th)])
    point = np.array([x, y]) + 0.05 * h
    wanted = np.asarray(robot.goal).ravel()[:2] + 0.05 * h - point  # the centre to the goal, heading kept
    velocity = v * h + 0.05 * w * h_perp  # the point ahead's velocity under (v, w)
    assert abs(v) <= 1.0 + 1e-9  # the world's vel_max
    assert abs(w) <= 1.0 + 1e-9
    if method == "nsb":
        scale = np.linalg.norm(velocity) / np.linalg.norm(wanted)
        assert 0.0 < scale <= 1.0
        np.testing.assert_allclose(velocity, scale * wanted, atol=1e-9)
        assert max(abs(v), abs(w)) == pytest.approx(1.0)  # scaled until one bound is reached
    else:
        grid = np.linspace(-1.0, 1.0, 2001)
        V, W = np.meshgrid(grid, grid)
        miss = np.hypot(V * h[0] + 0.05 * W * h_perp[0] - wanted[0], V * h[1] + 0.05 * W * h_perp[1] - wanted[1])
        assert np.linalg.norm(velocity - wanted) <= miss.min() + 1e-6


def test_bad_options_are_named(make_env):
    env = make_env(WORLDS / "swap.yaml")
    with pytest.raises(bridge.InputError, match="offset > 0"):
        bridge.IrsimController.from_env(env, offset=0.0)
    with pytest.raises(bridge.InputError, match="no robot"):
        bridge.IrsimController([])
    with pytest.raises(bridge.InputError, match="needs a robot with a lidar2d"):
        bridge.IrsimController.from_env(env, sensing="lidar")  # the swap's robots have no LiDAR
    with pytest.raises(bridge.InputError, match="sensing must be"):
        bridge.IrsimController.from_env(env, sensing="sonar")


@pytest.mark.parametrize("method", ["hqp", "nsb"])
def test_hqp_run_of_the_swap_mission_ends_with_every_robot_arrived_and_no_collision(tmp_path, method):
    # nsb: the pair rows are re-decided on the solved motion (activation_passes, 8 by default for it)
    import csv
    import json

    from click.testing import CliRunner

    from hqp.cli import main

    mission = WORLDS.parent / "irsim_swap.yaml"
    res = CliRunner().invoke(main, ["run", str(mission), "--out", str(tmp_path), "--quiet", "--coordination", method])
    assert res.exit_code == 0, res.output
    result = json.loads((tmp_path / "summary.json").read_text())["result"]
    assert result["collisions"] == 0
    assert result["arrived"] == 20
    assert result["min_body_gap"] >= 0.05 - 0.005
    timing = json.loads((tmp_path / "summary.json").read_text())["timing"]  # the controller's, beside IR-SIM's
    assert timing["controller_time_per_robot"] == pytest.approx(timing["mean_step_time"] / 20)
    assert 0.0 < timing["mean_world_step_time"] < timing["wall_time"]
    rows = list(csv.DictReader((tmp_path / "trajectory.csv").open()))
    assert len(rows) == 20 * len({r["t"] for r in rows})


@pytest.mark.parametrize("method", ["hqp", "strict", "nsb"])
@pytest.mark.parametrize("sensing", ["world", "lidar"])
def test_the_obstacle_mission_arrives_from_the_world_list_and_from_the_lidar(tmp_path, sensing, method, make_env):
    import json

    from click.testing import CliRunner

    from hqp.cli import main

    mission = WORLDS.parent / "irsim_obstacles.yaml"
    args = ["run", str(mission), "--out", str(tmp_path), "--quiet", "--set", f"controller.sensing={sensing}"]
    args += ["--coordination", method]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    result = json.loads((tmp_path / "summary.json").read_text())["result"]
    assert result["arrived"] == 1
    assert result["collisions"] == 0
    # the body keeps the 5 cm margin from the circle and the square all the way (shapely, from trajectory.csv)
    import csv

    import shapely

    env = make_env(WORLDS / "obstacles.yaml")
    circle, square = env.obstacle_list
    disc = shapely.Point(circle.state.ravel()[:2]).buffer(circle.radius, quad_segs=256)
    box = shapely.Polygon(np.asarray(square.vertices).T)
    centres = shapely.points(
        [(float(r["x"]), float(r["y"])) for r in csv.DictReader((tmp_path / "trajectory.csv").open())]
    )
    for shape in (disc, box):
        assert shapely.distance(centres, shape).min() - env.robot_list[0].radius >= 0.05 - 0.005


def test_bad_irsim_missions_exit_2_with_the_key_named(tmp_path):
    from click.testing import CliRunner

    from hqp.cli import main

    text = (WORLDS.parent / "irsim_swap.yaml").read_text()
    bad = tmp_path / "swap.yaml"
    bad.write_text(text.replace("world: irsim/swap.yaml", "world: irsim/nowhere.yaml"))
    res = CliRunner().invoke(main, ["run", str(bad), "--quiet"])
    assert res.exit_code == 2
    assert f"{bad}:" in res.output
    assert "simulation.world: no IR-SIM world file at" in res.output
    res = CliRunner().invoke(main, ["run", str(WORLDS.parent / "irsim_swap.yaml"), "--coordination", "weighted"])
    assert res.exit_code == 2
    assert "takes method hqp, nsb or strict" in res.output


def test_a_mission_s_own_tasks_drive_the_world_s_robots(tmp_path, make_env):
    """missions/irsim_platoon.yaml: a square past a rock, barycenter to its goal, on IR-SIM's four robots.

    The distances are recomputed from the trajectory (the points 5 cm ahead of the centres) and
    the arrivals and collisions are IR-SIM's flags.
    """
    import csv
    import json

    from click.testing import CliRunner

    from hqp.cli import main

    mission = WORLDS.parent / "irsim_platoon.yaml"
    res = CliRunner().invoke(main, ["run", str(mission), "--out", str(tmp_path), "--quiet"])
    assert res.exit_code == 0, res.output
    result = json.loads((tmp_path / "summary.json").read_text())["result"]
    assert result["collisions"] == 0
    assert result["arrived"] == 4  # IR-SIM's goals are the square's places at the end
    rows = list(csv.DictReader((tmp_path / "trajectory.csv").open()))
    steps = len(rows) // 4
    pose = np.array([[float(r["x"]), float(r["y"]), float(r["theta"])] for r in rows]).reshape(steps, 4, 3)
    point = pose[..., :2] + 0.05 * np.stack((np.cos(pose[..., 2]), np.sin(pose[..., 2])), axis=-1)
    env = make_env(WORLDS / "platoon.yaml")
    rock = env.obstacle_list[0]
    assert np.linalg.norm(point - rock.state.ravel()[:2], axis=2).min() >= 0.80 - 0.01  # the rock's safe distance
    gaps = np.linalg.norm(point[:, :, None] - point[:, None], axis=3) + 9 * np.eye(4)
    assert gaps.min() >= 0.55 - 0.01  # every pair's
    np.testing.assert_allclose(point[-1].mean(axis=0), [8.0, 5.0], atol=0.05)  # the barycenter at its goal
    square = point[-1] - point[-1].mean(axis=0)
    np.testing.assert_allclose(square, [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]], atol=0.01)


def test_bad_irsim_missions_with_tasks_are_named(tmp_path):
    from hqp.mission.loader import MissionError, parse_mission

    text = (WORLDS.parent / "irsim_platoon.yaml").read_text()
    file = str(WORLDS.parent / "irsim_platoon.yaml")  # the world is found relative to it

    def problems(changed: str) -> str:
        with pytest.raises(MissionError) as err:
            parse_mission(changed, file)
        return str(err.value)

    msg = problems(text.replace("obstacle: obstacle_4", "obstacle: rock"))
    assert "tasks.rock.obstacle: no obstacle named 'rock' among the IR-SIM world's obstacles (obstacle_4)" in msg
    msg = problems(text.replace("  barycenter: {type: barycenter,", "  barycenter: {robots: [r1], type: barycenter,"))
    assert "no robot named 'r1' among the IR-SIM world's robots (robot_0, robot_1, robot_2, robot_3)" in msg
    msg = problems(text.replace("  offset: 0.05", "  offset: 0.05\n  gain: 3.0"))
    assert "controller.gain: applies to the built-in hierarchy; with tasks only controller.offset does" in msg
    msg = problems(text.replace("world: irsim/platoon.yaml", "world: irsim/obstacles.yaml"))  # one robot
    assert "tasks.square.robots: a formation needs 2 robots or more, found 1" in msg
    cut = text.index("supervisor:")
    assert "supervisor: missing key" in problems(text[:cut] + text[text.index("outputs:") :])
    msg = problems(text.replace("method: hqp", "method: nsb"))
    assert "it needs coordination.method hqp or weighted, found nsb" in msg


def test_a_mission_task_keeps_the_team_off_a_polygon_of_the_world(tmp_path):
    """The platoon with a diamond rock: the task names the IR-SIM polygon; its distance is from the edges."""
    import json

    import shapely
    import yaml
    from click.testing import CliRunner

    from hqp.cli import main

    world = yaml.safe_load((WORLDS / "platoon.yaml").read_text())
    square = [[3.9, 6.0], [4.5, 5.4], [5.1, 6.0], [4.5, 6.6]]  # a diamond: its lower left face in the way
    world["obstacle"] = [{"shape": {"name": "polygon", "vertices": square}, "state": [0, 0, 0]}]
    (tmp_path / "world.yaml").write_text(yaml.safe_dump(world))
    mission = yaml.safe_load((WORLDS.parent / "irsim_platoon.yaml").read_text())
    mission["simulation"]["world"] = str(tmp_path / "world.yaml")
    mission["tasks"]["rock"].update(safe_distance=0.30, detection_distance=0.90)  # body + offset + margin
    (tmp_path / "mission.yaml").write_text(yaml.safe_dump(mission))
    res = CliRunner().invoke(main, ["run", str(tmp_path / "mission.yaml"), "--out", str(tmp_path), "--quiet"])
    assert res.exit_code == 0, res.output
    summary = json.loads((tmp_path / "summary.json").read_text())["result"]
    assert summary["collisions"] == 0
    assert summary["arrived"] == 4
    import csv

    rows = list(csv.DictReader((tmp_path / "trajectory.csv").open()))
    points = [
        (float(r["x"]) + 0.05 * np.cos(float(r["theta"])), float(r["y"]) + 0.05 * np.sin(float(r["theta"])))
        for r in rows
    ]
    least = shapely.distance(shapely.points(points), shapely.Polygon(square)).min()
    assert least >= 0.30 - 0.01  # the task's safe distance from the square's edges, by shapely
    assert summary["min_clearance"]["obstacle_4"] == pytest.approx(least, abs=1e-9)  # hqp's own measure agrees


def solo_run(tmp_path, mission: str, *sets: str) -> tuple[dict, np.ndarray]:
    """``hqp run`` of a one-robot IR-SIM mission: its result, and the controlled point (5 cm ahead) per step."""
    import csv
    import json

    from click.testing import CliRunner

    from hqp.cli import main

    args = ["run", str(WORLDS.parent / mission), "--out", str(tmp_path), "--quiet"]
    res = CliRunner().invoke(main, args + [a for s in sets for a in ("--set", s)])
    assert res.exit_code == 0, res.output
    result = json.loads((tmp_path / "summary.json").read_text())["result"]
    rows = list(csv.DictReader((tmp_path / "trajectory.csv").open()))
    pose = np.array([[float(r["x"]), float(r["y"]), float(r["theta"])] for r in rows])
    return result, pose[:, :2] + 0.05 * np.column_stack((np.cos(pose[:, 2]), np.sin(pose[:, 2])))


def test_one_robot_of_the_world_runs_the_mission_s_own_tasks_past_a_circle_and_a_square(tmp_path, make_env):
    """missions/irsim_solo.yaml: the world's circle by its centre, its square (a polygon) by its edges."""
    import shapely

    result, ahead = solo_run(tmp_path, "irsim_solo.yaml")
    assert result["arrived"] == 1
    assert result["collisions"] == 0
    circle, square = make_env(WORLDS / "obstacles.yaml").obstacle_list
    point = shapely.points(ahead)
    to_circle = shapely.distance(point, shapely.Point(circle.state.ravel()[:2])).min()
    to_square = shapely.distance(point, shapely.Polygon(np.asarray(square.vertices).T)).min()
    assert to_circle >= 0.80 - 0.01  # from the centre
    assert to_square >= 0.30 - 0.01  # from the edges
    np.testing.assert_allclose(ahead[-1], [9.05, 5.0], atol=0.01)  # move_to_goal's target


@pytest.mark.parametrize(("kind", "method"), [("lidar_clearance", "hqp"), ("lidar_avoidance", "nsb")])
def test_a_mission_task_keeps_the_robot_off_what_its_lidar_returns(tmp_path, kind, method, make_env):
    """missions/irsim_solo_lidar.yaml: no obstacle list, only the scan; 0.30 m from the shapes' surfaces."""
    import shapely

    sets = (f"tasks.sensed.type={kind}", f"coordination.method={method}")
    result, ahead = solo_run(tmp_path, "irsim_solo_lidar.yaml", *sets)
    assert result["arrived"] == 1
    assert result["collisions"] == 0
    circle, square = make_env(WORLDS / "obstacles.yaml").obstacle_list
    disc = shapely.Point(circle.state.ravel()[:2]).buffer(circle.radius, quad_segs=256)
    box = shapely.Polygon(np.asarray(square.vertices).T)
    for shape in (disc, box):  # the returns lie on the surfaces: the task's distance is from them
        assert shapely.distance(shapely.points(ahead), shape).min() >= 0.30 - 0.01


def test_lidar_tasks_need_an_irsim_world_whose_robots_carry_one():
    from hqp.mission import load_mission
    from hqp.mission.loader import MissionError

    lidar = "{type: lidar_clearance, safe_distance: 0.1, within: 0.3, gain: 2.0}"
    with pytest.raises(MissionError, match=r"a LiDAR task needs an IR-SIM world \(simulation.engine: irsim\)"):
        load_mission(WORLDS.parent / "flock.yaml", [f"tasks.neighbours={lidar}"])
    with pytest.raises(
        MissionError, match="no lidar2d sensor in the IR-SIM world on robot_0, robot_1, robot_2, robot_3"
    ):
        load_mission(WORLDS.parent / "irsim_platoon.yaml", [f"tasks.neighbours={lidar}"])
