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
