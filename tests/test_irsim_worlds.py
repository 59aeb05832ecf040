"""Worlds a user brings: obstacles where IR-SIM places them, moving ones read every step, grid maps, robot kinds."""

import math
import textwrap
import warnings

import numpy as np
import pytest
from click.testing import CliRunner

import hqp.integrations.irsim as bridge
from hqp.cli import main

irsim = pytest.importorskip("irsim", reason="needs the irsim extra: pip install 'hqp-control[irsim]'")

ROBOT = """
  - kinematics: {{name: {kind}}}
    shape: {{name: circle, radius: 0.2}}
    state: [1, 5, 0]
    goal: [9, 5, 0]
    vel_max: [1, 1]
"""


def world(tmp_path, obstacles: str, robots: str | None = None, extra: str = "", name: str = "w.yaml"):
    text = "world: {height: 10, width: 10, step_time: 0.1, collision_mode: stop" + extra + "}\n"
    text += "robot:" + (robots if robots is not None else ROBOT.format(kind="diff"))
    if obstacles:
        text += "obstacle:\n" + textwrap.indent(textwrap.dedent(obstacles).strip("\n"), "  ") + "\n"
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture
def drive():
    """Run IR-SIM with hqp's controller until every robot arrives; each environment ended after the test."""
    made = []

    def run(path, steps=400, **options):
        env = irsim.make(str(path), headless=True, display=False, log_level="ERROR")
        made.append(env)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            controller = bridge.IrsimController.from_env(env, **options)
        path_xy, collided = [], False
        for _ in range(steps):
            env.step(controller.step(env))
            path_xy.append(np.array([r.state.ravel()[:3] for r in env.robot_list]))
            collided |= any(r.collision for r in env.robot_list)
            if all(r.arrive for r in env.robot_list):
                break
        arrived = all(r.arrive for r in env.robot_list)
        return env, controller, np.array(path_xy), arrived, collided

    yield run
    for env in made:
        env.end(0)


def test_a_circle_with_a_shape_offset_is_kept_clear_where_irsim_draws_it(tmp_path, drive):
    # state (5, 4) with center (0, 1): IR-SIM draws, and collides, the circle about (5, 5), on the robot's line
    path = world(tmp_path, "- shape: {name: circle, radius: 0.6, center: [0, 1.0]}\n  state: [5, 4, 0]")
    _env, controller, xy, arrived, collided = drive(path)
    assert arrived
    assert not collided
    (seen,) = controller.obstacles.seen
    assert np.allclose(seen.geometry.center, [5.0, 5.0], atol=1e-9)
    centre_gap = np.hypot(xy[:, 0, 0] - 5.0, xy[:, 0, 1] - 5.0).min()
    assert centre_gap >= 0.6 + 0.2 + 0.05 - 0.02  # the bodies about the margin apart, never touching


def test_an_unobstructed_obstacle_is_not_in_the_way(tmp_path, drive):
    wall = "- shape: {name: rectangle, length: 0.2, width: 9.8}\n  state: [5, 5, 0]\n  unobstructed: true"
    _env, controller, xy, arrived, collided = drive(world(tmp_path, wall))
    assert arrived
    assert not collided
    assert controller.obstacles.seen == []
    assert np.abs(xy[:, 0, 1] - 5.0).max() < 0.05  # straight through the dashed line: no detour


def test_a_moving_obstacle_is_read_every_step_and_kept_clear_of(tmp_path, drive):
    # it crosses the robot's line at (5, 5) about when the robot gets there
    crossing = """
    - shape: {name: circle, radius: 0.4}
      state: [5, 7, 0]
      kinematics: {name: omni}
      behavior: {name: dash}
      goal: [5, 1, 0]
      vel_max: [0.5, 0.5]
    """
    env, controller, _xy, arrived, collided = drive(world(tmp_path, crossing))
    assert arrived
    assert not collided
    obstacle = env.obstacle_list[0]
    (seen,) = controller.obstacles.seen
    assert seen.moves
    # the controller's circle is where IR-SIM's obstacle was when the last command was made
    assert np.hypot(*(seen.geometry.center - obstacle.centroid.ravel()[:2])) <= 0.5 * 0.1 + 1e-9


def test_the_moving_obstacle_s_velocity_is_fed_forward_as_irsim_reports_it(tmp_path):
    crossing = (
        "- shape: {name: circle, radius: 0.4}\n  state: [5, 7, 0]\n  kinematics: {name: omni}\n"
        "  behavior: {name: dash}\n  goal: [5, 1, 0]\n  vel_max: [0.5, 0.5]"
    )
    env = irsim.make(str(world(tmp_path, crossing)), headless=True, display=False, log_level="ERROR")
    try:
        controller = bridge.IrsimController.from_env(env)
        for _ in range(5):
            env.step(controller.step(env))
        controller.step(env)
        (seen,) = controller.obstacles.seen
        assert np.allclose(seen.geometry.velocity, env.obstacle_list[0].velocity_xy.ravel()[:2])
        assert seen.geometry.velocity[1] == pytest.approx(-0.5)  # dash at its speed, straight down
    finally:
        env.end(0)


@pytest.mark.parametrize("method", ["hqp", "nsb"])
def test_a_robot_gets_out_of_a_pocket_that_stalls_a_straight_pull(tmp_path, drive, method):
    """A U open away from the goal between robot and goal: the guidance leaves by its mouth."""
    pocket = """
    - shape: {name: linestring, vertices: [[4, 3], [6, 3], [6, 7], [4, 7]]}
      state: [0, 0, 0]
    """
    robots = ROBOT.format(kind="diff").replace("state: [1, 5, 0]", "state: [5, 5, 0]")
    path = world(tmp_path, pocket, robots)
    _env, _controller, _xy, arrived, collided = drive(path, steps=500, method=method)
    assert arrived
    assert not collided
    _env2, _, _xy2, arrived2, _ = drive(path, steps=500, method=method, guidance="none")
    assert not arrived2  # the straight pull stalls against the pocket's far wall (why the guidance is there)


def test_a_grid_map_is_kept_clear_of_and_crossed(tmp_path, drive):
    """IR-SIM's own Perlin example (usage/10grid_map/grid_map_perlin.yaml): its map, its robot, its goal."""
    text = """
world: {height: 20, width: 20, step_time: 0.1, collision_mode: stop,
        obstacle_map: {name: perlin, resolution: 0.1, complexity: 0.12, fill: 0.32, fractal: 1, attenuation: 0.5,
                       seed: 48}}
robot:
  - kinematics: {name: diff}
    shape: {name: circle, radius: 0.1}
    state: [5.3, 5.5, 0]
    goal: [15.5, 17.9, 0]
    vel_max: [1, 1]
"""
    path = tmp_path / "perlin.yaml"
    path.write_text(text)
    env, controller, xy, arrived, collided = drive(path, steps=800)
    assert controller.obstacles.map_points.shape[0] > 100
    assert arrived
    assert not collided
    # the centre stayed clear of every occupied cell by the robot's radius (cells of 0.1 m: half a cell's slack)
    occupied = np.argwhere(np.asarray(env.get_map().grid) > 50)
    cells = (occupied + 0.5) * 0.1
    gap = min(float(np.min(np.hypot(*(cells - p[0, :2]).T))) for p in xy)
    assert gap >= 0.1 - 0.05


def test_an_omni_robot_is_driven_sideways_without_turning(tmp_path, drive):
    robots = ROBOT.format(kind="omni")
    path = world(tmp_path, "- shape: {name: circle, radius: 0.5}\n  state: [5, 5.1, 0]", robots)
    _env, _controller, xy, arrived, collided = drive(path)
    assert arrived
    assert not collided
    assert np.abs(xy[:, 0, 2]).max() == 0.0  # an omni robot's heading never changes
    assert np.abs(xy[:, 0, 1] - 5.0).max() > 0.5  # round the circle by the lateral speed


def test_an_omni_angular_robot_gets_three_commands_the_third_zero(tmp_path):
    env = irsim.make(str(world(tmp_path, "", ROBOT.format(kind="omni_angular"))), headless=True, log_level="ERROR")
    try:
        command = bridge.IrsimController.from_env(env).step(env)["robot_0"]
        assert len(command) == 3
        assert command[2] == 0.0
        assert command[0] > 0.5
    finally:
        env.end(0)


def test_a_robot_irsim_stopped_is_held_still_in_the_hierarchy(tmp_path):
    two = ROBOT.format(kind="diff") + ROBOT.format(kind="diff").replace("[1, 5, 0]", "[3, 5, 0]")
    env = irsim.make(str(world(tmp_path, "", two)), headless=True, log_level="ERROR")
    try:
        controller = bridge.IrsimController.from_env(env)
        env.robot_list[1].stop_flag = True  # as IR-SIM's collision_mode 'stop' sets it
        commands = controller.step(env)
        assert commands[env.robot_list[1].name] == [0.0, 0.0]
        assert commands[env.robot_list[0].name][0] > 0  # the other still goes (toward the one held still)
    finally:
        env.end(0)


def test_an_ackermann_robot_is_refused_at_load_by_validate_and_run(tmp_path):
    acker = """
  - kinematics: {name: acker}
    shape: {name: rectangle, length: 4.6, width: 1.6, wheelbase: 3}
    state: [1, 5, 0, 0]
    goal: [9, 5, 0]
"""
    world(tmp_path, "", acker)
    mission = tmp_path / "m.yaml"
    mission.write_text("name: car\nsimulation: {engine: irsim, world: w.yaml, duration: 5}\n")
    for command in (["validate", str(mission)], ["run", str(mission), "--quiet", "--out", str(tmp_path / "o")]):
        res = CliRunner().invoke(main, command)
        assert res.exit_code == 2
        assert "simulation.world: robot 'robot_0' is an Ackermann robot (kinematics 'acker'" in res.output


def test_a_mission_with_tasks_names_the_grid_map_and_the_moving_obstacle_it_cannot_take(tmp_path):
    extra = ", obstacle_map: {name: perlin, resolution: 0.1, seed: 5}"
    moving = (
        "- shape: {name: circle, radius: 0.3}\n  state: [5, 8, 0]\n  kinematics: {name: omni}\n"
        "  behavior: {name: dash}\n  goal: [5, 2, 0]"
    )
    world(tmp_path, moving, extra=extra)
    mission = tmp_path / "m.yaml"
    mission.write_text(
        "name: tasks\nsimulation: {engine: irsim, world: w.yaml, duration: 5}\n"
        "tasks: {go: {type: move_to_goal, goal: [9, 5]}}\nsupervisor: {initial: s, states: {s: {stack: [[go]]}}}\n"
    )
    res = CliRunner().invoke(main, ["validate", str(mission)])
    assert res.exit_code == 2
    assert "is a grid map: a mission with tasks takes circles" in res.output
    assert "moves: a mission's obstacle tasks hold still" in res.output


def test_world_contents_place_circles_at_their_centroid_and_leave_out_what_is_unobstructed(tmp_path):
    obstacles = (
        "- shape: {name: circle, radius: 0.6, center: [0, 1.0]}\n  state: [5, 4, 0]\n"
        "- shape: {name: rectangle, length: 0.2, width: 6}\n  state: [3, 5, 0]\n  unobstructed: true"
    )
    robots, seen, _ = bridge.read_world(str(world(tmp_path, obstacles)))
    assert robots[0]["kinematics"] == "diff"
    assert len(seen) == 1
    assert math.isclose(seen[0]["center"][1], 5.0, abs_tol=1e-9)
    assert not seen[0]["moves"]


CROWD_AT_SPEED = """
world: {height: 10, width: 10, step_time: 0.1, collision_mode: stop}
robot:
  - number: 10
    distribution: {name: circle, radius: 4.0, center: [5, 5]}
    kinematics: {name: diff}
    shape: [{name: circle, radius: 0.2}]
    vel_min: [-3, -3.0]
    vel_max: [3, 3.0]
    arrive_mode: position
    goal_threshold: 0.2
"""


@pytest.mark.parametrize("method", ["hqp", "nsb", "strict"])
def test_ten_robots_swap_a_circle_at_3_m_s_without_a_collision(tmp_path, drive, method):
    """IR-SIM's collision_avoidance world (usage/11): 10 robots across a 4 m circle at 3 m/s, a step of 0.1 s."""
    path = tmp_path / "crowd.yaml"
    path.write_text(CROWD_AT_SPEED)
    _env, _controller, xy, arrived, collided = drive(path, steps=300, method=method)
    assert arrived
    assert not collided
    centres = xy[:, :, :2]
    gaps = np.linalg.norm(centres[:, :, None] - centres[:, None], axis=-1) - 0.4 + 10 * np.eye(10)
    assert gaps.min() >= 0.05 - 1e-6  # the margin between bodies, kept at every step


def test_a_run_whose_robot_collides_exits_1_and_says_so(tmp_path):
    # the robot starts inside a circle: IR-SIM flags the collision at once
    world(tmp_path, "- shape: {name: circle, radius: 0.5}\n  state: [1.2, 5, 0]")
    mission = tmp_path / "m.yaml"
    mission.write_text("name: hit\nsimulation: {engine: irsim, world: w.yaml, duration: 2}\n")
    res = CliRunner().invoke(main, ["run", str(mission), "--quiet", "--no-animation", "--out", str(tmp_path / "o")])
    assert res.exit_code == 1
    assert "SAFETY: 1 of 1 robots collided" in res.output
    import json

    safety = json.loads((tmp_path / "o" / "summary.json").read_text())["safety"]
    assert safety["ok"] is False
    assert safety["collided"] is True


def test_hqp_worlds_runs_a_family_under_hqp_and_irsim_s_dash_and_writes_its_table(tmp_path):
    out = tmp_path / "wb"
    args = ["worlds", "--seeds", "5", "--family", "crowd", "--driver", "hqp", "--driver", "dash", "--out", str(out)]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    rows = {r["driver"]: r for r in __import__("csv").DictReader((out / "worlds.csv").open())}
    assert rows["hqp"]["arrived"] == "12"
    assert rows["hqp"]["collided"] == "0"
    assert float(rows["hqp"]["min_gap"]) > 0.05 - 1e-6
    assert int(rows["dash"]["collided"]) > 0  # straight at the goal through a crowd: the baseline collides
    assert (out / "worlds.png").stat().st_size > 0
    assert "| crowd | hqp | 12/12 | 0/12 | 1/1 |" in (out / "worlds.md").read_text()
    bad = CliRunner().invoke(main, ["worlds", "--family", "maze", "--out", str(out)])
    assert bad.exit_code == 2
    assert "'maze': expected one of circles_swap" in bad.output


def test_the_figure_draws_the_world_s_obstacles_where_irsim_places_them(tmp_path):
    from hqp.mission import parse_mission
    from hqp.sim import Simulation, outputs_for

    world(
        tmp_path,
        "- shape: {name: circle, radius: 0.6, center: [0, 1.0]}\n  state: [5, 4, 0]\n"
        "- shape: {name: rectangle, length: 1, width: 1}\n  state: [7, 7, 0]",
    )
    text = f"name: fig\nsimulation: {{engine: irsim, world: {tmp_path / 'w.yaml'}, duration: 1}}\n"
    mission = parse_mission(text, str(tmp_path / "m.yaml"))
    fig = outputs_for(mission).make_figure(mission, {"hqp": Simulation(mission).run()})
    try:
        patches = fig.axes[0].patches
        assert len(fig.axes) == 1  # one robot: no panel of pair gaps
        disc, square = patches
        assert np.allclose(disc.center, [5.0, 5.0], atol=1e-9)  # the centroid, not the state
        assert disc.radius == pytest.approx(0.6)
        assert np.allclose(np.sort(square.get_xy()[:4, 0]), [6.5, 6.5, 7.5, 7.5], atol=1e-9)
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


def test_a_moving_obstacle_that_stops_is_planned_round_from_then_on(tmp_path, drive):
    """A disc dashes onto the robot's line and stays: a second later the guidance plans round it, as clutter."""
    settles = """
    - shape: {name: circle, radius: 0.8}
      state: [5, 8.5, 0]
      kinematics: {name: omni}
      behavior: {name: dash}
      goal: [5, 5, 0]
      vel_max: [1.0, 1.0]
    """
    env = irsim.make(str(world(tmp_path, settles)), headless=True, display=False, log_level="ERROR")
    try:
        controller = bridge.IrsimController.from_env(env)
        assert controller.guide is None  # nothing still in the world: straight at the goal
        for _ in range(60):  # 3.5 s to get there at 1 m/s, then standing
            env.step(controller.step(env))
        assert np.hypot(*env.obstacle_list[0].velocity_xy.ravel()[:2]) == 0.0
        assert controller._settled == (controller.obstacles.seen[0].name,)  # its IR-SIM name
        field = controller.guide.field(np.array([9.0, 5.0]))
        start = np.array([1.5, 5.0])
        assert field.to_goal(start) > 7.5 + 0.3  # round the disc, longer than the straight 7.5 m
    finally:
        env.end(0)
    _env, _controller, _xy, arrived, collided = drive(world(tmp_path, settles, name="w2.yaml"), steps=600)
    assert arrived
    assert not collided
