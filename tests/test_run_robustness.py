"""A run is never lost, and no mission file can make the loader hang, eat memory or crash."""

import csv
import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import hqp
from hqp.backends import QP, Backend, QPResult, make_backend
from hqp.cli import main
from hqp.mission import load_mission, parse_mission
from hqp.sim import Simulation
from hqp.sim.summary import summarize

ROOT = Path(__file__).parent.parent
VALID = (ROOT / "missions" / "move_to_goal.yaml").read_text()
CORRIDOR = (ROOT / "missions" / "corridor.yaml").read_text()


def with_line(text: str, pattern: str, new: str) -> str:
    out, n = re.subn(pattern, new, text, count=1, flags=re.M)
    assert n == 1, pattern
    return out


def alias_bomb() -> str:
    """Nine anchors, each listing the previous one nine times: 9**9 nodes once expanded, 2 KB written."""
    lines = ["  a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"  a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 9)]
    return with_line(VALID, r"^description:.*$", "description:\n" + "\n".join(lines))


HOSTILE = {
    "alias bomb under a text key": (alias_bomb, r":\d+: description: its aliases expand to 4\.\de\+08 YAML nodes"),
    "a 64 MB file": (lambda: VALID + "# " + "x" * 64_000_000 + "\n", r": \(top level\): the file is 64\.\d MB"),
    "duplicate keys": (
        lambda: with_line(VALID, r"^simulation:$", "simulation:\n  duration: 0.15"),
        r":54: simulation\.duration: duplicate key, first at line 52",
    ),
    "dt larger than duration": (
        lambda: with_line(VALID, r"^  dt: .*$", "  dt: 50.0"),
        r":\d+: simulation\.duration: expected duration >= dt = 50\.0 s, found 20\.0 s",
    ),
    "duration not a whole number of steps": (
        lambda: with_line(VALID, r"^  duration: .*$", "  duration: 20.03"),
        r":\d+: simulation\.duration: expected a whole number of steps of dt = 0\.05 s, found 20\.03 s",
    ),
    "nesting 50000 deep": (lambda: "name: " + "[" * 50_000 + "]" * 50_000 + "\n", r":1: \(top level\): not valid YAML"),
    "400000 nodes": (
        lambda: VALID + "x-many: [" + ",".join(["0"] * 400_000) + "]\n",
        r": \(top level\): more than 100000 YAML nodes",
    ),
}

#: the bound the issue sets, enforced by the kernel: a run past it dies instead of finishing
LIMITS = "import resource; resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30)); "


@pytest.mark.parametrize("label", list(HOSTILE))
def test_a_hostile_file_is_refused_fast_within_a_gigabyte(tmp_path, label):
    make, expected = HOSTILE[label]
    path = tmp_path / "hostile.yaml"
    path.write_text(make())
    code = LIMITS + "import sys; from hqp.cli import main; sys.argv = ['hqp', 'validate', sys.argv[1]]; main()"
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=120)
    elapsed = time.monotonic() - t0
    assert done.returncode == 2, done.stderr[-3000:]
    assert "Traceback" not in done.stderr
    assert re.search(re.escape(str(path)) + expected, done.stderr), done.stderr[-500:]
    # generous against a noisy machine: the expansion it refuses would take minutes and gigabytes
    assert elapsed < 60, f"{label} took {elapsed:.0f} s"


def test_duplicate_keys_are_refused_also_from_text():
    with pytest.raises(hqp.InputError, match=r"<mission>:2: a: duplicate key, first at line 1"):
        parse_mission("a: 1\na: 2\n")


def test_the_message_of_a_huge_value_is_short():
    # a wrong type whose value is a big list: the message shows a bounded view of it
    text = with_line(VALID, r"^name: .*$", "name: [" + ", ".join(["1"] * 50_000) + "]")
    with pytest.raises(hqp.InputError) as info:
        parse_mission(text)
    assert len(str(info.value)) < 400


# --- a run that stops is not lost -----------------------------------------------------------------


def read_rows(path: Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


def start_run(tmp_path: Path, duration: float, *extra: str) -> tuple[subprocess.Popen, Path]:
    mission = tmp_path / "long.yaml"
    mission.write_text(with_line(VALID, r"^  duration: .*$", f"  duration: {duration}"))
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hqp", "run", str(mission), "--out", str(out), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    return proc, out


def wait_for_line(proc: subprocess.Popen, text: str, timeout: float = 120.0) -> None:
    """Read the run's stderr until a line holds ``text`` (the stage the signal is meant for has begun)."""
    deadline = time.monotonic() + timeout
    for line in proc.stderr:
        if text in line:
            return
        if time.monotonic() > deadline:
            break
    proc.kill()
    pytest.fail(f"the run never said {text!r}")


def test_ctrl_c_leaves_a_readable_trajectory_and_a_summary_that_says_so(tmp_path):
    proc, out = start_run(tmp_path, 5000.0, "--quiet")
    trajectory = out / "trajectory.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # rows reach the file as the run goes (flushed every second)
        if trajectory.exists() and trajectory.read_text().count("\n") > 50:
            break
        time.sleep(0.2)
    else:
        proc.kill()
        pytest.fail("no trajectory rows were written while the run went on")
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped"] == "interrupted"
    rows = read_rows(trajectory)
    assert len(rows) == summary["steps"] > 50
    t = np.array([float(r["t"]) for r in rows])
    np.testing.assert_allclose(np.diff(t), 0.05)  # whole rows, in order, none torn
    assert "stopped after" in stdout


@pytest.mark.parametrize(
    ("stage", "extra"),
    [("figure.png", ("--no-animation",)), ("animation.gif", ("--animation",))],
)
def test_ctrl_c_while_the_outputs_are_drawn_exits_130_and_the_summary_says_interrupted(tmp_path, stage, extra):
    """The simulation ended (every step in trajectory.csv); the stage the signal lands in is named."""
    proc, out = start_run(tmp_path, 400.0, *extra)
    wait_for_line(proc, f"writing {stage}")
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert "Aborted" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped"] == "interrupted"
    assert summary["interrupted_in"] == stage
    assert len(read_rows(out / "trajectory.csv")) == summary["steps"] == 8001
    assert not (out / stage).exists()


@pytest.mark.parametrize(
    ("signum", "code", "said"),
    [(signal.SIGTERM, 143, "interrupted (SIGTERM)"), (signal.SIGHUP, 129, "interrupted (SIGHUP)")],
)
def test_sigterm_and_sighup_stop_a_run_as_ctrl_c_does(tmp_path, signum, code, said):
    proc, out = start_run(tmp_path, 5000.0, "--quiet")
    trajectory = out / "trajectory.csv"
    deadline = time.monotonic() + 120
    while not (trajectory.exists() and trajectory.read_text().count("\n") > 50):
        assert time.monotonic() < deadline, "no rows written"
        time.sleep(0.2)
    proc.send_signal(signum)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped"] == said
    assert len(read_rows(trajectory)) == summary["steps"]


def test_a_step_no_backend_solves_stops_the_run_and_keeps_what_was_done(tmp_path):
    # the robot starts 2 cm inside o1's clearance bound, so the clearance level's rows are violated
    # at u = 0 and its QP (a nearly singular Hessian: eps on u) goes to HiGHS, which does not certify
    # it; recovery is switched off: the run stops at that step, exit 1
    mission = tmp_path / "raw.yaml"
    text = with_line(CORRIDOR, r"^  solver: daqp$", "  solver: highs\n  recover: false")
    mission.write_text(text.replace("obstacle: o1, safe_distance: 0.08", "obstacle: o1, safe_distance: 0.27"))
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["run", str(mission), "--out", str(out), "--quiet"])
    assert res.exit_code == 1, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped"].startswith("failed at t=")
    assert "qpsolvers:highs" in summary["stopped"]
    assert len(read_rows(out / "trajectory.csv")) == summary["steps"]
    assert "stopped after" in res.output


class Flaky(Backend):
    """quadprog, except that it refuses every third QP it is given."""

    name = "flaky"

    def __init__(self):
        super().__init__()
        self.inner = make_backend("quadprog", "high", {})[0]
        self.calls = 0

    def solve(self, qp: QP, slot: int = 0) -> QPResult:
        self.calls += 1
        if self.calls % 3 == 0:
            return QPResult(None, False, "refused for the test")
        return self.inner.solve(qp, slot)


def corridor(policy: str | None = None, duration: float = 3.0):
    text = with_line(CORRIDOR, r"^  duration: .*$", f"  duration: {duration}")
    if policy:
        text = with_line(text, r"^  solver: daqp$", f"  solver: daqp\n  on_solver_failure: {policy}")
    return parse_mission(text)


@pytest.mark.parametrize("policy", ["hold", "zero"])
def test_hold_and_zero_go_on_and_count_the_failed_steps(policy):
    sim = Simulation(corridor(policy))
    sim.coordinator.use_solver(hqp.HierarchySolver("hqp", Flaky(), recover=False))
    trace = sim.run()
    assert len(trace.t) == 61  # every step was run
    failed = [t for t, _ in trace.failures]
    assert failed, "the flaky back-end failed some steps"
    summary = summarize(sim.m, trace, "hqp", "flaky", 0)
    assert summary["stopped"] is None
    assert summary["solver_report"]["failed_steps"] == len(failed)
    assert "refused for the test" in summary["solver_report"]["failure_examples"][0]
    marked = [a for a in trace.active if a.startswith(f"({policy}")]
    assert len(marked) == len(failed)


def test_recoveries_are_counted_in_the_summary_and_printed(tmp_path):
    sim = Simulation(corridor())
    sim.coordinator.use_solver(hqp.HierarchySolver("hqp", Flaky()))  # recovery on: every step solved
    trace = sim.run()
    assert not trace.failures
    summary = summarize(sim.m, trace, "hqp", "flaky", 0)
    report = summary["solver_report"]
    assert report["recovered_qps"] == len(trace.recoveries) > 0
    assert "flaky: refused for the test; answered by " in report["recovery_examples"][0]
    from hqp.cli import _report

    assert "QPs missed by the first back-end and recovered" in _report(summary)
    # and the run goes where the plain one goes: recovery answered with the optimum
    plain = Simulation(corridor()).run()
    np.testing.assert_allclose(np.array(trace.pose), np.array(plain.pose), atol=1e-6)


def test_the_policy_is_checked_and_listed_in_the_reference():
    with pytest.raises(hqp.InputError, match=r"coordination\.on_solver_failure: expected 'stop', 'hold' or 'zero'"):
        parse_mission(with_line(CORRIDOR, r"^  solver: daqp$", "  solver: daqp\n  on_solver_failure: retry"))
    assert load_mission(ROOT / "missions" / "corridor.yaml").coordination.on_solver_failure == "stop"


def test_a_ctrl_c_inside_a_step_stops_after_that_steps_row_with_the_trace_and_file_whole(tmp_path):
    import os

    from hqp.cli import _simulate
    from hqp.mission import parse_mission
    from hqp.sim import outputs, simulation_for

    spec = parse_mission(VALID, "valid.yaml")
    sim = simulation_for(spec)
    writer = outputs.TrajectoryWriter(tmp_path / "trajectory.csv", ball=False)

    def on_row(trace):
        if len(trace.t) == 10:  # the signal lands in the middle of a step's bookkeeping
            os.kill(os.getpid(), signal.SIGINT)
        writer(trace)

    trace, stopped, code = _simulate(sim, "valid.yaml", True, on_row=on_row)
    writer.close()
    assert (stopped, code) == ("interrupted", 130)
    lengths = {len(trace.t), len(trace.pose), len(trace.command), len(trace.state), len(trace.active)}
    assert lengths == {10}  # the step that got the signal is whole, and the last one
    assert len(read_rows(tmp_path / "trajectory.csv")) == 10
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the handler is given back
