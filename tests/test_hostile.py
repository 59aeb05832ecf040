"""Hostile edges: every one ends with a message and exit 2, or a correct run; never a hang, a traceback, a NaN.

Each mission-file case is given to ``hqp validate`` and to ``hqp run``: both refuse it, with
the same problem (``hqp validate`` runs every check ``hqp run`` runs before its first step,
IR-SIM worlds included). Cases that could hang or eat memory run in a fresh process under a
time and a memory limit.
"""

import functools
import json
import os
import re
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import hqp
from hqp.cli import main
from hqp.sim.control import finite_commands

ROOT = Path(__file__).parent.parent
MOVE = ROOT / "missions" / "move_to_goal.yaml"
FORMATION = ROOT / "missions" / "formation.yaml"
OBSTACLES_WORLD = (ROOT / "missions" / "irsim" / "obstacles.yaml").read_text()
BUILTIN = """
name: hostile
simulation: {engine: irsim, world: world.yaml, duration: 2.0}
controller: {sensing: world}
"""
#: a message that names the file (and a line, where the file has one) and a key path, as every refusal does
MESSAGE = re.compile(r"error: \S+?(:\d+)?: [\w.\[\]]+: ")


def refused_alike(path: Path, tmp_path: Path, sets: tuple[str, ...] = (), key: str = "") -> str:
    """``hqp validate`` and ``hqp run`` both exit 2 with the same first problem; that problem."""
    over = [a for s in sets for a in ("--set", s)]
    check = CliRunner().invoke(main, ["validate", str(path), *over])
    run = CliRunner().invoke(main, ["run", str(path), *over, "--out", str(tmp_path / "out"), "--quiet"])
    for res in (check, run):
        assert res.exit_code == 2, res.output
        assert isinstance(res.exception, SystemExit), res.exception  # a message, not a traceback
        assert "Traceback" not in res.output
    first = next(line for line in check.output.splitlines() if line.strip())
    assert first in run.output  # the same problem, found the same way
    if not first.startswith("error:"):
        first = "error: " + first
    assert MESSAGE.match(first), first
    assert key in first, first
    return first


def world_mission(tmp_path: Path, world: str, mission: str = BUILTIN) -> Path:
    (tmp_path / "world.yaml").write_text(world)
    path = tmp_path / "mission.yaml"
    path.write_text(mission)
    return path


# -- loops bounded by work -------------------------------------------------------------------------
def limited(args: list[str], seconds: float = 15, megabytes: int = 600) -> subprocess.CompletedProcess:
    """``python -m hqp ARGS`` under a wall-clock and an address-space limit."""

    def limits():
        cap = megabytes * 2**20 * 4  # address space, not resident memory: numpy's and BLAS's reservations
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))

    return subprocess.run(
        [sys.executable, "-m", "hqp", *args], capture_output=True, text=True, timeout=seconds, preexec_fn=limits
    )


def test_a_vision_period_far_below_the_step_is_refused_before_it_can_loop(tmp_path):
    first = refused_alike(MOVE, tmp_path, ("simulation.sensors.period=1e-9",), key="simulation")
    assert "at most 100 vision frames" in first
    done = limited(["run", str(MOVE), "--set", "simulation.sensors.period=1e-9", "--out", str(tmp_path / "o")])
    assert done.returncode == 2


def test_a_name_of_900_kb_is_refused_at_once(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text(MOVE.read_text().replace("name: move_to_goal", "name: " + "x" * 900_000, 1))
    done = limited(["validate", str(path)])
    assert done.returncode == 2
    assert "at most 100 characters" in done.stderr


def test_an_irsim_world_of_20000_circles_is_refused_before_irsim_reads_it(tmp_path):
    world = OBSTACLES_WORLD.split("obstacle:")[0] + (
        "obstacle:\n  - number: 20000\n    distribution: {name: 'manual'}\n    shape: {name: 'circle', radius: 0.1}\n"
        "    state: [5, 5, 0]\n"
    )
    path = world_mission(tmp_path, world)
    first = refused_alike(path, tmp_path, key="simulation.world")
    assert "20000 obstacles, more than the 2000" in first


def test_a_world_file_of_20_mb_is_refused(tmp_path):
    path = world_mission(tmp_path, OBSTACLES_WORLD + "\n" + "#" * 20_000_000 + "\n")
    assert "limited to 1 MB" in refused_alike(path, tmp_path, key="simulation.world")


def test_an_irsim_duration_of_1e9_is_refused_not_run(tmp_path):
    path = world_mission(tmp_path, OBSTACLES_WORLD, BUILTIN.replace("duration: 2.0", "duration: 1.0e9"))
    assert "magnitude at most 1e+06" in refused_alike(path, tmp_path, key="simulation.duration")
    # within the numbers' bound, more steps than a run may have: the world's step makes them
    path = world_mission(
        tmp_path,
        OBSTACLES_WORLD.replace("step_time: 0.1", "step_time: 0.0001"),
        BUILTIN.replace("duration: 2.0", "duration: 1000.0"),
    )
    assert "more than 1e+06" in refused_alike(path, tmp_path, key="simulation.world")


def test_more_workers_than_cores_run_as_many_as_the_cores_and_say_so(tmp_path):
    res = CliRunner().invoke(
        main,
        [
            "sweep",
            str(MOVE),
            "--seeds",
            "0:2",
            "--workers",
            "64",
            "--set",
            "simulation.duration=0.5",
            "--out",
            str(tmp_path),
            "--quiet",
        ],
    )
    assert res.exit_code == 0, res.output
    assert f"this machine has {os.cpu_count()} cores" in res.output


# -- no NaN reaches a robot ------------------------------------------------------------------------
def test_a_gain_of_1e308_is_refused_not_turned_into_full_speed(tmp_path):
    first = refused_alike(FORMATION, tmp_path, ("tasks.barycenter.gain=1e308",), key="tasks.barycenter.gain")
    assert "magnitude at most 1e+06" in first


def test_a_command_that_is_not_finite_is_a_failed_step_never_a_command():
    with pytest.raises(hqp.SolverError, match=r"robot 'r2': its command \[nan, 0.0\] is not finite"):
        finite_commands([np.array([0.1, 0.0]), np.array([np.nan, 0.0])], ["r1", "r2"])
    commands = [np.array([0.1, 0.2])]
    assert finite_commands(commands, ["r1"]) is commands


def test_rows_of_1e154_are_refused_not_answered_with_zeros():
    A = 1e154 * np.eye(2)
    for method in ("strict", "nsb", "weighted", "hqp"):
        with pytest.raises(hqp.InputError, match="scale the level's rows"):
            hqp.solve([hqp.Level(A=A, b=A @ [0.5, 0.5])], method=method)


# -- every error a message -------------------------------------------------------------------------
def test_a_world_path_that_escapes_the_missions_folder_is_refused(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text(BUILTIN.replace("world: world.yaml", "world: ../../../../etc/passwd"))
    assert "must stay inside the mission's folder" in refused_alike(path, tmp_path, key="simulation.world")


@pytest.mark.parametrize(
    ("world", "says"),
    [
        (MOVE.read_text(), "not an IR-SIM world: sections"),  # a mission file, not a world
        ("", "not an IR-SIM world"),
        ("- 1\n- 2\n", "not an IR-SIM world"),
        ("world: {step_time: 0\n", "not valid YAML"),
        (OBSTACLES_WORLD.replace("step_time: 0.1", "step_time: 0"), "world.step_time: expected a number > 0"),
        (OBSTACLES_WORLD.replace("step_time: 0.1", "step_time: -0.1"), "world.step_time: expected a number > 0"),
        (OBSTACLES_WORLD.split("robot:")[0], "the world has no robot"),
    ],
    ids=["a-mission-file", "empty", "a-list", "garbage", "step-0", "step-negative", "no-robot"],
)
def test_a_world_irsim_cannot_use_is_refused_with_its_reason(tmp_path, world, says):
    assert says in refused_alike(world_mission(tmp_path, world), tmp_path, key="simulation.world")


def test_lidar_sensing_without_a_lidar_is_refused_at_load(tmp_path):
    world = (
        OBSTACLES_WORLD.split("    sensors:")[0]
        + "\nobstacle:\n  - shape: {name: 'circle', radius: 0.5}\n    state: [4, 5.1, 0]\n"
    )
    path = world_mission(tmp_path, world, BUILTIN.replace("sensing: world", "sensing: lidar"))
    assert "no robot of the world carries a lidar2d" in refused_alike(path, tmp_path, key="controller.sensing")


def test_an_irsim_duration_that_is_not_whole_steps_is_refused(tmp_path):
    path = world_mission(tmp_path, OBSTACLES_WORLD, BUILTIN.replace("duration: 2.0", "duration: 2.05"))
    assert "not a whole number of the world's 0.1 s steps" in refused_alike(path, tmp_path)


def test_an_integer_of_5000_digits_is_a_message(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text(
        MOVE.read_text().replace("seed: 0", "seed: " + "9" * 5000)
        if "seed: 0" in MOVE.read_text()
        else MOVE.read_text() + "\nextra: " + "9" * 5000 + "\n"
    )
    res = CliRunner().invoke(main, ["validate", str(path)])
    assert res.exit_code == 2
    assert "4300 digits" in res.output


@pytest.mark.parametrize("where", ["a-file", "proc"])
def test_an_out_that_cannot_be_a_folder_is_a_message(tmp_path, where):
    blocker = tmp_path / "file"
    blocker.write_text("")
    out = blocker / "sub" if where == "a-file" else Path("/proc/1/hqp-out")
    res = CliRunner().invoke(main, ["run", str(MOVE), "--out", str(out), "--quiet"])
    assert res.exit_code == 2, res.output
    assert f"--out {out}: cannot make the folder" in res.output
    assert not isinstance(res.exception, (OSError, TypeError))


def test_a_trajectory_csv_that_is_a_folder_is_a_message(tmp_path):
    (tmp_path / "trajectory.csv").mkdir()
    res = CliRunner().invoke(main, ["run", str(MOVE), "--out", str(tmp_path), "--quiet"])
    assert res.exit_code == 2
    assert "trajectory.csv is a folder" in res.output


def test_a_full_disk_stops_the_run_keeps_whole_steps_and_says_what_was_kept(tmp_path):
    # RLIMIT_FSIZE: every write past 20 kB fails (EFBIG), as on a full disk (ENOSPC) - the same OSError path
    def small_files():
        import signal

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "hqp", "run", str(MOVE), "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=60,
        preexec_fn=small_files,
    )
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    text = (out / "trajectory.csv").read_text()
    assert text.endswith("\n")
    rows = text.splitlines()
    assert all(len(r.split(",")) == len(rows[0].split(",")) for r in rows)  # every line whole
    summary = json.loads((out / "summary.json").read_text())  # small: written whole
    assert summary["stopped"].startswith("failed writing")
    assert summary["steps"] >= len(rows) - 1  # the trace has the steps the file could not take too


# -- outputs one run's, whole ----------------------------------------------------------------------
def test_a_reused_out_keeps_nothing_of_the_previous_run(tmp_path):
    runner = CliRunner()
    assert runner.invoke(main, ["run", str(MOVE), "--out", str(tmp_path), "--quiet", "--log", "mcap"]).exit_code == 0
    assert (tmp_path / "run.mcap").exists()
    res = runner.invoke(main, ["run", str(MOVE), "--out", str(tmp_path), "--set", "outputs.figures=false"])
    assert res.exit_code == 0, res.output
    assert not (tmp_path / "run.mcap").exists()
    assert not (tmp_path / "figure.png").exists()
    assert "the previous run's" in res.output


def test_a_second_command_on_a_folder_being_written_is_refused_naming_the_first(tmp_path):
    import fcntl

    lock = tmp_path / ".hqp.lock"
    with lock.open("w") as held:  # another hqp writing there
        fcntl.flock(held, fcntl.LOCK_EX)
        held.write("4242")
        held.flush()
        res = CliRunner().invoke(main, ["run", str(MOVE), "--out", str(tmp_path), "--quiet"])
    assert res.exit_code == 2
    assert "another hqp command (pid 4242) is writing there" in res.output


# -- names and cross-references ------------------------------------------------------------------
def mutated(tmp_path: Path, old: str, new: str, source: Path = MOVE) -> Path:
    text = source.read_text()
    assert old in text, old
    path = tmp_path / "m.yaml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    ("old", "new", "says"),
    [
        ("    - name: obstacle\n", "    - name: 'obstacle '\n", "expected a name without spaces"),
        ("    - name: obstacle\n", "    - name: ''\n", "an empty one"),
        ("    - name: obstacle\n", '    - name: "obst\\0acle"\n', "printable"),
        ("name: move_to_goal", "name: '   '", "expected a name"),
        ("    move_to_goal: 0.4\n", '    move_to_goal: 0.4\n    "move_to_goal": 1.0\n', "duplicate key"),
    ],
    ids=["trailing-space", "empty", "nul", "blank-mission-name", "same-key-twice"],
)
def test_names_that_are_not_names_are_refused(tmp_path, old, new, says):
    assert says in refused_alike(mutated(tmp_path, old, new), tmp_path)


def test_two_names_that_are_one_in_unicode_are_refused_not_merged(tmp_path):
    two = (
        "  caf\u00e9: {type: move_to_goal, target: [0.1, 0.1], gain: 1.0}\n"
        "  cafe\u0301: {type: move_to_goal, target: [0.2, 0.1], gain: 1.0}\n"
    )
    path = mutated(tmp_path, "  move_to_goal:\n", two + "  move_to_goal:\n")
    assert "are the same name" in refused_alike(path, tmp_path, key="tasks")


def test_a_task_twice_in_a_stack_is_refused(tmp_path):
    text = MOVE.read_text()
    stack = re.search(r"stack: \[\[(\w+)\]", text) or re.search(r"- \[(\w+)\]", text)
    assert stack is not None
    path = tmp_path / "m.yaml"
    path.write_text(text.replace(f"[{stack.group(1)}]", f"[{stack.group(1)}, {stack.group(1)}]", 1))
    assert "is in this stack already" in refused_alike(path, tmp_path, key="supervisor.states")


def test_duplicate_obstacle_names_are_refused(tmp_path):
    text = (ROOT / "missions" / "corridor.yaml").read_text()
    names = re.findall(r"\{name: (\w+),", text)
    assert len(names) >= 2
    path = tmp_path / "m.yaml"
    path.write_text(text.replace(f"name: {names[1]},", f"name: {names[0]},", 1))
    assert f"duplicate obstacle name '{names[0]}'" in refused_alike(path, tmp_path, key="world.obstacles")


def test_a_task_between_robots_on_one_robot_is_refused(tmp_path):
    text = FORMATION.read_text()  # a pattern team: its robots are r1, r2, ...
    assert "type: robot_avoidance," in text
    path = tmp_path / "m.yaml"
    path.write_text(text.replace("type: robot_avoidance,", "type: robot_avoidance, robots: [r1],", 1))
    assert "needs 2 robots or more, found 1" in refused_alike(path, tmp_path)


@pytest.mark.parametrize(
    ("sets", "says"),
    [
        (("simulation.dt=true",), "expected a number, found true"),
        (("simulation.link.delay=100",), "longer than the mission"),
        (("simulation.sensors.period=100",), "expected at most the duration"),
        (("team.pattern.center=[1e308, 0]",), "magnitude at most"),
    ],
    ids=["dt-true", "delay-past-the-end", "period-past-the-end", "centre-1e308"],
)
def test_settings_that_cannot_mean_what_they_say_are_refused(tmp_path, sets, says):
    source = FORMATION if sets[0].startswith("team.") else MOVE
    if sets[0].startswith("team.") and "pattern:" not in source.read_text():
        source = ROOT / "missions" / "flock.yaml"
    assert says in refused_alike(source, tmp_path, sets)


def test_an_empty_stack_is_refused(tmp_path):
    text = MOVE.read_text()
    path = tmp_path / "m.yaml"
    path.write_text(re.sub(r"stack:(\n\s+- \[.*\])+|stack: \[.*\]", "stack: []", text, count=1))
    assert "at least one level" in refused_alike(path, tmp_path, key="supervisor.states")


# -- the API ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("b", "says"),
    [
        (np.array([[1.0, 2.0], [3.0, 4.0]]), "must be a vector"),
        (np.array(["2020-01-01", "2020-01-02"], dtype="datetime64[D]"), "must be numbers"),
        (np.ma.array([1.0, 2.0], mask=[0, 1]), "masked array"),
    ],
    ids=["a-matrix", "dates", "masked"],
)
def test_a_level_refuses_what_would_turn_into_numbers_silently(b, says):
    with pytest.raises(hqp.InputError, match=says):
        hqp.Level(A=np.eye(2), b=b)


def test_an_unknown_solver_setting_is_refused():
    with pytest.raises(hqp.InputError, match=r"solver settings \['foo'\]"):
        hqp.solve([hqp.Level(A=np.eye(2), b=[1.0, 2.0])], solver="daqp", foo=1)


# -- stop signals at any moment --------------------------------------------------------------------
FLOCK = ROOT / "missions" / "flock.yaml"


def _flock_run(out: Path) -> list[str]:
    """The command of ``hqp run`` of the 30-robot flock into ``out`` (it ends when the flock has crossed)."""
    return [
        sys.executable,
        "-m",
        "hqp",
        "run",
        str(FLOCK),
        "--set",
        "simulation.duration=120",
        "--out",
        str(out),
        "--quiet",
        "--no-animation",
    ]


@functools.cache
def flock_seconds() -> float:
    """The wall time of that run left alone (the interpreter's start, the run, its outputs), measured once.

    The stops are timed as fractions of it, so that they land inside the run whatever this machine's speed
    (with absolute times, a faster engine once finished the run before a stop sent 5.8 s in).
    """
    import tempfile
    import time

    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        subprocess.run(_flock_run(Path(folder) / "out"), check=True, capture_output=True, timeout=300)
        return time.perf_counter() - start


def interrupted_run(tmp_path: Path, signum: int, at: float) -> tuple[int, Path, str]:
    """The flock's run, ``signum`` sent ``at`` of :func:`flock_seconds` in: its exit code, folder, stderr."""
    import signal
    import time

    while True:
        after = at * flock_seconds()
        out = tmp_path / f"out-{signum}-{after:.2f}"
        process = subprocess.Popen(_flock_run(out), stderr=subprocess.PIPE, text=True)
        time.sleep(after)
        if process.poll() is None:
            break
        # the run ended before its stop was due (faster than the run flock_seconds timed: a CI run once was, by
        # 20 %): it says nothing of a stop, and the same stop is tried earlier in a new run
        process.communicate(timeout=60)
        at *= 0.7
    process.send_signal(signum) if signum != signal.SIGKILL else process.kill()
    _, err = process.communicate(timeout=60)
    return process.returncode, out, err


def whole_steps(path: Path, robots: int = 30) -> int:
    """The steps of a team's trajectory.csv, every one of them whole (every robot's row, every field)."""
    text = path.read_text()
    assert text.endswith("\n")  # no torn last line
    lines = text.splitlines()
    width = len(lines[0].split(","))
    assert all(len(line.split(",")) == width for line in lines)
    assert (len(lines) - 1) % robots == 0, len(lines)
    return (len(lines) - 1) // robots


def check_stopped(code: int, out: Path, err: str, signum: int) -> None:
    assert code == 128 + signum, err
    assert "Traceback" not in err
    if not (out / "summary.json").exists():  # the signal came before the first step: nothing was written
        assert not (out / "trajectory.csv").exists() or whole_steps(out / "trajectory.csv") == 0
        return
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped"].startswith("interrupted")
    assert summary["steps"] == whole_steps(out / "trajectory.csv")


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_stop_signal_leaves_whole_steps_and_a_summary_that_says_so(tmp_path, signame):
    import signal

    signum = getattr(signal, signame)
    check_stopped(*interrupted_run(tmp_path, signum, 0.5), signum)


@pytest.mark.slow
def test_twenty_stop_signals_at_random_moments(tmp_path):
    import signal

    rng = np.random.default_rng(2026)
    for k in range(20):
        signum = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP][k % 3]
        at = float(rng.uniform(0.05, 0.8))  # from the interpreter's start to late in the run
        check_stopped(*interrupted_run(tmp_path, signum, at), signum)


def test_kill_9_leaves_a_trajectory_of_whole_steps(tmp_path):
    import signal

    code, out, _ = interrupted_run(tmp_path, signal.SIGKILL, 0.65)
    assert code == -signal.SIGKILL
    assert whole_steps(out / "trajectory.csv") > 0


# -- sweeps you can trust --------------------------------------------------------------------------
def sweep_args(out: Path, *more: str) -> list[str]:
    return [
        "sweep",
        str(MOVE),
        "--seeds",
        "0:2",
        "--set",
        "simulation.duration=0.5",
        "--out",
        str(out),
        "--quiet",
        *more,
    ]


def test_a_second_sweep_on_a_folder_being_written_is_refused(tmp_path):
    import time

    first = subprocess.Popen(
        [sys.executable, "-m", "hqp", *sweep_args(tmp_path)[:3], "0:200", *sweep_args(tmp_path)[4:]],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        for _ in range(100):  # until the first holds the folder
            if (tmp_path / ".hqp.lock").exists() and (tmp_path / ".hqp.lock").read_text().strip():
                break
            time.sleep(0.1)
        second = CliRunner().invoke(main, sweep_args(tmp_path))
        assert second.exit_code == 2
        assert f"another hqp command (pid {first.pid}) is writing there" in second.output
    finally:
        first.kill()
        first.communicate()


def test_a_resume_with_another_setting_or_input_file_is_refused(tmp_path):
    mission = tmp_path / "m.yaml"
    mission.write_text(MOVE.read_text())
    args = ["sweep", str(mission), "--seeds", "0:2", "--set", "simulation.duration=0.5", "--quiet", "--out"]
    out = tmp_path / "sweep"
    assert CliRunner().invoke(main, [*args, str(out)]).exit_code == 0
    assert CliRunner().invoke(main, [*args, str(out), "--seeds", "0:3"]).exit_code == 0  # more seeds: resumed
    for changed in (
        ["--set", "tasks.move_to_goal.gain=2"],
        ["--coordination", "hqp"],
        ["--grid", "tasks.move_to_goal.gain=1,2"],
    ):
        res = CliRunner().invoke(main, [*args, str(out), *changed])
        assert res.exit_code == 2, changed
        assert "made with other settings" in res.output or "another sweep's rows" in res.output
    mission.write_text(MOVE.read_text().replace("gain: 1.0                  # Lambda_2", "gain: 1.5  # Lambda_2"))
    res = CliRunner().invoke(main, [*args, str(out)])
    assert res.exit_code == 2
    assert "mission_sha256" in res.output


def test_a_grid_on_the_seed_is_refused(tmp_path):
    res = CliRunner().invoke(main, sweep_args(tmp_path, "--grid", "simulation.seed=1,2"))
    assert res.exit_code == 2
    assert "--grid simulation.seed: the seeds are --seeds'" in res.output


def test_a_run_that_fails_to_start_is_a_failed_row_and_the_sweep_goes_on(tmp_path):
    from hqp.sim import sweep as sweeps

    good = (str(MOVE), ("simulation.duration=0.5",), 0, None, None, ())
    bad = (str(tmp_path / "gone.yaml"), (), 1, None, None, ())  # its file is gone by the time it runs
    rows = [sweeps.run_one(job) for job in (bad, good)]
    assert rows[0]["stopped"].startswith("failed: MissionError")
    assert rows[1]["stopped"] == ""
    writer = sweeps.CsvAppender(tmp_path / "sweep.csv", None)
    for row in rows:
        writer.write(row)
    writer.close()
    _, written = sweeps.read_rows(tmp_path / "sweep.csv")
    assert [r["seed"] for r in written] == ["1", "0"]  # the failed row waited for the columns, then both


def test_pool_workers_end_with_a_killed_sweep(tmp_path):
    import signal
    import time

    sweep = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hqp",
            "sweep",
            str(FLOCK),
            "--seeds",
            "0:4",
            "--workers",
            "2",
            "--set",
            "simulation.duration=120",
            "--out",
            str(tmp_path),
            "--quiet",
        ],
        stderr=subprocess.PIPE,
    )
    workers: list[int] = []
    for _ in range(150):  # until both workers have started
        children = Path(f"/proc/{sweep.pid}/task/{sweep.pid}/children")
        workers = [int(p) for p in children.read_text().split()] if children.exists() else []
        if len(workers) >= 2:
            break
        time.sleep(0.1)
    assert len(workers) >= 2
    sweep.send_signal(signal.SIGKILL)
    sweep.wait()

    def alive(pid: int) -> bool:
        status = Path(f"/proc/{pid}/status")
        return status.exists() and "State:\tZ" not in status.read_text()

    deadline = time.monotonic() + 10
    while any(alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    try:
        assert not any(alive(p) for p in workers)  # within a few seconds, not at the end of their runs
    finally:
        for p in workers:
            if alive(p):
                os.kill(p, signal.SIGKILL)


def test_a_figure_the_disk_refuses_is_said_and_the_rest_is_kept(tmp_path):
    # a figure larger than the file-size limit fails as on a full disk; trajectory and summary are small
    def small_files():
        import signal

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (60_000, 60_000))

    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "hqp", "run", str(MOVE), "--out", str(out), "--quiet", "--set", "simulation.duration=2"],
        capture_output=True,
        text=True,
        timeout=60,
        preexec_fn=small_files,
    )
    assert done.returncode == 2, done.stderr
    assert "figure.png: cannot write it" in done.stderr
    assert "Traceback" not in done.stderr
    assert json.loads((out / "summary.json").read_text())["stopped"] is None  # the run itself was whole


def test_a_changed_irsim_world_changes_what_a_sweep_resumes_with(tmp_path):
    from hqp.sim import sweep as sweeps

    world = tmp_path / "world.yaml"
    world.write_text(OBSTACLES_WORLD)
    before = sweeps.settings_of(MOVE, (), None, None, reads=[world])
    world.write_text(OBSTACLES_WORLD.replace("radius: 0.5", "radius: 0.6"))
    after = sweeps.settings_of(MOVE, (), None, None, reads=[world])
    assert before["reads_sha256"] != after["reads_sha256"]
    assert before["mission_sha256"] == after["mission_sha256"]


def test_a_stop_that_waited_for_the_trajectorys_last_rows_is_in_the_summary(tmp_path, monkeypatch):
    """A signal while trajectory.csv is being closed (the run over): the file whole, then summary.json says so."""
    import signal

    from hqp.sim.files import StreamingCsv

    close = StreamingCsv.close

    def close_under_a_signal(self):
        os.kill(os.getpid(), signal.SIGTERM)  # lands in the critical section around the close: it waits for it
        close(self)

    monkeypatch.setattr(StreamingCsv, "close", close_under_a_signal)
    out = tmp_path / "out"
    args = ["run", str(MOVE), "--set", "simulation.duration=0.5", "--out", str(out), "--quiet", "--no-animation"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 128 + signal.SIGTERM, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped"] == "interrupted (SIGTERM)"
    assert summary["steps"] == len((out / "trajectory.csv").read_text().splitlines()) - 1 == 11


def test_a_stop_while_the_summary_is_made_is_in_the_summary(tmp_path, monkeypatch):
    """A signal while the run's summary is computed (the run over): it waits for it, then summary.json says so."""
    import signal

    from hqp.sim import summary as summaries

    summarize = summaries.summarize

    def summarize_under_a_signal(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGHUP)
        return summarize(*args, **kwargs)

    monkeypatch.setattr(summaries, "summarize", summarize_under_a_signal)
    out = tmp_path / "out"
    args = ["run", str(MOVE), "--set", "simulation.duration=0.5", "--out", str(out), "--quiet", "--no-animation"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 128 + signal.SIGHUP, result.output
    assert json.loads((out / "summary.json").read_text())["stopped"] == "interrupted (SIGHUP)"


def test_a_stop_that_a_native_import_made_an_import_error_is_still_a_stop(tmp_path, monkeypatch):
    """pybind11 turns a stop inside a module's initialisation into ImportError("initialization failed")."""
    import signal

    from hqp import stopping
    from hqp.sim.control import MissionControl

    step = MissionControl.step
    calls = []

    def step_then_an_import_stopped(self, sensed, truth):
        calls.append(sensed.t)
        # the fifth step (t = 0.2 s: the loop's warm-up steps a spare control at t = 0 first), as scipy's HiGHS
        # wrapper raised it, 3 s into the flock, in CI
        if sensed.t > 0.15 + 1e-9:
            try:
                raise stopping.Stopped(signal.SIGTERM)
            except stopping.Stopped as stop:
                raise ImportError("initialization failed") from stop
        return step(self, sensed, truth)

    monkeypatch.setattr(MissionControl, "step", step_then_an_import_stopped)
    out = tmp_path / "out"
    args = ["run", str(MOVE), "--out", str(out), "--quiet", "--no-animation"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 128 + signal.SIGTERM, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped"] == "interrupted (SIGTERM)"
    assert summary["steps"] == 4 == len((out / "trajectory.csv").read_text().splitlines()) - 1
    assert stopping.stop_behind(ImportError("no module named x")) is None  # a plain ImportError is not a stop


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # the swallowing itself, on purpose
def test_a_stop_swallowed_where_it_landed_is_raised_at_the_next_whole_step():
    """A signal raised inside a weakref callback (an import's lock cleanup) is swallowed by Python; not the stop."""
    import signal
    import weakref

    from hqp import stopping

    class Thing:
        pass

    with stopping.deferred() as request:
        thing = Thing()
        weakref.finalize(thing, request, signal.SIGTERM, None)  # the handler runs in a callback: its raise is lost
        del thing
        with pytest.raises(stopping.Stopped) as stop, request.critical():  # the step's row is written whole, then
            pass
        assert stop.value.signum == signal.SIGTERM
        with pytest.raises(KeyboardInterrupt) as caught:  # a stop a command catches is not raised a second time
            request(signal.SIGINT, None)
        assert stopping.stopped_by(caught.value).exit_code == 130
        with request.critical():
            pass


def test_a_teams_command_that_is_not_finite_names_its_robot_whatever_the_others():
    names = [f"r{i}" for i in range(20)]
    commands = [np.array([0.1 * i, -0.2]) for i in range(20)]
    assert finite_commands(commands, names) is commands
    for bad in ([np.inf, 0.0], [np.nan, 1.0], [-np.inf, 0.0]):
        broken = list(commands)
        broken[13] = np.array(bad)
        with pytest.raises(hqp.SolverError, match=r"robot 'r13': its command \[.*\] is not finite"):
            finite_commands(broken, names)
    both = list(commands)
    both[4], both[9] = np.array([np.inf, 0.0]), np.array([-np.inf, 0.0])  # their sum is NaN: the first named
    with pytest.raises(hqp.SolverError, match="robot 'r4'"):
        finite_commands(both, names)
    huge = [np.array([1e308, 1e308]) for _ in range(20)]  # each finite, their sum overflows: still sent
    assert finite_commands(huge, names) is huge
