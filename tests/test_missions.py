"""The paper's move-to-goal mission from its file: qualitative results, Eq. (9) in closed loop, replays."""

import json
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from hqp.cli import main
from hqp.mission import load_mission
from hqp.sim import Simulation

ROOT = Path(__file__).parent.parent
MOVE = ROOT / "missions" / "move_to_goal.yaml"
OBSTACLE = np.array([0.20, -0.05])
GOAL = np.array([0.40, -0.03])
V_MAX, OMEGA_MAX = 0.05, np.radians(130.0)


@pytest.fixture(scope="module")
def mission():
    return load_mission(MOVE)


@pytest.fixture(scope="module")
def runs(mission):
    return {m: Simulation(mission, coordination=m).run().robot() for m in ("nsb", "layered", "motor_schema")}


def clearance(trace):
    return np.hypot(*(np.array(trace.point) - OBSTACLE).T)


def test_nsb_reaches_the_goal_and_slides_on_the_safety_circle(runs):
    tr = runs["nsb"]
    d = clearance(tr)
    # the Khepera's 0.8 cm/s quantisation stops it once the goal velocity rounds to zero (~4 mm)
    assert np.hypot(*(tr.point[-1] - GOAL)) < 5e-3
    # while the obstacle task is active the robot is on the 8 cm circle: the unicycle follows v_d
    # only along its heading and its turn rate comes in 9 deg/s steps, so "exactly" is 2 mm here
    active = np.flatnonzero(["obstacle_avoidance" in a for a in tr.active])
    assert active.size * 0.05 > 2.0  # seconds of sliding
    settled = active[active.size // 3 :]  # after the approach transient
    assert np.abs(d[settled] - 0.08).max() < 2e-3
    assert d.min() > 0.08 - 1e-3
    angles = np.arctan2(*(np.array(tr.point)[settled] - OBSTACLE).T[::-1])
    assert np.ptp(angles) > 1.0  # it slides around, more than a radian of arc


def test_motor_schema_enters_the_safety_circle(runs):
    tr = runs["motor_schema"]
    assert clearance(tr).min() < 0.08 - 5e-3
    assert np.hypot(*(tr.point[-1] - GOAL)) < 1e-2


def test_layered_switches_to_avoidance_and_back(runs):
    active = runs["layered"].active
    switches = sum(1 for a, b in pairwise(active) if a != b)
    assert switches >= 2
    assert "obstacle_avoidance" in active  # avoidance alone subsumes move-to-goal...
    assert all(">" not in a for a in active)  # ...one behaviour at a time
    assert active[-1] == "move_to_goal"  # and hands back
    assert np.hypot(*(runs["layered"].point[-1] - GOAL)) < 1e-2


@pytest.mark.parametrize("method", ["nsb", "layered", "motor_schema"])
def test_saturations_hold(runs, method):
    cmd = np.array(runs[method].command)
    assert np.all(np.abs(cmd[:, 0]) <= V_MAX * (1 + 1e-12))
    assert np.all(np.abs(cmd[:, 1]) <= OMEGA_MAX * (1 + 1e-12))


@pytest.mark.parametrize("scheme", ["motor_schema", "layered"])
def test_weighted_recovers_the_literal_schemes_in_closed_loop(mission, runs, scheme):
    """Eq. (9): the weighted least squares with the alphas (or one-hot) gives the literal trajectory."""
    spec = mission.model_copy(
        update={"coordination": mission.coordination.model_copy(update={"method": "weighted", "scheme": scheme})}
    )
    weighted = Simulation(spec).run().robot()
    literal = runs[scheme]
    np.testing.assert_allclose(np.array(weighted.pose), np.array(literal.pose), atol=1e-9, rtol=0)
    assert weighted.active == literal.active


def test_replays_are_byte_identical(tmp_path):
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        res = CliRunner().invoke(main, ["run", str(MOVE), "--out", str(out), "--quiet", "--seed", "3"])
        assert res.exit_code == 0, res.output
        outs.append(out)
    assert (outs[0] / "trajectory.csv").read_bytes() == (outs[1] / "trajectory.csv").read_bytes()
    a, b = (json.loads((o / "summary.json").read_text()) for o in outs)
    a.pop("timing")
    b.pop("timing")
    assert a == b
    assert (outs[0] / "figure.png").stat().st_size > 20_000


def test_trajectory_csv_columns_and_units(tmp_path):
    res = CliRunner().invoke(main, ["run", str(MOVE), "--out", str(tmp_path), "--quiet"])
    assert res.exit_code == 0, res.output
    lines = (tmp_path / "trajectory.csv").read_text().splitlines()
    assert lines[0] == "t,x,y,theta,v,omega,state,active"
    assert len(lines) == 1 + 401  # 20 s at 50 ms, both ends
    row = lines[1].split(",")
    assert float(row[0]) == 0.0 and row[6] == "go"  # noqa: PT018
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["timing"]["mean_step_time"] > 0
    assert summary["result"]["goal_reached"] is True


def test_compare_writes_one_figure(tmp_path):
    res = CliRunner().invoke(
        main, ["compare", str(MOVE), "--coordination", "nsb,motor_schema", "--out", str(tmp_path), "--quiet"]
    )
    assert res.exit_code == 0, res.output
    assert (tmp_path / "compare.png").stat().st_size > 20_000
    assert set(json.loads((tmp_path / "compare.json").read_text())) == {"nsb", "motor_schema"}


def test_overrides_from_the_command_line(tmp_path):
    res = CliRunner().invoke(
        main, ["run", str(MOVE), "--out", str(tmp_path), "--quiet", "--coordination", "hqp", "--solver", "quadprog"]
    )
    assert res.exit_code == 0, res.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert (summary["method"], summary["solver"]) == ("hqp", "quadprog")


def test_a_solver_for_a_closed_form_method_is_refused_not_ignored(tmp_path):
    # move_to_goal.yaml is nsb: a back-end would be ignored, so the command says so and exits 2
    res = CliRunner().invoke(main, ["run", str(MOVE), "--out", str(tmp_path), "--quiet", "--solver", "quadprog"])
    assert res.exit_code == 2
    assert "coordination.method is nsb, which solves in closed form" in res.output
    assert not (tmp_path / "summary.json").exists()
    # and a closed-form run records no back-end
    res = CliRunner().invoke(main, ["run", str(MOVE), "--out", str(tmp_path), "--quiet"])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "summary.json").read_text())["solver"] is None
    # compare applies it where it means something, and says where
    res = CliRunner().invoke(
        main,
        ["compare", str(MOVE), "--out", str(tmp_path), "--quiet", "--coordination", "nsb,hqp", "--solver", "osqp"],
    )
    assert res.exit_code == 0, res.output
    assert "--solver osqp applies to hqp; the others are closed forms" in res.output
    summaries = json.loads((tmp_path / "compare.json").read_text())
    assert (summaries["nsb"]["solver"], summaries["hqp"]["solver"]) == (None, "osqp")


def test_without_out_each_mission_writes_its_own_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(main, ["run", str(MOVE), "--quiet"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "out" / MOVE.stem / "summary.json").exists()
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [MOVE.stem]


def test_the_path_panel_says_what_its_circles_are(mission, runs):
    import matplotlib.pyplot as plt

    from hqp.sim import outputs

    fig = outputs.make_figure(mission, {"nsb": Simulation(mission, coordination="nsb").run()})
    try:
        labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    finally:
        plt.close(fig)
    assert labels == ["obstacle", "safety distance", "detection distance", "robot", "goal"]


def test_reference_page_is_generated_from_the_schema():
    from hqp.mission.reference import markdown

    page = (ROOT / "docs" / "mission_reference.md").read_text()
    assert page == markdown() + "\n", "docs/mission_reference.md is stale: run `hqp schema > docs/mission_reference.md`"


def test_animation_on_request(tmp_path):
    short = tmp_path / "short.yaml"
    short.write_text(MOVE.read_text().replace("  duration: 20.0", "  duration: 2.0"))
    res = CliRunner().invoke(main, ["run", str(short), "--out", str(tmp_path), "--quiet", "--animation"])
    assert res.exit_code == 0, res.output
    gif = (tmp_path / "animation.gif").read_bytes()
    assert gif[:6] in (b"GIF87a", b"GIF89a")
    assert len(gif) > 5_000


def test_the_kick_animation_shows_the_field_and_the_goal_mouth(tmp_path):
    from PIL import Image

    kick = ROOT / "missions" / "kick_to_goal.yaml"
    short = tmp_path / "short_kick.yaml"
    text = kick.read_text()
    assert "  duration: 40.0" in text
    short.write_text(text.replace("  duration: 40.0", "  duration: 1.0"))
    res = CliRunner().invoke(main, ["run", str(short), "--out", str(tmp_path), "--quiet", "--animation"])
    assert res.exit_code == 0, res.output
    frame = np.asarray(Image.open(tmp_path / "animation.gif").convert("RGB")).astype(int)
    r, g, b = frame[..., 0], frame[..., 1], frame[..., 2]
    green = (g > 100) & (r < 60) & (b < 60)  # the goal mouth, matplotlib's "g"
    assert green.sum() > 50


def test_a_path_inside_a_safe_distance_is_reported(tmp_path):
    # the tutorial's rock is kept at 6 cm by a task; the quantised robot passes 0.8 mm inside
    tutorial = ROOT / "docs" / "examples" / "my_mission.yaml"
    spec = load_mission(tutorial)
    trace = Simulation(spec).run().robot()
    rock = np.array(next(o.center for o in spec.world.obstacles if o.name == "rock"))
    closest = np.min(np.hypot(*(np.array(trace.point) - rock).T))
    res = CliRunner().invoke(main, ["run", str(tutorial), "--out", str(tmp_path), "--quiet"])
    assert res.exit_code == 0, res.output
    inside = json.loads((tmp_path / "summary.json").read_text())["result"]["inside_safe_distance"]
    assert set(inside) == {"rock"}
    assert inside["rock"] == pytest.approx(0.06 - closest, abs=1e-12)
    assert f"warning: {1000 * (0.06 - closest):.1f} mm inside its safe distance" in res.output
    # the paper's mission keeps its 8 cm: nothing to report
    res = CliRunner().invoke(main, ["run", str(MOVE), "--out", str(tmp_path / "m"), "--quiet"])
    assert json.loads((tmp_path / "m" / "summary.json").read_text())["result"]["inside_safe_distance"] == {}
    assert "warning" not in res.output


def test_a_run_into_a_log_writes_progress_lines(tmp_path, monkeypatch):
    import hqp.cli

    monkeypatch.setattr(hqp.cli, "LOG_EVERY", 0.0)  # a line at every step (10 s of wall time by default)
    res = CliRunner().invoke(main, ["run", str(MOVE), "--out", str(tmp_path)])  # not --quiet, not a terminal
    assert res.exit_code == 0, res.output
    lines = [line for line in res.output.splitlines() if line.startswith("move_to_goal.yaml [nsb] ")]
    steps = len((tmp_path / "trajectory.csv").read_text().splitlines()) - 1
    assert len(lines) == steps
    assert lines[-1].startswith("move_to_goal.yaml [nsb] 100 %, t = 20.0 s")
    res = CliRunner().invoke(main, ["run", str(MOVE), "--out", str(tmp_path), "--quiet"])
    assert not [line for line in res.output.splitlines() if line.startswith("move_to_goal.yaml [nsb] ")]  # --quiet


def test_the_kick_animation_draws_the_balls_trail(tmp_path):
    from PIL import Image

    kick = ROOT / "missions" / "kick_to_goal.yaml"
    short = tmp_path / "kick6.yaml"
    short.write_text(kick.read_text().replace("  duration: 40.0", "  duration: 6.0"))  # the first kick at ~3 s
    res = CliRunner().invoke(main, ["run", str(short), "--out", str(tmp_path), "--quiet", "--animation"])
    assert res.exit_code == 0, res.output
    gif = Image.open(tmp_path / "animation.gif")

    def red(frame: int) -> int:
        gif.seek(frame)
        rgb = np.asarray(gif.convert("RGB")).astype(int)
        return int(((rgb[..., 0] > 180) & (rgb[..., 1] < 90) & (rgb[..., 2] < 90)).sum())

    assert red(gif.n_frames - 1) > red(0) + 20  # the ball's disc, plus the trail it left once kicked


def test_nsb_through_an_offset_point_stalls_on_the_circle_and_through_its_body_velocity_slides_on():
    """docs/robots.md: Eq. (6) in u = (v, w) projects in the wrong metric; u = (v, l w) is the plane's."""
    ends = {}
    for kind in ("offset", "body_velocity"):
        spec = load_mission(MOVE, [f"robot.control_point.type={kind}", "robot.control_point.offset=0.02"])
        tr = Simulation(spec, coordination="nsb").run().robot()
        ends[kind] = float(np.hypot(*(tr.point[-1] - GOAL)))
        assert clearance(tr).min() > 0.08 - 1e-3
    assert ends["offset"] > 0.2  # stopped on the circle, short of the goal
    assert ends["body_velocity"] < 5e-3
    from hqp.mission.loader import MissionError

    with pytest.raises(MissionError, match=r"control_point\.offset: a body_velocity control point needs an offset"):
        load_mission(MOVE, ["robot.control_point.type=body_velocity", "robot.control_point.offset=0"])


@pytest.mark.parametrize("method", ["nsb", "strict"])
def test_a_polygon_obstacle_is_kept_at_its_distance_from_the_edges(method):
    """move_to_goal with a 6 cm square for its obstacle (world.obstacles vertices); the distance by hand."""
    square = "[[0.17, -0.08], [0.23, -0.08], [0.23, -0.02], [0.17, -0.02]]"
    sets = [
        f"world.obstacles=[{{name: obstacle, vertices: {square}}}]",
        "tasks.obstacle_avoidance.safe_distance=0.05",
        "tasks.obstacle_avoidance.detection_distance=0.07",
    ]
    tr = Simulation(load_mission(MOVE, sets), coordination=method).run().robot()
    p = np.array(tr.point)
    outside = np.maximum(np.abs(p - [0.20, -0.05]) - 0.03, 0.0)  # the axis-aligned square's distance, per axis
    least = float(np.hypot(*outside.T).min())
    # the Khepera's turn rate comes in 9 deg/s steps: round the corner it is 4 mm inside, as on the circle 1 mm
    assert least >= 0.05 - 5e-3
    assert least <= 0.05 + 2e-3  # it did slide along the face, not keep far off
    assert np.hypot(*(p[-1] - GOAL)) < 5e-3


def test_an_obstacle_is_a_point_or_a_shape_not_both():
    from hqp.mission.loader import MissionError

    with pytest.raises(MissionError, match="expected exactly one of center"):
        load_mission(MOVE, ["world.obstacles=[{name: obstacle, center: [0.2, 0], vertices: [[0, 0], [1, 0]]}]"])
    with pytest.raises(MissionError, match="a closed polygon needs 3 vertices or more, found 2"):
        load_mission(MOVE, ["world.obstacles=[{name: obstacle, vertices: [[0, 0], [1, 0]], closed: true}]"])
