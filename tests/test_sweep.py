"""hqp sweep: a row per run that is that run's own, grids, resuming, rates with their intervals, bad input refused."""

import csv
import json
from pathlib import Path

import pytest
from click.testing import CliRunner
from scipy.stats import binomtest

from hqp.cli import main
from hqp.errors import InputError
from hqp.sim import sweep as sweeps

KICK = Path(__file__).parent.parent / "missions" / "kick_to_goal.yaml"
SHORT = "simulation.duration=5"  # five seconds of the kick mission: enough to differ between seeds


@pytest.mark.parametrize(
    ("text", "seeds"),
    [("0-4", [0, 1, 2, 3, 4]), ("0:3", [0, 1, 2]), ("3,5,8", [3, 5, 8]), ("0-2,10,1", [0, 1, 2, 10]), (" 7 ", [7])],
)
def test_seed_lists(text, seeds):
    assert sweeps.parse_seeds(text) == seeds


@pytest.mark.parametrize(
    ("text", "message"),
    [("a-3", "expected seeds like"), ("5-2", "runs backwards"), ("4:4", "empty"), ("0-99999", "more than")],
)
def test_bad_seed_lists_are_named(text, message):
    with pytest.raises(InputError, match=message):
        sweeps.parse_seeds(text)


def test_grids_are_parsed_and_combined_with_the_seeds():
    assert sweeps.parse_grid("tasks.a.gain=0.5, 1,2") == ("tasks.a.gain", ["0.5", "1", "2"])
    for bad in ("tasks.a.gain", "=1,2", "tasks.a.gain=", "tasks.a.gain=1,,2"):
        with pytest.raises(InputError, match=r"--grid: expected key\.path=v1,v2"):
            sweeps.parse_grid(bad)
    jobs = sweeps.jobs_of("m.yaml", [0, 1], [("a", ["1", "2"]), ("b", ["x"])], overrides=["c=3"])
    assert [(j[2], j[5]) for j in jobs] == [
        (0, (("a", "1"), ("b", "x"))),
        (1, (("a", "1"), ("b", "x"))),
        (0, (("a", "2"), ("b", "x"))),
        (1, (("a", "2"), ("b", "x"))),
    ]
    assert jobs[0][1] == ("c=3", "a=1", "b=x")  # the grid's values are --set overrides after the others


def test_each_row_is_its_runs_own_and_the_counts_are_the_rows(tmp_path):
    seeds = [1, 3, 4, 7]
    args = ["sweep", str(KICK), "--seeds", "1,3-4,7", "--set", SHORT, "--out", str(tmp_path), "--quiet"]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    assert [int(r["seed"]) for r in rows] == seeds
    scored = 0
    for row, seed in zip(rows, seeds):  # each seed run on its own by hqp run
        out = tmp_path / f"run{seed}"
        one = CliRunner().invoke(
            main, ["run", str(KICK), "--seed", str(seed), "--set", SHORT, "--out", str(out), "--quiet"]
        )
        assert one.exit_code == 0, one.output
        result = json.loads((out / "summary.json").read_text())["result"]
        assert row["final_state"] == result["final_state"]
        assert float(row["final_error"]) == result["final_error"]
        assert int(row["kicks"]) == result["kicks"]
        assert row["scored"] == str(result["scored"])
        scored += result["scored"]
    assert f"scored {scored}/4" in res.output


def test_a_runs_row_is_the_same_in_this_process_in_a_pool_and_on_dask():
    import distributed

    jobs = sweeps.jobs_of(KICK, [2, 0, 5], [("tasks.execute_kick.gain_line", ["2", "4"])], overrides=[SHORT])

    def rows(**where):
        out = sorted(sweeps.run(jobs, **where), key=lambda r: (r["tasks.execute_kick.gain_line"], r["seed"]))
        for row in out:
            row.pop("mean_step_time")  # the only column that depends on where and when it ran
        return out

    here = rows()
    assert len(here) == 6
    assert rows(workers=2) == here
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None)
    with cluster, distributed.Client(cluster) as client:
        assert rows(dask=client) == here


def test_a_second_call_runs_only_what_is_missing_and_drops_a_torn_line(tmp_path):
    base = ["sweep", str(KICK), "--set", SHORT, "--out", str(tmp_path), "--quiet"]
    grid = ["--grid", "tasks.execute_kick.gain_line=2,4"]
    assert CliRunner().invoke(main, [*base, *grid, "--seeds", "0:2"]).exit_code == 0
    table = tmp_path / "sweep.csv"
    first = list(csv.DictReader(table.open()))
    assert len(first) == 4
    table.write_text(table.read_text() + "7,2,,prep")  # a run stopped while its row was written
    res = CliRunner().invoke(main, [*base, *grid, "--seeds", "0:3"])
    assert res.exit_code == 0, res.output
    assert "resuming: 4 of 6 runs already in" in res.output
    rows = list(csv.DictReader(table.open()))
    assert rows[:4] == first  # the old rows untouched, in the seeds' order with the new ones
    assert [(r["tasks.execute_kick.gain_line"], r["seed"]) for r in rows] == [
        ("2", "0"),
        ("2", "1"),
        ("4", "0"),
        ("4", "1"),
        ("2", "2"),
        ("4", "2"),
    ]
    other = CliRunner().invoke(main, [*base, "--grid", "tasks.move_to_goal.gain=1,2"])
    assert other.exit_code == 2
    assert "another sweep's rows" in other.output


def test_the_report_gives_each_grid_values_rates_with_wilson_intervals(tmp_path):
    res = CliRunner().invoke(
        main,
        [
            "sweep",
            str(KICK),
            "--seeds",
            "0:6",
            "--grid",
            "tasks.execute_kick.gain_line=2,4",
            "--out",
            str(tmp_path),
            "--quiet",
        ],
    )
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    report = (tmp_path / "report.md").read_text()
    for value in ("2", "4"):
        group = [r for r in rows if r["tasks.execute_kick.gain_line"] == value]
        yes = sum(r["scored"] == "True" for r in group)
        ci = binomtest(yes, len(group)).proportion_ci(confidence_level=0.95, method="wilson")
        assert f"{yes}/{len(group)} ({100 * ci.low:.0f}–{100 * ci.high:.0f} %)" in report
    assert (tmp_path / "sweep.png").stat().st_size > 10_000


def test_wilson_against_scipy():
    for k, n in ((0, 5), (3, 10), (10, 10), (26, 30), (1, 1)):
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
        assert sweeps.wilson(k, n) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_bad_sweeps_exit_2(tmp_path):
    for args, message in (
        (["--seeds", "9-1"], "runs backwards"),
        (["--grid", "tasks.execute_kick.gain_line=1,-2"], "the value given by --set"),
        (["--grid", "tasks.execute_kick.nope=1"], "unknown key"),
    ):
        res = CliRunner().invoke(main, ["sweep", str(KICK), "--out", str(tmp_path), *args])
        assert res.exit_code == 2, args
        assert message in res.output
        assert "Traceback" not in res.output


def test_a_sweep_made_with_other_settings_is_not_resumed(tmp_path):
    base = ["sweep", str(KICK), "--seeds", "0:2", "--out", str(tmp_path), "--quiet"]
    assert CliRunner().invoke(main, [*base, "--set", SHORT]).exit_code == 0
    assert json.loads((tmp_path / "sweep.json").read_text())["overrides"] == [SHORT]
    res = CliRunner().invoke(main, [*base, "--set", "simulation.duration=6"])  # other runs: not the same rows
    assert res.exit_code == 2
    assert "made with other settings (overrides differ)" in res.output
    edited = tmp_path / "kick.yaml"  # the same name, other bytes
    edited.write_text(KICK.read_text().replace("seed: 0", "seed: 0  # edited"))
    res = CliRunner().invoke(main, ["sweep", str(edited), "--seeds", "0:2", "--set", SHORT, "--out", str(tmp_path)])
    assert res.exit_code == 2
    assert "mission_sha256" in res.output
    (tmp_path / "sweep.json").unlink()  # rows whose settings nobody recorded are not resumed either
    res = CliRunner().invoke(main, [*base, "--set", SHORT])
    assert res.exit_code == 2
    assert "no sweep.json" in res.output


def test_a_team_mission_sweeps_with_its_team_columns(tmp_path):
    formation = KICK.parent / "formation.yaml"
    args = ["sweep", str(formation), "--seeds", "0:2", "--out", str(tmp_path), "--quiet"]
    res = CliRunner().invoke(main, [*args, "--set", "simulation.duration=2", "--set", "team.robot.quantized=false"])
    assert res.exit_code == 0, res.output
    with (tmp_path / "sweep.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["seed"] for r in rows] == ["0", "1"]
    assert all(float(r["min_robot_distance"]) > 0.15 and float(r["formation_error"]) < 0.01 for r in rows)
