"""A geometry, a task type and a world added from outside the package, each in one file (docs/examples/hqp_windy).

The plug-in is found the way an installed one is: a ``.dist-info`` with its entry points on
the path (made here, in a temporary folder: nothing is installed), then ``hqp run`` in a
fresh process. The run is checked against a closed form: a wind the controller does not
know pushes the robot into its clearance until the set-based row, rate
:math:`\\lambda(d - \\sigma)`, balances it, at :math:`\\sigma = d - |w|/\\lambda`.
"""

import csv
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hqp.geometry import Geometry
from hqp.tasks import Clearance, PointState

PLUGIN = Path(__file__).parent.parent / "docs" / "examples" / "hqp_windy"


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """A folder like site-packages: the plug-in package and its dist-info with the entry points."""
    root = tmp_path_factory.mktemp("site")
    shutil.copytree(PLUGIN, root / "hqp_windy", ignore=shutil.ignore_patterns("*.yaml", "*.toml", "*.md"))
    info = root / "hqp_windy-0.1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: hqp-windy\nVersion: 0.1.0\n")
    (info / "entry_points.txt").write_text(
        "[hqp.task_types]\nkeep_off_wall = hqp_windy.keep_off_wall\n\n[hqp.worlds]\nwindy = hqp_windy.windy\n"
    )
    return root


def hqp(site, *args, sets=()):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])}
    command = [sys.executable, "-m", "hqp", *args, *(a for s in sets for a in ("--set", s))]
    return subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)


def final_point(out: Path) -> np.ndarray:
    with (out / "trajectory.csv").open() as f:
        last = list(csv.DictReader(f))[-1]
    x, y, theta = (float(last[k]) for k in ("x", "y", "theta"))
    return np.array([x + 0.02 * math.cos(theta), y + 0.02 * math.sin(theta)])  # the offset point, 2 cm ahead


def test_the_wall_is_a_geometry_the_obstacle_tasks_take(site):
    sys.path.insert(0, str(site))
    try:
        from hqp_windy.wall import Wall
    finally:
        sys.path.remove(str(site))
    wall = Wall((0.0, 0.0), (0.0, 2.0))
    assert isinstance(wall, Geometry)
    point = PointState(np.array([0.3, 0.07]), np.eye(2))
    rows = Clearance(geometry=wall, safe_distance=0.05, gain=2.0).rows(point)
    np.testing.assert_allclose(rows.G, [[0.0, -1.0]])  # -n^T J
    np.testing.assert_allclose(rows.h, [2.0 * (0.07 - 0.05)])  # lambda (sigma - d)


def test_the_plugins_task_type_and_world_run_a_mission(site, tmp_path):
    mission = PLUGIN / "mission.yaml"
    assert hqp(site, "validate", str(mission)).returncode == 0
    done = hqp(site, "run", str(mission), "--out", str(tmp_path / "windy"), "--quiet")
    assert done.returncode == 0, done.stderr
    end = final_point(tmp_path / "windy")
    d, wind, gain = 0.05, 0.05, 2.0
    assert end[1] == pytest.approx(d - wind / gain, abs=1e-3)  # pushed in to where the row balances the wind
    assert end[0] == pytest.approx(1.0, abs=2e-3)  # and at the goal along the wall
    summary = json.loads((tmp_path / "windy" / "summary.json").read_text())
    assert summary["steps"] == 401
    assert summary["stopped"] is None
    # without wind the row holds the bound itself
    calm = hqp(
        site, "run", str(mission), "--out", str(tmp_path / "calm"), "--quiet", sets=["simulation.options.wind=[0, 0]"]
    )
    assert calm.returncode == 0, calm.stderr
    assert final_point(tmp_path / "calm")[1] == pytest.approx(d, abs=1e-3)


def test_without_the_plugin_its_names_are_unknown_and_said_so(tmp_path):
    done = hqp(tmp_path, "validate", str(PLUGIN / "mission.yaml"))  # an empty folder on the path: no plug-in
    assert done.returncode == 2
    assert "keep_off_wall" in done.stderr
    assert "Traceback" not in done.stderr


def test_a_world_option_it_does_not_take_is_refused(site):
    done = hqp(site, "validate", str(PLUGIN / "mission.yaml"), sets=["simulation.options.gust=1"])
    assert done.returncode == 2
    assert "options.gust" in done.stderr
    assert "Traceback" not in done.stderr
