"""The paper's kick-to-goal mission: it scores in most seeds, sometimes with a second kick (Figs. 14-17)."""

from pathlib import Path

import numpy as np
import pytest

from hqp.mission import load_mission
from hqp.sim import Simulation
from hqp.sim.outputs import summarize

MISSION = Path(__file__).parent.parent / "missions" / "kick_to_goal.yaml"
SEEDS = range(20)
#: required share of seeds that score and end at rest (measured here: 15 of 20)
REQUIRED = 0.6


@pytest.fixture(scope="module")
def batch():
    mission = load_mission(MISSION)
    out = []
    for seed in SEEDS:
        trace = Simulation(mission, seed=seed).run()
        out.append((trace, summarize(mission, trace, "nsb", None, seed)["result"]))
    return mission, out


def test_scores_in_most_seeds_sometimes_with_a_second_kick(batch):
    _, runs = batch
    success = [r["scored"] and r["goal_reached"] for _, r in runs]
    assert np.mean(success) >= REQUIRED, f"scored in {sum(success)} of {len(runs)} seeds"
    assert any(r["scored"] and r["kicks"] >= 2 for _, r in runs), "no run needed a second kick"
    assert any(r["scored"] and r["kicks"] == 1 for _, r in runs)


def test_the_papers_states_in_the_papers_order(batch):
    _, runs = batch
    trace = next(t for t, r in runs if r["scored"])
    seen = list(dict.fromkeys(trace.state))
    assert seen == ["prepare_kick", "execute_kick", "wait", "hold_rest_position"]
    assert trace.state[-1] == "hold_rest_position"
    # in execute_kick the only active task is the kick; elsewhere move-to-goal is in the stack
    assert {a for s, a in zip(trace.state, trace.active) if s == "execute_kick"} == {"execute_kick"}


def test_robot_ends_at_the_rest_position_and_saturations_hold(batch):
    mission, runs = batch
    rest = np.array(mission.world.rest)
    for trace, result in runs:
        cmd = np.array(trace.command)
        assert np.all(np.abs(cmd[:, 0]) <= 0.23 * (1 + 1e-12))
        assert np.all(np.abs(cmd[:, 1]) <= np.radians(100) * (1 + 1e-12))
        if result["scored"]:
            assert np.hypot(*(trace.point[-1] - rest)) < 0.02


def test_ball_in_goal_stays_in_the_mouth(batch):
    mission, runs = batch
    g = mission.world.goal
    for trace, result in runs:
        if result["scored"]:
            bx, by = trace.ball[-1]
            assert bx >= mission.world.field.x_max - mission.world.ball.radius - 1e-9
            assert abs(by - g.center[1]) <= g.width / 2
