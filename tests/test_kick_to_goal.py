"""The paper's kick-to-goal mission: it scores in most seeds, sometimes with a second kick (Figs. 14-17)."""

from pathlib import Path

import numpy as np
import pytest

from hqp.mission import load_mission
from hqp.sim import Simulation
from hqp.sim.summary import summarize

MISSION = Path(__file__).parent.parent / "missions" / "kick_to_goal.yaml"
SEEDS = range(20)
#: required share of seeds that score and end at rest (measured here: 14 of 20)
REQUIRED = 0.6


@pytest.fixture(scope="module")
def batch():
    mission = load_mission(MISSION)
    out = []
    for seed in SEEDS:
        trace = Simulation(mission, seed=seed).run()
        out.append((trace.robot(), summarize(mission, trace, "nsb", None, seed)["result"]))
    return mission, out


def _fulfilled(mission, trace):
    """From the trace alone: the ball in the goal mouth, the robot at rest in hold_rest_position."""
    g, f = mission.world.goal, mission.world.field
    bx, by = trace.ball[-1]
    in_goal = bx >= f.x_max - mission.world.ball.radius - 1e-9 and abs(by - g.center[1]) <= g.width / 2
    at_rest = np.hypot(*(trace.point[-1] - np.array(mission.world.rest))) < 0.02
    return bool(in_goal and at_rest and trace.state[-1] == "hold_rest_position")


def test_scores_in_most_seeds_sometimes_with_a_second_kick(batch):
    mission, runs = batch
    success = [_fulfilled(mission, t) for t, _ in runs]
    assert np.mean(success) >= REQUIRED, f"fulfilled in {sum(success)} of {len(runs)} seeds"
    assert any(ok and len(t.kicks) >= 2 for ok, (t, _) in zip(success, runs)), "no run needed a second kick"
    assert any(ok and len(t.kicks) == 1 for ok, (t, _) in zip(success, runs))
    # the summary agrees with the trace
    assert success == [r["scored"] and r["goal_reached"] for _, r in runs]


def test_the_papers_states_in_the_papers_order(batch):
    _, runs = batch
    trace = next(t for t, r in runs if r["scored"])
    seen = list(dict.fromkeys(trace.state))
    assert seen == ["prepare_kick", "execute_kick", "wait", "hold_rest_position"]
    assert trace.state[-1] == "hold_rest_position"
    # in execute_kick the only active task is the kick; elsewhere move-to-goal is in the stack
    assert {a for s, a in zip(trace.state, trace.active) if s == "execute_kick"} == {"execute_kick"}


def test_saturations_hold_in_every_run(batch):
    _, runs = batch
    for trace, _ in runs:
        cmd = np.array(trace.command)
        assert np.all(np.abs(cmd[:, 0]) <= 0.23 * (1 + 1e-12))
        assert np.all(np.abs(cmd[:, 1]) <= np.radians(100) * (1 + 1e-12))


def test_ball_in_goal_stays_in_the_mouth(batch):
    mission, runs = batch
    g = mission.world.goal
    for trace, result in runs:
        if result["scored"]:
            bx, by = trace.ball[-1]
            assert bx >= mission.world.field.x_max - mission.world.ball.radius - 1e-9
            assert abs(by - g.center[1]) <= g.width / 2
