"""Every file a run writes is read back by a real reader, whatever the names in the mission."""

import csv
import json
import math
from pathlib import Path

import matplotlib.image
import pytest
import yaml
from click.testing import CliRunner

from hqp.cli import main
from hqp.sim.drawing import frame_steps
from hqp.sim.files import strict_json

ROOT = Path(__file__).parent.parent
#: a comma, quotes, a dash and a letter outside ASCII: what a CSV written by hand tears on
NAME = 'goal, "fast" – ñ'


def renamed(mission: str, old: str, new: str, **overrides) -> dict:
    """``mission`` with task ``old`` renamed ``new`` everywhere the file names it."""
    m = yaml.safe_load((ROOT / "missions" / mission).read_text())
    m["tasks"][new] = m["tasks"].pop(old)
    weights = m.get("coordination", {}).get("alphas")
    if weights and old in weights:
        weights[new] = weights.pop(old)
    for state in m["supervisor"]["states"].values():
        state["stack"] = [[new if t == old else t for t in level] for level in state["stack"]]
    for key, value in overrides.items():
        section, field = key.split(".")
        m[section][field] = value
    return m


def run(tmp_path: Path, mission: dict) -> Path:
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(mission, allow_unicode=True), encoding="utf-8")
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["run", str(path), "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    return out


def read_csv(path: Path) -> list[list[str]]:
    with path.open(encoding="utf-8", newline="") as f:
        return list(csv.reader(f))


def strict(path: Path) -> dict:
    """``path`` parsed as JSON that has no NaN or Infinity (what JavaScript's parsers accept)."""

    def refuse(constant: str):
        raise AssertionError(f"{path.name} holds {constant}, which is not JSON")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)


def test_a_task_name_with_commas_quotes_and_accents_keeps_every_row_whole(tmp_path):
    out = run(tmp_path, renamed("move_to_goal.yaml", "move_to_goal", NAME, **{"simulation.duration": 5.0}))
    rows = read_csv(out / "trajectory.csv")
    header, body = rows[0], rows[1:]
    assert header == ["t", "x", "y", "theta", "v", "omega", "state", "active"]
    assert len(body) == 101
    assert {len(r) for r in body} == {len(header)}
    assert {r[-1] for r in body} >= {NAME}  # the name intact, in the rows where the goal alone is in
    summary = strict(out / "summary.json")
    assert summary["steps"] == len(body)
    image = matplotlib.image.imread(out / "figure.png")
    assert image.ndim == 3
    assert image.shape[0] > 100


def test_a_team_mission_with_such_a_name_too(tmp_path):
    mission = renamed("formation.yaml", "barycenter", NAME, **{"simulation.duration": 2.0})
    out = run(tmp_path, mission)
    rows = read_csv(out / "trajectory.csv")
    header, body = rows[0], rows[1:]
    assert header == ["t", "robot", "x", "y", "theta", "v", "omega", "state", "active"]
    assert {len(r) for r in body} == {len(header)}
    assert any(NAME in r[-1].split(">") for r in body)
    strict(out / "summary.json")


def test_non_finite_numbers_are_written_as_null_and_named():
    text = strict_json({"result": {"min_clearance": math.inf, "ok": 1.0}, "series": [1.0, math.nan]})
    data = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in strict JSON"))
    assert data["result"] == {"min_clearance": None, "ok": 1.0}
    assert data["series"] == [1.0, None]
    assert data["non_finite"] == ["result.min_clearance", "series[1]"]


def test_a_gif_shows_5_frames_per_second_and_at_most_300_frames():
    short = frame_steps(101, 0.05, 5)  # 5 s at 5 frames a second: every 4th step of 20 per second
    assert list(short) == list(range(0, 101, 4))
    for steps in (8001, 100_001):
        frames = frame_steps(steps, 0.05, 5)
        assert 290 < len(frames) <= 300
        assert frames[0] == 0
        assert frames[-1] >= steps - frames.step


def test_the_summary_and_the_run_line_give_the_step_time_tail(tmp_path):
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["run", str(ROOT / "missions" / "move_to_goal.yaml"), "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    timing = strict(out / "summary.json")["timing"]
    assert 0 < timing["step_time_p50"] <= timing["step_time_p99"] <= timing["step_time_max"]
    assert f"p50 {1e6 * timing['step_time_p50']:.0f}, p99 {1e6 * timing['step_time_p99']:.0f}" in res.output
