"""The tutorial's code runs and does what the tutorial says."""

import runpy
from pathlib import Path

import numpy as np

EXAMPLE = Path(__file__).parent.parent / "docs" / "examples" / "custom_task.py"


def test_tutorial_example_reaches_the_goal_and_keeps_the_safety_distance(capsys):
    scope = runpy.run_path(str(EXAMPLE), run_name="__main__")
    np.testing.assert_allclose(scope["final"], [0.60, 0.0], atol=1e-3)
    assert scope["closest"] > 0.08 - 5e-4
    assert "closest approach" in capsys.readouterr().out


def test_mission_tutorial_file_runs_to_its_goal():
    from itertools import groupby

    from hqp.mission import load_mission
    from hqp.sim import Simulation

    mission = load_mission(EXAMPLE.parent / "my_mission.yaml")
    trace = Simulation(mission).run().robot()
    assert [k for k, _ in groupby(trace.state)] == ["first", "pause", "second"]
    points = np.array(trace.point)
    assert np.hypot(*(points[-1] - np.array([0.40, -0.03]))) < 5e-3
    rock = np.array(mission.world.obstacles[1].center)
    assert np.hypot(*(points - rock).T).min() > 0.06 - 2e-3


def test_the_team_example_keeps_its_square_and_its_distances(capsys):
    scope = runpy.run_path(str(EXAMPLE.parent / "team_square.py"), run_name="__main__")
    np.testing.assert_allclose(scope["barycenter"], scope["GOAL"], atol=0.02)
    assert scope["formation_rms"] < 0.01
    assert scope["to_obstacle"] > 0.08 - 1e-3
    assert scope["to_robot"] > 0.06 - 1e-3
    assert "formation RMS error" in capsys.readouterr().out
