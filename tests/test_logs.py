"""hqp run --log mcap: run.mcap read back with the mcap library agrees with trajectory.csv, step by step."""

import csv
import json
import math
from collections import defaultdict
from pathlib import Path

import pytest
from click.testing import CliRunner
from mcap.reader import make_reader  # the 'logs' extra, in dev

from hqp.cli import main

KICK = Path(__file__).parent.parent / "missions" / "kick_to_goal.yaml"


def test_the_mcap_log_holds_every_step_of_the_run(tmp_path):
    short = tmp_path / "kick.yaml"
    short.write_text(KICK.read_text().replace("  duration: 40.0", "  duration: 5.0"))
    res = CliRunner().invoke(main, ["run", str(short), "--out", str(tmp_path), "--quiet", "--log", "mcap"])
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader((tmp_path / "trajectory.csv").open()))
    by_topic = defaultdict(list)
    with (tmp_path / "run.mcap").open("rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            assert channel.message_encoding == "json"
            by_topic[channel.topic].append((schema.name, message.log_time, json.loads(message.data)))
    assert {t: len(m) for t, m in by_topic.items()} == {
        "/scene": 1,
        "/robot/pose": len(rows),
        "/tf": len(rows),
        "/robot/command": len(rows),
        "/supervisor": len(rows),
        "/ball/pose": len(rows),
    }
    assert by_topic["/robot/pose"][0][0] == "foxglove.PoseInFrame"
    assert by_topic["/tf"][0][0] == "foxglove.FrameTransform"
    assert by_topic["/scene"][0][0] == "foxglove.SceneUpdate"
    for k, row in enumerate(rows):
        _, log_time, pose = by_topic["/robot/pose"][k]
        assert log_time == round(float(row["t"]) * 1e9)
        p, q = pose["pose"]["position"], pose["pose"]["orientation"]
        assert p["x"] == pytest.approx(float(row["x"]), abs=1e-11)
        assert p["y"] == pytest.approx(float(row["y"]), abs=1e-11)
        yaw = 2 * math.atan2(q["z"], q["w"])
        assert math.remainder(yaw - float(row["theta"]), 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
        command = by_topic["/robot/command"][k][2]
        assert (command["v"], command["omega"]) == pytest.approx((float(row["v"]), float(row["omega"])), abs=1e-11)
        supervisor = by_topic["/supervisor"][k][2]
        assert supervisor["state"] == row["state"]
        assert ">".join(supervisor["active"]) == row["active"]
    ball = by_topic["/ball/pose"][-1][2]["pose"]["position"]
    assert (ball["x"], ball["y"]) == pytest.approx((float(rows[-1]["ball_x"]), float(rows[-1]["ball_y"])), abs=1e-11)


def test_the_scene_has_a_circle_per_obstacle_radius():
    from hqp.mission import load_mission
    from hqp.sim.logs import _scene

    mission = load_mission(Path(__file__).parent.parent / "missions" / "move_to_goal.yaml")
    scene = _scene(mission)
    sizes = sorted(c["size"]["x"] for e in scene["entities"] for c in e["cylinders"])
    assert sizes == pytest.approx([0.16, 0.20])  # the 8 cm safety and 10 cm detection circles, as diameters
    assert any(e["spheres"] for e in scene["entities"])  # the goal
    square = [[0.17, -0.08], [0.23, -0.08], [0.23, -0.02], [0.17, -0.02]]
    polygon = load_mission(
        Path(__file__).parent.parent / "missions" / "move_to_goal.yaml",
        [f"world.obstacles=[{{name: obstacle, vertices: {square}}}]"],
    )
    lines = [line for e in _scene(polygon)["entities"] for line in e.get("lines", [])]
    assert [line["type"] for line in lines] == [1]  # one LINE_LOOP: the polygon, closed
    assert [[p["x"], p["y"]] for p in lines[0]["points"]] == square
    assert not [c for e in _scene(polygon)["entities"] for c in e["cylinders"]]  # no circle for a polygon


def _rrd_rows(path: Path) -> dict[str, int]:
    """Rows per entity of an .rrd, read back by Rerun's own ``rerun rrd print`` (the rerun-sdk's CLI)."""
    import os
    import re
    import subprocess
    import sys

    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    out = subprocess.run(
        [sys.executable, "-m", "rerun", "rrd", "print", str(path)], capture_output=True, text=True, env=env, check=True
    ).stdout
    rows: dict[str, int] = defaultdict(int)
    for n, entity in re.findall(r"^Chunk\(\S+\) with (\d+) rows .* - (/\S+) - data columns", out, re.M):
        rows[entity] += int(n)
    return rows


def test_both_logs_of_one_run_hold_every_step(tmp_path):
    move = Path(__file__).parent.parent / "missions" / "move_to_goal.yaml"
    res = CliRunner().invoke(
        main, ["run", str(move), "--out", str(tmp_path), "--quiet", "--log", "mcap", "--log", "rerun"]
    )
    assert res.exit_code == 0, res.output
    assert "run.mcap, run.rrd" in res.output
    steps = len(list(csv.DictReader((tmp_path / "trajectory.csv").open())))
    rows = _rrd_rows(tmp_path / "run.rrd")
    for entity in ("/world/robot", "/world/robot/heading", "/command/v", "/command/omega"):
        assert rows[entity] == steps, entity
    assert rows["/world/path"] == rows["/world/obstacles"] == rows["/world/goals"] == 1  # static
    assert rows["/supervisor"] >= 1


def test_a_team_run_logs_every_robot(tmp_path):
    formation = Path(__file__).parent.parent / "missions" / "formation.yaml"
    args = ["run", str(formation), "--out", str(tmp_path), "--quiet", "--set", "simulation.duration=2.0"]
    res = CliRunner().invoke(main, [*args, "--log", "mcap", "--log", "rerun"])
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader((tmp_path / "trajectory.csv").open()))
    steps = len({r["t"] for r in rows})
    counts: dict[str, int] = defaultdict(int)
    last = {}
    with (tmp_path / "run.mcap").open("rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            counts[channel.topic] += 1
            last[channel.topic] = json.loads(message.data)
    for name in ("r1", "r2", "r3", "r4"):
        assert counts[f"/robots/{name}/pose"] == counts[f"/robots/{name}/command"] == steps
    assert counts["/tf"] == 4 * steps
    final = {r["robot"]: r for r in rows[-4:]}
    assert last["/robots/r3/pose"]["pose"]["position"]["x"] == pytest.approx(float(final["r3"]["x"]), abs=1e-11)
    rrd = _rrd_rows(tmp_path / "run.rrd")
    assert rrd["/world/robots"] == steps + 1  # a row of 4 points per step, and the static labels
    assert rrd["/world/barycenter"] == steps
