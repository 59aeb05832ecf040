"""The MuJoCo world against what physics must give: the drive's kinematics, a rolling ball, contacts, the missions."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hqp.robots import arc_step

from hqp.mission import load_mission
from hqp.sim import simulation_for
from hqp.worlds.mujoco import MujocoWorld
from hqp.worlds.mujoco_model import import_mujoco

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"

ALONE = """
name: alone
robot:
  model: unicycle
  preset: khepera_ii
  quantized: false
  control_point: {type: holonomic, heading_gain: 10.0}
  pose: [0.0, 0.0, 0.0]
  v_max: 0.2
  omega_max: 3.0
world:
  obstacles: [{name: post, center: [0.15, 0.0]}]
  ball: {position: [0.0, 0.5], radius: 0.02, rolling_deceleration: 0.08, restitution: 0.6}
tasks:
  to_goal: {type: move_to_goal, target: [1.0, 0.0], gain: 1.0}
supervisor:
  initial: go
  states: {go: {stack: [[to_goal]]}}
simulation:
  engine: mujoco
  dt: 0.05
  duration: 5.0
  options: OPTIONS
"""


def world_of(tmp_path: Path, pose=(0.0, 0.0, 0.0), options: str = "{}") -> MujocoWorld:
    path = tmp_path / "alone.yaml"
    path.write_text(ALONE.replace("OPTIONS", options).replace("pose: [0.0, 0.0, 0.0]", f"pose: {list(pose)}"))
    return MujocoWorld(load_mission(path), 0)


def drive(world: MujocoWorld, command, seconds: float, t0: float = 0.0) -> float:
    """Hold ``command`` (v [m/s], omega [rad/s]) for ``seconds``; the time reached."""
    t = t0
    for _ in range(round(seconds / world.dt)):
        world.send(t, [np.array(command, dtype=float)], last=False)
        world.advance(t)
        t += world.dt
    return t


@pytest.mark.parametrize(("v", "omega"), [(0.04, 0.0), (0.0, 1.0), (0.04, 0.5)])
def test_the_drive_follows_the_unicycle_arc_its_wheel_speeds_give(tmp_path, v, omega):
    """The wheels grip: after 2 s the body is where the exact arc at (v, omega) puts it, less the servos' start.

    The wheel servos reach their speed within ~20 ms (the first step's lag), so the body
    trails the arc by about v times that; the bound is 4 mm and 0.03 rad.
    """
    world = world_of(tmp_path, pose=(0.0, -0.3, 0.0))
    drive(world, (v, omega), 2.0)
    expected = arc_step(np.array([0.0, -0.3, 0.0]), v, omega, 2.0)
    assert math.dist(world.poses[0, :2], expected[:2]) < 4e-3
    assert abs(world.poses[0, 2] - expected[2]) < 0.03


def test_a_robot_driven_into_a_post_stops_at_contact_and_the_contact_is_reported(tmp_path):
    """The post (radius 0.02 m) 0.15 m ahead: the body (radius 0.04 m) stops with its centre 0.06 m from the post's."""
    world = world_of(tmp_path)
    drive(world, (0.1, 0.0), 3.0)
    gap = math.dist(world.poses[0, :2], (0.15, 0.0))
    assert gap == pytest.approx(0.06, abs=3e-3)
    report = world.report()
    assert report["collisions"] >= 1
    assert ["robot", "obstacle 'post'"] in [e["between"] for e in report["contact_events"]]
    # the motors stall against it: the torque limit (1e-3 N m, 0.125 N at the rim) is below the wheels' grip
    rates, set_points = world.data.qvel[world._wheel_qvel[0]], world.data.ctrl[world._servo[0]]
    assert np.all(np.abs(rates) < 0.2 * np.abs(set_points))
    assert report["wheel_slip"]["robot"]["torque_limited"] > 0.5  # at the limit most of the push


def test_slip_is_small_on_grip_and_large_on_ice(tmp_path):
    """A start to 0.1 m/s: the default floor grips (slip < 2 cm/s); at friction 0.02 the wheels spin (> 3 cm/s)."""
    grip = world_of(tmp_path)
    drive(grip, (0.1, 0.0), 0.5)
    ice = world_of(tmp_path, options="{floor_friction: 0.02, wheel_torque_max: 0.01}")
    drive(ice, (0.1, 0.0), 0.5)
    assert grip.report()["wheel_slip"]["robot"]["max"] < 0.02
    assert ice.report()["wheel_slip"]["robot"]["max"] > 0.03
    assert ice.poses[0, 0] < 0.8 * grip.poses[0, 0]  # and the robot gets less far


def test_the_ball_rolls_to_a_stop_where_its_rolling_deceleration_says(tmp_path):
    """Rolling at 0.3 m/s with a = 0.08 m/s^2: it stops after s^2 / 2a = 0.5625 m (within 15 %), at 0.1 m/s after 2.5 s.

    MuJoCo's rolling friction is a soft constraint: below about 5 cm/s the deceleration
    fades and the ball creeps on (docs/physics.md), so the time to stop is not s / a.
    """
    world = world_of(tmp_path)
    mujoco, m, d = import_mujoco(), world.model, world.data
    dof = world._ball_qvel
    s, r = 0.3, 0.02
    d.qvel[dof : dof + 6] = (s, 0.0, 0.0, 0.0, s / r, 0.0)  # rolling without sliding: omega = s / r about +y
    start = d.xpos[world._ball_body, :2].copy()
    slowed_at = None
    for k in range(round(6.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
        if slowed_at is None and math.hypot(*d.qvel[dof : dof + 2]) < 0.1:
            slowed_at = (k + 1) * m.opt.timestep
    travelled = math.dist(d.xpos[world._ball_body, :2], start)
    assert travelled == pytest.approx(s * s / (2 * 0.08), rel=0.15)
    assert slowed_at == pytest.approx((s - 0.1) / 0.08, rel=0.1)
    assert math.hypot(*d.qvel[dof : dof + 2]) < 0.005  # stopped after 6 s


def test_the_ball_bounces_back_about_its_restitution(tmp_path):
    """Dropped 3 cm onto the floor, the ball leaves at 0.45-0.7 of its impact speed (0.6 asked)."""
    world = world_of(tmp_path)
    mujoco, m, d = import_mujoco(), world.model, world.data
    adr = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "ball")]
    dof = world._ball_qvel
    d.qpos[adr + 2] = 0.05
    impact = rebound = None
    was_falling = False
    for _ in range(round(0.5 / m.opt.timestep)):
        before = float(d.qvel[dof + 2])
        mujoco.mj_step(m, d)
        vz = float(d.qvel[dof + 2])
        if impact is None and before < 0 and vz > before + 1e-3 and was_falling:
            impact = -before
        was_falling = before < -0.1
        if impact is not None and rebound is None and vz < before and vz > 0:
            rebound = before  # the highest upward speed, as gravity takes over
    assert impact is not None
    assert rebound is not None
    assert 0.45 <= rebound / impact <= 0.7


def run(mission: str | Path, **options):
    spec = load_mission(mission)
    sim = simulation_for(spec, **options)
    return spec, sim.run()


def test_move_to_goal_in_physics_keeps_its_margin_and_ends_where_the_kinematic_run_ends(tmp_path):
    """The paper's case 5.1 (issue 24): >= 7.5 cm from the obstacle, within 2 cm of the kinematic run's end."""
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "hqp", "run", str(MISSIONS / "mujoco_move_to_goal.yaml"), "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    result = summary["result"]
    assert result["goal_reached"]
    assert result["min_clearance"]["obstacle"] >= 0.075
    assert summary["engine"] == "mujoco"
    assert summary["world"]["collisions"] == 0
    wheels = summary["world"]["wheel_slip"]["robot"]
    assert set(wheels) == {"max", "mean", "max_sideways", "max_torque", "torque_limited"}
    assert 0 < wheels["max_torque"] <= 1e-3 * (1 + 1e-9)  # the servos' limit (options.wheel_torque_max)
    _, kinematic = run(MISSIONS / "move_to_goal.yaml")
    end = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1, usecols=(1, 2))[-1]
    assert math.dist(end, kinematic.pose[-1][0, :2]) <= 0.02


def test_the_kick_scores_by_contact_and_every_kick_is_a_contact_with_the_ball():
    spec, trace = run(MISSIONS / "mujoco_kick_to_goal.yaml")
    ball = trace.ball[-1]
    f, goal = spec.world.field, spec.world.goal
    assert ball[0] > f.x_max
    assert abs(ball[1] - goal.center[1]) <= goal.width / 2
    assert trace.state[-1] == "hold_rest_position"
    touches = [e["t"] for e in trace.world_report["contact_events"] if "ball" in e["between"]]
    assert trace.kicks
    assert all(any(abs(k - t) < 1e-6 for t in touches) for k in trace.kicks)


def test_the_platoon_in_physics_reaches_its_goal_without_a_collision():
    _spec, trace = run(MISSIONS / "mujoco_formation.yaml")
    barycenter = trace.pose[-1][:, :2].mean(axis=0)
    assert math.dist(barycenter, (1.20, 0.0)) < 0.02
    assert trace.world_report["collisions"] == 0
    gaps = [math.dist(a, b) for pose in trace.pose for i, a in enumerate(pose[:, :2]) for b in pose[i + 1 :, :2]]
    assert min(gaps) > 0.08  # the bodies (0.04 m radius) never touched


def test_a_run_is_the_same_run_twice():
    _, first = run(MISSIONS / "mujoco_move_to_goal.yaml")
    _, second = run(MISSIONS / "mujoco_move_to_goal.yaml")
    assert np.array_equal(np.array(first.pose), np.array(second.pose))


def test_the_gif_frames_show_the_run_posed_in_the_model():
    from hqp.sim.mujoco_animation import frames

    spec, trace = run(MISSIONS / "mujoco_kick_to_goal.yaml")
    first, later = frames(spec, trace, [0, len(trace.t) - 1])
    assert first.shape == later.shape == (360, 480, 3)
    red = (first[..., 0] > 180) & (first[..., 1] < 90) & (first[..., 2] < 90)  # the ball
    assert red.sum() > 20
    assert np.abs(first.astype(int) - later.astype(int)).sum() > 0  # the robot and the ball moved


def test_without_the_extra_a_mujoco_mission_says_what_to_install(tmp_path):
    """``mujoco`` hidden from the finders: exit 2 and the pip line, no traceback."""
    code = textwrap.dedent(
        f"""
        import sys
        class Hide:
            def find_spec(self, name, path=None, target=None):
                if name == "mujoco" or name.startswith("mujoco."):
                    raise ModuleNotFoundError(name)
                return None
        sys.meta_path.insert(0, Hide())
        sys.argv = ["hqp", "run", {str(MISSIONS / "mujoco_move_to_goal.yaml")!r}, "--out", {str(tmp_path)!r}]
        from hqp.entry import main
        main()
        """
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert "pip install 'hqp-control[mujoco]'" in done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize(
    ("override", "says"),
    [
        ("simulation.options.timestep=0.003", "options.timestep: expected dt (0.05 s) divided by a whole number"),
        ("simulation.options.wheel_gain=-1", "options.wheel_gain"),
        ("simulation.options.gravity=1", "options.gravity"),
    ],
)
def test_bad_options_are_refused_at_load_with_their_key(tmp_path, override, says):
    done = subprocess.run(
        [sys.executable, "-m", "hqp", "validate", str(MISSIONS / "mujoco_move_to_goal.yaml"), "--set", override],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    assert says in done.stderr
    assert "Traceback" not in done.stderr


def test_wheel_speed_commands_drive_the_servos_directly():
    """A differential drive commanded by wheel speeds (the wheels control point) reaches the goal in physics too."""
    spec = load_mission(
        MISSIONS / "mujoco_move_to_goal.yaml", ["robot.model=differential_drive", "robot.control_point.type=wheels"]
    )
    sim = simulation_for(spec)
    trace = sim.run()
    assert math.dist(trace.point[-1][0], (0.40, -0.03)) < 0.01  # the controlled point, ahead of the axle
    assert min(math.dist(p[0], (0.20, -0.05)) for p in trace.point) >= 0.075


def test_a_physics_gone_unstable_stops_the_run_and_says_so(tmp_path):
    """A 50 ms physics step with stiff servos blows up: MuJoCo would reset the state silently; the run fails, exit 1."""
    unstable = "simulation.options={timestep: 0.05, wheel_gain: 10.0, wheel_torque_max: 100.0}"
    done = subprocess.run(  # in tmp_path: MuJoCo writes its warning to MUJOCO_LOG.TXT in the working folder
        [
            sys.executable,
            "-m",
            "hqp",
            "run",
            str(MISSIONS / "mujoco_move_to_goal.yaml"),
            "--out",
            str(tmp_path),
            "--quiet",
            "--set",
            unstable,
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert done.returncode == 1
    stopped = json.loads((tmp_path / "summary.json").read_text())["stopped"]
    assert "MuJoCo: the simulation went unstable" in stopped
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize(
    ("mission", "override", "says"),
    [
        ("mujoco_formation.yaml", "team.pattern.spacing=0.05", "team: robots 'r1' and 'r2' would start 30.0 mm inside"),
        ("mujoco_move_to_goal.yaml", "robot.pose=[0.2,-0.05,0.0]", "obstacle 'obstacle' would start 60.0 mm inside"),
        ("mujoco_kick_to_goal.yaml", "robot.pose=[0.6,0.3,0.0]", "world.ball: robot 'robot' and the ball"),
        ("mujoco_kick_to_goal.yaml", "robot.pose=[0.01,0.3,0.0]", "world.field: robot 'robot' and a wall"),
    ],
)
def test_bodies_starting_inside_each_other_are_refused_by_validate_as_by_run(tmp_path, mission, override, says):
    """The physics would throw them apart (or go unstable): both commands exit 2 with the same message."""
    said = []
    for command in (["validate"], ["run", "--out", str(tmp_path / "out"), "--quiet"]):
        done = subprocess.run(
            [sys.executable, "-m", "hqp", command[0], str(MISSIONS / mission), *command[1:], "--set", override],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert done.returncode == 2
        assert "Traceback" not in done.stderr
        first = next(line for line in done.stderr.splitlines() if says in line)
        said.append(first.removeprefix("error: "))
    assert said[0] == said[1]
    assert said[0].startswith(f"{MISSIONS / mission}:")  # the file (and its line), then the key path


TWO = """
name: names
team:
  robot:
    {model: unicycle, preset: khepera_ii, quantized: false, control_point: {type: holonomic}, v_max: 0.1, omega_max: 2}
  robots:
    - {name: a, pose: [0.0, 0.0, 0.0]}
    - {name: a/right, pose: [DX, 0.0, 3.14159]}
tasks:
  meet: {type: formation, offsets: [[0.0, 0.0], [0.0, 0.0]], gain: 1.0}   # both to their barycenter: they meet
supervisor: {initial: go, states: {go: {stack: [[meet]]}}}
simulation: {engine: mujoco, dt: 0.05, duration: 2.0}
"""


def test_robots_named_like_the_model_s_parts_run_and_are_named_in_the_contacts(tmp_path):
    """Robot 'a' and robot 'a/right' (a name the model could have given a's wheel): one model, each named apart."""
    path = tmp_path / "names.yaml"
    path.write_text(TWO.replace("DX", "0.2"))
    _, trace = run(path)
    touches = [e["between"] for e in trace.world_report["contact_events"]]
    assert ["a", "a/right"] in touches  # driven at each other: the bodies met, each under its own name
    assert trace.world_report["collisions"] >= 1
    path.write_text(TWO.replace("DX", "0.05"))
    done = subprocess.run(
        [sys.executable, "-m", "hqp", "validate", str(path)], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 2
    assert "robots 'a' and 'a/right' would start 30.0 mm inside each other" in done.stderr


def _run_with_gl(tmp_path, gl: str):
    import os

    return subprocess.run(
        [
            sys.executable,
            "-m",
            "hqp",
            "run",
            str(MISSIONS / "mujoco_move_to_goal.yaml"),
            "--out",
            str(tmp_path),
            "--quiet",
            "--animation",
            "--set",
            "simulation.duration=0.5",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "MUJOCO_GL": gl},
    )


def test_an_unknown_gl_back_end_refuses_the_run_with_a_message(tmp_path):
    done = _run_with_gl(tmp_path, "bogus")
    assert done.returncode == 2
    assert "MUJOCO_GL='bogus': MuJoCo takes egl, osmesa, glfw or disable" in done.stderr
    assert "Traceback" not in done.stderr


def test_a_gl_library_that_is_missing_loses_the_gif_only_and_says_so(tmp_path):
    """OSMesa: where its library is missing (this machine kind) only the GIF is lost, said; where present, drawn."""
    from ctypes.util import find_library

    done = _run_with_gl(tmp_path, "osmesa")
    assert "Traceback" not in done.stderr
    assert (tmp_path / "summary.json").exists()  # the run and its other files stand either way
    if find_library("OSMesa") is None:
        assert done.returncode == 2
        assert "animation.gif: cannot write it (MuJoCo cannot render offscreen with MUJOCO_GL=osmesa" in done.stderr
        assert not (tmp_path / "animation.gif").exists()
    else:
        assert done.returncode == 0
        assert (tmp_path / "animation.gif").exists()
