"""Task types and robot models are plug-ins: one module each, read by the schema, the loader and the simulator."""

import re
from pathlib import Path

import numpy as np
import pytest
from hqp.robots.models import ROBOT_MODELS

import hqp
from hqp import robots
from hqp.mission import parse_mission
from hqp.mission.reference import markdown
from hqp.mission.task_types import TASK_TYPES
from hqp.sim import Simulation

ROOT = Path(__file__).parent.parent
VALID = (ROOT / "missions" / "move_to_goal.yaml").read_text()


def with_line(text, pattern, new):
    out, n = re.subn(pattern, new, text, count=1, flags=re.M)
    assert n == 1, pattern
    return out


KEEP_HEADING = """
name: turn
robot:
  preset: khepera_ii
  control_point: {type: offset, offset: 0.02}
  pose: [0.0, 0.0, 0.0]
  v_max: 0.05
  omega_max: 2.0
tasks:
  face_north: {type: keep_heading, heading: 1.5707963267948966, gain: 2.0}
supervisor:
  initial: turn
  states:
    turn: {stack: [[face_north]]}
coordination: {method: hqp}
simulation: {dt: 0.05, duration: 5.0}
outputs: {figures: false}
"""


def test_a_task_type_added_in_one_module_runs_in_a_mission():
    # hqp/mission/task_types/keep_heading.py is the whole of it: the schema, the loader and
    # the simulator know it from the registry
    assert "keep_heading" in TASK_TYPES
    trace = Simulation(parse_mission(KEEP_HEADING)).run().robot()
    theta = np.array([p[2] for p in trace.pose])
    assert abs(theta[-1] - np.pi / 2) < 1e-3  # turned to the heading and kept it
    assert np.all(np.diff(np.abs(np.pi / 2 - theta)) <= 1e-12)  # monotonically, gain 2/s
    np.testing.assert_allclose(trace.pose[-1][:2], [0.0, 0.0], atol=1e-9)  # on the spot: u = (0, omega)


def test_every_task_type_is_on_the_reference_page_and_named_in_errors():
    page = markdown()
    for name in TASK_TYPES:
        assert f"(type: {name})" in page
    with pytest.raises(hqp.InputError) as info:
        parse_mission(with_line(VALID, r"^    type: move_to_goal$", "    type: move_to_gaol"))
    for name in TASK_TYPES:
        assert name in str(info.value)


def test_the_schema_reads_the_robot_models_registry():
    assert set(ROBOT_MODELS) == {"unicycle", "differential_drive"}
    with pytest.raises(hqp.InputError, match=r"robot\.model: expected 'unicycle' or 'differential_drive'"):
        parse_mission(with_line(VALID, r"^  model: unicycle$", "  model: tricycle"))


def test_the_khepera_as_a_differential_drive_shows_its_wheel_quantisation():
    mission = parse_mission(with_line(VALID, r"^  model: unicycle$", "  model: differential_drive"))
    sim = Simulation(mission)
    trace = sim.run().robot()
    drive = robots.khepera_ii()
    q = drive.quantization
    wheels = np.array([drive.to_wheels(c) for c in trace.command])
    units = wheels / q
    np.testing.assert_allclose(units, np.round(units), atol=1e-9)  # every wheel speed a whole number of units
    assert len(np.unique(np.round(units))) > 3  # and more than a handful of them: the robot drove
    end = np.array(trace.point[-1])
    assert np.hypot(*(end - np.array([0.40, -0.03]))) < 0.01


def test_a_motor_lag_delays_the_wheels():
    text = with_line(VALID, r"^  model: unicycle$", "  model: differential_drive\n  motor_time_constant: 0.2")
    lagged = Simulation(parse_mission(text)).run().robot()
    instant_text = with_line(VALID, r"^  model: unicycle$", "  model: differential_drive")
    instant = Simulation(parse_mission(instant_text)).run().robot()
    v_lag = np.array([c[0] for c in lagged.command[:6]])
    v_now = np.array([c[0] for c in instant.command[:6]])
    assert v_lag[0] == 0.0 < v_now[0]  # the wheels start at rest
    assert np.all(np.diff(v_lag[:4]) > 0)  # and speed up through the lag
    assert np.hypot(*(np.array(lagged.point[-1]) - [0.40, -0.03])) < 0.01


def test_a_motor_lag_needs_the_differential_drive():
    text = with_line(VALID, r"^  model: unicycle$", "  model: unicycle\n  motor_time_constant: 0.2")
    with pytest.raises(hqp.InputError, match=r"robot\.motor_time_constant: a motor lag needs robot\.model"):
        parse_mission(text)
