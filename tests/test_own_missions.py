"""Our own missions: a cluttered corridor on wheel-speed control (hqp, set-based obstacles), a patrol."""

from itertools import groupby
from pathlib import Path

import numpy as np
import pytest

from hqp import robots
from hqp.mission import load_mission
from hqp.sim import Simulation

MISSIONS = Path(__file__).parent.parent / "missions"


def test_corridor_is_crossed_with_every_clearance_and_the_wheel_limit_held():
    mission = load_mission(MISSIONS / "corridor.yaml")
    sim = Simulation(mission)
    trace = sim.run().robot()
    points = np.array(trace.point)
    assert np.hypot(*(points[-1] - np.array(mission.tasks["move_to_goal"].target))) < 5e-3
    for o in mission.world.obstacles:
        # set-based rows: the distance never goes below d (up to the first-order discretisation)
        assert np.hypot(*(points - np.array(o.center)).T).min() > 0.08 - 5e-4, o.name
    f = mission.world.field
    assert np.all(points[:, 1] >= f.y_min + 0.04 - 5e-4)
    assert np.all(points[:, 1] <= f.y_max - 0.04 + 5e-4)
    # the applied (v, omega) come from wheel speeds within their limit
    wheels = np.array([sim.drive.to_wheels(c) for c in trace.command])
    assert np.all(np.abs(wheels) <= mission.robot.wheel_speed_max * (1 + 1e-9))
    assert isinstance(sim.cp, robots.WheelSpeeds)


def test_patrol_cycles_through_its_waypoints_around_the_pillar():
    mission = load_mission(MISSIONS / "patrol.yaml")
    trace = Simulation(mission).run().robot()
    states = [k for k, _ in groupby(trace.state)]
    assert states[:7] == ["go_a", "at_a", "go_b", "at_b", "go_c", "at_c", "go_a"]
    pillar = np.array(mission.world.obstacles[0].center)
    assert np.hypot(*(np.array(trace.point) - pillar).T).min() > 0.10 - 5e-4
    # each pause lasts the timer's 1 s (20 steps of 50 ms, entered and left on step boundaries)
    pauses = [len(list(g)) for k, g in groupby(trace.state) if k.startswith("at_")]
    assert all(n == 20 for n in pauses[:-1])


# every back-end the docs list; HiGHS misses most of corridor's QPs (its active-set QP loops on
# their nearly singular Hessians) and recovery answers them, which is why its run is the slow one
CORRIDOR_BACKENDS = ["proxqp", "osqp", "quadprog", "clarabel", "piqp", "highs", "daqp_hierarchical"]


@pytest.mark.slow
def test_corridor_finishes_under_every_backend_and_ends_where_daqp_ends():
    mission = load_mission(MISSIONS / "corridor.yaml")
    ref = Simulation(mission, solver="daqp").run().robot()
    end = np.array(ref.point[-1])
    for solver in CORRIDOR_BACKENDS:
        trace = Simulation(mission, solver=solver).run().robot()
        assert len(trace.t) == len(ref.t), solver  # the whole run: no step refused
        assert not trace.failures, solver
        assert np.hypot(*(np.array(trace.point[-1]) - end)) < 2e-3, solver  # within millimetres
        clearance = [np.hypot(*(np.array(trace.point) - np.asarray(o.center)).T).min() for o in mission.world.obstacles]
        assert min(clearance) > 0.08 - 1e-3, solver
