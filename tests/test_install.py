"""The lean core: the engine imports no CLI, YAML, schema or plotting library; the command says what it needs."""

import subprocess
import sys

from hqp.entry import MISSIONS_EXTRA


def run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)


def test_the_engine_and_its_tasks_import_none_of_the_missions_extra():
    # a controller in a robot's stack: solve, tasks, robots; nothing of the command's
    res = run(
        "import sys, hqp, hqp.tasks, robots\n"
        "hqp.solve([hqp.Level(A=[[1.0, 0.0]], b=[1.0])], method='hqp')\n"
        f"print(sorted(m for m in {MISSIONS_EXTRA!r} if m in sys.modules))"
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


def test_without_the_missions_extra_the_command_says_what_to_install():
    for missing in MISSIONS_EXTRA:
        # None in sys.modules makes the import fail as if the package were not installed
        res = run(f"import sys; sys.modules[{missing!r}] = None\nfrom hqp.entry import main; main()")
        assert res.returncode == 2, (missing, res.stderr)
        assert f"({missing} is not installed): pip install 'hqp-control[missions]'" in res.stderr
        assert "Traceback" not in res.stderr


def test_without_the_logs_extra_log_mcap_says_what_to_install(tmp_path):
    from pathlib import Path

    mission = Path(__file__).parent.parent / "missions" / "move_to_goal.yaml"
    res = run(
        "import sys; sys.modules['mcap'] = None\n"
        "from hqp.cli import main\n"
        f"main(['run', {str(mission)!r}, '--out', {str(tmp_path)!r}, '--quiet', '--log', 'mcap'])"
    )
    assert res.returncode == 2, res.stderr
    assert "--log mcap needs the 'logs' extra: pip install 'hqp-control[logs]'" in res.stderr
    assert "Traceback" not in res.stderr
    assert (tmp_path / "trajectory.csv").exists()  # the run itself is kept
    assert not (tmp_path / "run.mcap").exists()


def test_the_robot_models_install_as_hqp_robots_and_no_top_level_robots(tmp_path):
    # another distribution ("robots" on PyPI) owns the top-level name: ours is hqp.robots,
    # from the repository's robots/ folder; outside the checkout there is no `robots` of ours
    res = subprocess.run(
        [
            sys.executable,
            "-c",
            "import importlib.util, pathlib\nfrom hqp import robots\n"
            "print(pathlib.Path(robots.__file__).parent.name, importlib.util.find_spec('robots') is None)",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["robots", "True"]


def test_the_package_list_names_every_package_folder():
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    config = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]
    folders = {".".join(p.parent.relative_to(root).parts) for p in (root / "hqp").rglob("__init__.py")}
    folders.add("hqp.robots")  # robots/, mapped
    assert set(config["packages"]) == folders
    assert config["package-dir"] == {"hqp.robots": "robots"}


def test_a_small_hqp_solve_imports_no_sparse_machinery():
    # the sparse cascade is for large teams: a 2-variable solve (first use) must not pay its imports
    res = run(
        "import sys, hqp\n"
        "hqp.solve([hqp.Level(A=[[1.0, 0.0]], b=[1.0])], method='hqp')\n"
        "print(sorted(m for m in ('qpsolvers', 'piqp', 'clarabel') if m in sys.modules))"
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


def test_a_teams_neighbour_search_is_imported_with_its_control_not_in_its_first_step():
    # scipy.spatial takes 170 ms to import: in the first step it was a 100-robot flock's whole first step
    code = (
        "import sys\n"
        "from hqp.mission import load_mission\n"
        "from hqp.sim import simulation_for\n"
        "sim = simulation_for(load_mission(sys.argv[1], sys.argv[2:]))\n"
        "before = 'scipy.spatial' in sys.modules\n"
        "sim.run()\n"
        "print(before, 'scipy.spatial' in sys.modules)"
    )

    def loaded(*args: str) -> str:
        res = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, res.stderr
        return res.stdout.strip()

    decentralised = ("coordination.solving=decentralised", "simulation.duration=0.1")
    assert loaded("missions/flock.yaml", *decentralised) == "True True"  # made with the control
    assert loaded("missions/flock.yaml", "simulation.duration=0.1") == "False False"  # central, 10 robots: all pairs
    central = ("team.pattern.size=100", "tasks.compact.variance=0.2", "simulation.duration=0.1")
    assert loaded("missions/flock.yaml", *central) == "True True"  # central, 100 robots: its controller's
    assert loaded("missions/move_to_goal.yaml", "simulation.duration=0.1") == "False False"  # one robot


def test_a_controller_loads_at_construction_what_its_first_solve_would_load():
    # a 100-robot team's controller: the sparse back-ends (qpsolvers, 100-200 ms) and the BLAS thread
    # limit's view of the libraries were imported in the first step; a 2-input controller loads neither
    res = run(
        "import sys, numpy as np\n"
        "import hqp\n"
        "from hqp.tasks import Barycenter, RobotClearance, TeamState\n"
        "loaded = lambda: sorted(m for m in ('qpsolvers', 'scipy.spatial', 'threadpoolctl') if m in sys.modules)\n"
        "small = hqp.Controller([hqp.tasks.MoveToGoal(goal=[1.0, 0.0])], lb=-np.ones(2), ub=np.ones(2))\n"
        "print(loaded())\n"
        "N = 100\n"
        "stack = [RobotClearance(safe_distance=0.1, detection_distance=0.3), Barycenter(goal=[0.0, 0.0])]\n"
        "team = hqp.Controller(stack, lb=-np.ones(2 * N), ub=np.ones(2 * N))\n"
        "print(loaded())\n"
        "before = set(sys.modules)\n"
        "grid = 0.2 * np.stack(np.meshgrid(np.arange(10.0), np.arange(10.0)), -1).reshape(-1, 2)\n"
        "sol = team.solve(TeamState.holonomic(grid))\n"
        "print(sorted(m for m in set(sys.modules) - before if m.split('.')[0] in ('qpsolvers', 'threadpoolctl')\n"
        "             or m.startswith('scipy.spatial')))\n"
        "print(sol.cascade)"
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.split("\n")[:4] == ["[]", "['qpsolvers', 'scipy.spatial', 'threadpoolctl']", "[]", "sparse"]
