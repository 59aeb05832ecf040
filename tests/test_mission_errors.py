"""Malformed mission files get exit status 2 and a message naming file, line, key path; never a traceback."""

import contextlib
import math
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hqp.cli import main
from hqp.mission import MissionError, parse_mission

ROOT = Path(__file__).parent.parent
MISSIONS = sorted((ROOT / "missions").glob("*.yaml"))
VALID = (ROOT / "missions" / "move_to_goal.yaml").read_text()


def mutate(old, new):
    assert old in VALID
    return VALID.replace(old, new, 1)


CASES = [
    ("syntax", "name: [unclosed\n", ":2: (top level): not valid YAML"),
    ("python tag", 'name: !!python/object/apply:os.system ["echo pwned"]\n', "tags that build objects are not allowed"),
    ("empty", "", "the file is empty"),
    ("not a mapping", "- 1\n- 2\n", "expected a mapping of sections"),
    (
        "wrong type",
        mutate("  pose: [0.0, 0.0, 0.0]", "  pose: [0.0, zero, 0.0]"),
        "robot.pose[1]: expected a valid number",
    ),
    ("short vector", mutate("  pose: [0.0, 0.0, 0.0]", "  pose: [0.0, 0.0]"), "robot.pose"),
    (
        "negative",
        mutate("safe_distance: 0.08", "safe_distance: -0.08"),
        "tasks.obstacle_avoidance.safe_distance: expected greater than 0, found -0.08",
    ),
    ("nan", mutate("  dt: 0.05", "  dt: .nan"), "simulation.dt: expected a finite number, found nan"),
    ("inf", mutate("  duration: 20.0", "  duration: .inf"), "simulation.duration: expected a finite number"),
    ("unknown key", mutate("    gain: 10.0", "    gian: 10.0"), "unknown key 'gian'; did you mean 'gain'?"),
    ("unknown section", VALID + "extras: 1\n", "extras: unknown key 'extras'"),
    (
        "dangling task",
        mutate("        - [move_to_goal]", "        - [move_to_gaol]"),
        "supervisor.states.go.stack[1][0]: no task named 'move_to_gaol'; did you mean 'move_to_goal'?",
    ),
    ("dangling state", mutate("  initial: go", "  initial: gone"), "supervisor.initial: no state named 'gone'"),
    ("dangling obstacle", mutate("    obstacle: obstacle", "    obstacle: rock"), "no obstacle named 'rock'"),
    ("bad method", mutate("  method: nsb", "  method: nbs"), "coordination.method: expected 'nsb'"),
    ("bad task type", mutate("    type: move_to_goal", "    type: move_to_gold"), "tasks.move_to_goal"),
    (
        "detection inside safe",
        mutate("detection_distance: 0.10", "detection_distance: 0.05"),
        "expected detection_distance >= safe_distance",
    ),
]


@pytest.mark.parametrize(("label", "text", "expected"), CASES, ids=[c[0] for c in CASES])
def test_cli_validate_reports_bad_files_with_exit_2(tmp_path, label, text, expected):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    for command in (["validate", str(path)], ["run", str(path), "--out", str(tmp_path / "o"), "--quiet"]):
        res = CliRunner().invoke(main, command)
        assert res.exit_code == 2, res.output
        assert expected in res.output, res.output
        assert str(path) in res.output
        assert "Traceback" not in res.output
        assert not isinstance(res.exception, Exception) or isinstance(res.exception, SystemExit)


def test_line_numbers_point_at_the_key(tmp_path):
    text = mutate("    gain: 10.0", "    gian: 10.0")
    line = next(i for i, row in enumerate(text.splitlines(), 1) if "gian" in row)
    with pytest.raises(MissionError) as info:
        parse_mission(text, "m.yaml")
    assert any(p.line == line and "gian" in p.message for p in info.value.problems)


def test_missing_file_and_unknown_options_exit_2(tmp_path):
    res = CliRunner().invoke(main, ["run", str(tmp_path / "nope.yaml"), "--quiet"])
    assert res.exit_code == 2 and "no such file" in res.output  # noqa: PT018
    res = CliRunner().invoke(main, ["run", str(MISSIONS[0]), "--coordination", "magic"])
    assert res.exit_code == 2 and "magic" in res.output  # noqa: PT018
    res = CliRunner().invoke(
        main,
        ["run", str(MISSIONS[0]), "--solver", "nosuch", "--coordination", "hqp", "--quiet", "--out", str(tmp_path)],
    )
    assert res.exit_code == 2 and "nosuch" in res.output  # noqa: PT018


@pytest.mark.parametrize("path", MISSIONS, ids=lambda p: p.name)
def test_shipped_missions_validate(path):
    assert CliRunner().invoke(main, ["validate", str(path)]).exit_code == 0


# -- property: mutations of a valid mission never give a traceback ---------------------------------
BASE = yaml.safe_load(VALID)
JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-5, 5),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.lists(st.floats(-1, 1), max_size=4),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, (*prefix, i))


ALL_PATHS = [p for p in _paths(BASE) if p]


def _apply(doc, path, action, value):
    import copy

    doc = copy.deepcopy(doc)
    parent = doc
    for part in path[:-1]:
        parent = parent[part]
    key = path[-1]
    if action == "delete":
        if isinstance(parent, dict):
            del parent[key]
        else:
            parent.pop(key)
    elif action == "replace":
        parent[key] = value
    else:  # add an unknown key beside it
        if isinstance(parent, dict):
            parent["zz_" + str(key)] = value
    return doc


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.tuples(st.sampled_from(ALL_PATHS), st.sampled_from(["delete", "replace", "add"]), JUNK),
        min_size=1,
        max_size=3,
    )
)
def test_mutated_missions_give_a_clear_error_or_run(mutations):
    doc = BASE
    for path, action, value in mutations:
        try:
            doc = _apply(doc, path, action, value)
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation removed the parent
    text = yaml.safe_dump(doc, allow_unicode=True)
    try:
        mission = parse_mission(text, "mutated.yaml")
    except MissionError as exc:  # the property accepts a clear error
        problems = exc.problems
        assert problems
        for p in problems:
            assert p.message
            assert p.format("mutated.yaml").startswith("mutated.yaml")
        return
    # a valid mutation must also run (a short run: the first second)
    from hqp.errors import HQPError
    from hqp.sim import Simulation

    short = mission.model_copy(
        update={"simulation": mission.simulation.model_copy(update={"duration": min(1.0, mission.simulation.duration)})}
    )
    if (
        not math.isfinite(short.simulation.duration / short.simulation.dt)
        or short.simulation.duration / short.simulation.dt > 5000
    ):
        return
    with contextlib.suppress(HQPError):  # a clear error from the engine (an unknown solver name) is acceptable
        Simulation(short).run()


def test_set_overrides_a_key_and_the_summary_records_it(tmp_path):
    import json

    mission = Path(__file__).parent.parent / "missions" / "move_to_goal.yaml"
    args = ["run", str(mission), "--out", str(tmp_path), "--quiet"]
    res = CliRunner().invoke(main, [*args, "--set", "simulation.duration=2.5", "--set", "robot.pose.1=0.01"])
    assert res.exit_code == 0, res.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert (summary["duration"], summary["steps"]) == (2.5, 51)
    assert summary["overrides"] == ["simulation.duration=2.5", "robot.pose.1=0.01"]
    first = (tmp_path / "trajectory.csv").read_text().splitlines()[1].split(",")
    assert float(first[2]) == 0.01  # y of the start pose


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("simulation.duration=-1", "simulation.duration: expected greater than 0, found -1 (the value given by --set)"),
        ("robot.pose.x=1", "robot.pose is a list, which has no item 'x'"),
        ("robot.v_max.a=1", "robot.v_max is not a mapping or a list in the file"),
        ("no_equals_sign", "expected key.path=value"),
        ("tasks.obstacle_avoidance.gain=!!python/object:os.system [ls]", "tags that build objects are not allowed"),
        ("robot.colour=red", "robot.colour"),
    ],
)
def test_a_bad_override_is_named_and_exits_2(tmp_path, override, message):
    mission = Path(__file__).parent.parent / "missions" / "move_to_goal.yaml"
    res = CliRunner().invoke(main, ["run", str(mission), "--out", str(tmp_path), "--quiet", "--set", override])
    assert res.exit_code == 2
    assert message in res.output
    assert "Traceback" not in res.output
    assert not (tmp_path / "summary.json").exists()


def test_overlapping_safety_circles_and_a_start_inside_one_are_warned_not_refused(tmp_path):
    tutorial = Path(__file__).parent.parent / "docs" / "examples" / "my_mission.yaml"
    res = CliRunner().invoke(main, ["validate", str(tutorial)])
    assert res.exit_code == 0
    # the centres (0.20, -0.05) and (0.32, 0) are 13.0 cm apart, under 8 + 6 cm
    assert "the safety circles of 'obstacle' (8 cm) and 'rock' (6 cm) overlap: their centres are 13.0 cm apart" in (
        res.output
    )
    inside = tmp_path / "inside.yaml"
    inside.write_text(tutorial.read_text().replace("pose: [0.0, 0.0, 0.0]", "pose: [0.15, -0.05, 0.0]"))
    res = CliRunner().invoke(main, ["run", str(inside), "--out", str(tmp_path / "o"), "--quiet"])
    assert res.exit_code == 0, res.output
    assert "robot.pose: the robot starts 5.0 cm from 'obstacle' (world.obstacles[0]), inside its 8 cm" in res.output
    for shipped in sorted((Path(__file__).parent.parent / "missions").glob("*.yaml")):
        assert "warning" not in CliRunner().invoke(main, ["validate", str(shipped)]).output, shipped
