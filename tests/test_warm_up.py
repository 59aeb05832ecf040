"""The loop's warm-up (hqp.sim.loop): a spare control stepped before the first timed step changes nothing of the run.

The spare is built as the run's control and stepped on the run's first sensing. If it
shared any state with the run's control (a supervisor, a task that moves, a hysteresis,
a back-end's warm start, the world's random draws), the run would differ from the same
run without the warm-up. Each mission below is run both ways and compared exactly.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from hqp.cli import main
from hqp.mission import load_mission, parse_mission
from hqp.sim import Simulation

MISSIONS = Path(__file__).parent.parent / "missions"

CASES = [
    ("move_to_goal.yaml", None, []),  # the paper's: the obstacle's hysteresis
    ("move_to_goal.yaml", "hqp", []),  # DAQP's workspaces, the compiled cascade
    ("kick_to_goal.yaml", None, ["simulation.duration=6"]),  # the supervisor, a moving goal, noisy vision
    ("formation.yaml", None, ["simulation.duration=4"]),  # a team, one hierarchy
    ("flock.yaml", None, ["simulation.duration=3", "coordination.solving=decentralised"]),  # a hierarchy a robot
    ("irsim_solo.yaml", None, ["simulation.duration=3"]),  # an IR-SIM world's robot and its lidar
]


@pytest.mark.parametrize(("name", "coordination", "overrides"), CASES, ids=[f"{c[0]}-{c[1]}" for c in CASES])
def test_the_warm_up_changes_nothing_of_the_run(name, coordination, overrides):
    mission = load_mission(MISSIONS / name, overrides)
    warm = Simulation(mission, coordination=coordination)
    cold = Simulation(mission, coordination=coordination, warm_up=False)
    a, b = warm.run(), cold.run()
    assert a.warm_up_time > 0.0
    assert b.warm_up_time == 0.0
    assert len(a.t) == len(b.t) > 10
    for field in ("pose", "point", "command", "ball"):
        np.testing.assert_array_equal(np.array(getattr(a, field)), np.array(getattr(b, field)), err_msg=field)
    assert (a.state, a.active, a.kicks, a.recoveries, a.failures) == (
        b.state,
        b.active,
        b.kicks,
        b.recoveries,
        b.failures,
    )


#: move_to_goal with a chain of states whose transitions hold at once: each step moves one state on, so a
#: warm-up that stepped the run's own supervisor would start the run further down the chain
CHAIN = """
  initial: a
  states:
    a: {stack: [[obstacle_avoidance], [move_to_goal]]}
    b: {stack: [[obstacle_avoidance], [move_to_goal]]}
    c: {stack: [[obstacle_avoidance], [move_to_goal]]}
  transitions:
    - {from: a, to: b, when: {not: {timer: 1.0}}}
    - {from: b, to: c, when: {not: {timer: 1.0}}}
"""


def test_the_warm_up_steps_a_supervisor_of_its_own():
    text = (MISSIONS / "move_to_goal.yaml").read_text()
    head, rest = text.split("supervisor:\n", 1)
    mission = parse_mission(head + "supervisor:" + CHAIN + "\nsimulation:" + rest.split("simulation:", 1)[1])
    trace = Simulation(mission).run()
    assert trace.warm_up_time > 0.0
    assert trace.state[:3] == ["b", "c", "c"]  # as without a warm-up: one transition a step, from a


def test_the_warm_up_is_timed_and_said_in_the_summary(tmp_path):
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["run", str(MISSIONS / "move_to_goal.yaml"), "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    timing = json.loads((out / "summary.json").read_text())["timing"]
    # a spare control's construction and its steps: more than nothing, within the run's wall time
    assert 0.0 < timing["warm_up_time"] < timing["wall_time"]


def test_no_garbage_collection_runs_inside_a_control_step():
    """The collector, made to run every 5 allocations, runs between the steps and never inside one."""
    import gc
    import inspect

    from hqp.sim.control import MissionControl

    step_code = MissionControl.step.__code__
    inside: list[bool] = []

    def callback(phase: str, info: dict) -> None:
        if phase == "start":
            frame = inspect.currentframe()
            while frame is not None and frame.f_code is not step_code:
                frame = frame.f_back
            inside.append(frame is not None)

    threshold = gc.get_threshold()
    gc.set_threshold(5)
    gc.callbacks.append(callback)
    try:
        # without the warm-up: its spare's steps, untimed, let the collector run
        Simulation(load_mission(MISSIONS / "move_to_goal.yaml", ["simulation.duration=5"]), warm_up=False).run()
    finally:
        gc.callbacks.remove(callback)
        gc.set_threshold(*threshold)
    assert len(inside) > 100  # the collector ran, often
    assert not any(inside)
    assert gc.isenabled()  # and the run left it on


def test_the_objects_from_before_a_run_are_frozen_for_it_and_only_for_it():
    """During the run a collection leaves the process's older objects alone; after it they are collected again."""
    import gc

    frozen: list[int] = []

    def callback(phase: str, info: dict) -> None:
        if phase == "start":
            frozen.append(gc.get_freeze_count())

    threshold = gc.get_threshold()
    gc.set_threshold(5)
    gc.callbacks.append(callback)
    try:
        before = len(gc.get_objects())
        Simulation(load_mission(MISSIONS / "move_to_goal.yaml", ["simulation.duration=2"]), warm_up=False).run()
    finally:
        gc.callbacks.remove(callback)
        gc.set_threshold(*threshold)
    assert max(frozen) >= before // 2  # the collector ran in the loop with the older objects frozen
    assert gc.get_freeze_count() == 0  # and none is left frozen


def test_a_freeze_made_by_the_caller_is_left_to_the_caller():
    import gc

    gc.freeze()
    try:
        mine = gc.get_freeze_count()
        Simulation(load_mission(MISSIONS / "move_to_goal.yaml", ["simulation.duration=1"])).run()
        assert gc.get_freeze_count() > mine // 2  # still frozen (less what was freed meanwhile)
    finally:
        gc.unfreeze()


def test_a_large_team_is_not_warmed_up():
    """Beyond WARM_UP_ROBOTS robots the first step is a step like the others: no spare is built, and the run says 0."""
    from hqp.bench.mission_scaling import flock_overrides
    from hqp.sim.loop import WARM_UP_ROBOTS

    large = load_mission(MISSIONS / "flock.yaml", flock_overrides(WARM_UP_ROBOTS + 14, "central", 0.1))
    assert Simulation(large).run().warm_up_time == 0.0
    small = load_mission(MISSIONS / "flock.yaml", flock_overrides(WARM_UP_ROBOTS - 14, "central", 0.1))
    assert Simulation(small).run().warm_up_time > 0.0
