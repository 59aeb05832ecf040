"""The README's main command and the CLI: closed-loop behaviour and exit codes."""

import numpy as np
from click.testing import CliRunner

from hqp.cli import main
from hqp.demo import GOAL, OBSTACLE, SAFE, VMAX, simulate


def test_demo_reaches_the_goal_and_slides_on_the_safety_circle():
    for method in ("nsb", "hqp"):
        run = simulate(method, duration=20.0)
        assert run.final_error < 1e-3  # below 1 mm
        # the obstacle task holds the safe distance up to its first-order dynamics at 50 ms
        assert run.min_clearance > SAFE - 1e-3
        assert run.min_clearance < SAFE + 2e-3  # it does slide on the circle, not far off it
        assert np.all(np.linalg.norm(run.u, axis=1) <= VMAX + 1e-9)
        # the error to the goal shrinks monotonically once past the obstacle
        past = run.p[:, 0] > OBSTACLE[0] + SAFE
        err = np.linalg.norm(run.p[past] - GOAL, axis=1)
        assert np.all(np.diff(err) <= 1e-12)


def test_cli_demo_writes_its_figure(tmp_path):
    out = tmp_path / "demo.png"
    result = CliRunner().invoke(main, ["demo", "--out", str(out), "--duration", "2"])
    assert result.exit_code == 0, result.output
    assert out.stat().st_size > 10_000
    assert "min clearance" in result.output


def test_cli_bad_input_exits_2():
    result = CliRunner().invoke(main, ["demo", "--duration", "-1"])
    assert result.exit_code == 2
    assert "duration" in result.output
    result = CliRunner().invoke(main, ["overhead", "--solver", "nosuchsolver", "--repeat", "3", "--number", "1"])
    assert result.exit_code == 2
    assert "nosuchsolver" in result.output
    assert "installed back-ends" in result.output


def test_cli_overhead_prints_every_method():
    result = CliRunner().invoke(main, ["overhead", "--solver", "daqp", "--repeat", "3", "--number", "5"])
    assert result.exit_code == 0, result.output
    for name in ("nsb", "strict", "hqp", "daqp", "ratio"):
        assert name in result.output
