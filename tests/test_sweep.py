"""hqp sweep: a row per seed that is the seed's own run, the counts of those rows, bad seeds refused."""

import csv
import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from hqp.cli import main
from hqp.errors import InputError
from hqp.sim.sweep import parse_seeds

KICK = Path(__file__).parent.parent / "missions" / "kick_to_goal.yaml"


@pytest.mark.parametrize(
    ("text", "seeds"),
    [("0-4", [0, 1, 2, 3, 4]), ("3,5,8", [3, 5, 8]), ("0-2,10,1", [0, 1, 2, 10]), (" 7 ", [7])],
)
def test_seed_lists(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize(
    ("text", "message"), [("a-3", "expected seeds like"), ("5-2", "backwards"), ("0-99999", "more than")]
)
def test_bad_seed_lists_are_named(text, message):
    with pytest.raises(InputError, match=message):
        parse_seeds(text)


def test_each_row_is_its_seeds_own_run_and_the_counts_are_the_rows(tmp_path):
    seeds = [1, 3, 4, 7]
    res = CliRunner().invoke(main, ["sweep", str(KICK), "--seeds", "1,3-4,7", "--out", str(tmp_path), "--quiet"])
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    assert [int(r["seed"]) for r in rows] == seeds
    scored = reached = 0
    for row, seed in zip(rows, seeds):  # each seed run on its own by hqp run
        out = tmp_path / f"run{seed}"
        one = CliRunner().invoke(main, ["run", str(KICK), "--seed", str(seed), "--out", str(out), "--quiet"])
        assert one.exit_code == 0, one.output
        result = json.loads((out / "summary.json").read_text())["result"]
        assert row["final_state"] == result["final_state"]
        assert float(row["final_error"]) == result["final_error"]
        assert int(row["kicks"]) == result["kicks"]
        assert row["scored"] == str(result["scored"])
        assert row["goal_reached"] == str(result["goal_reached"])
        scored += result["scored"]
        reached += result["goal_reached"]
    assert f"goal reached {reached}/4, scored {scored}/4" in res.output


def test_bad_seeds_exit_2(tmp_path):
    res = CliRunner().invoke(main, ["sweep", str(KICK), "--seeds", "9-1", "--out", str(tmp_path)])
    assert res.exit_code == 2
    assert "runs backwards" in res.output


def test_a_seeds_row_is_the_same_in_this_process_in_a_pool_and_on_dask(tmp_path):
    import distributed

    from hqp.sim.sweep import sweep

    def rows(**where):
        out = sorted(sweep(KICK, [2, 0, 5], overrides=["simulation.duration=10"], **where), key=lambda r: r["seed"])
        for row in out:
            row.pop("mean_step_time")  # the only column that depends on where and when it ran
        return out

    here = rows()
    assert [r["seed"] for r in here] == [0, 2, 5]
    assert rows(workers=2) == here
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None)
    with cluster, distributed.Client(cluster) as client:
        assert rows(dask=client) == here


def test_the_csv_is_in_the_order_of_the_seeds_asked(tmp_path):
    res = CliRunner().invoke(
        main,
        [
            "sweep",
            str(KICK),
            "--seeds",
            "4,1,3",
            "--workers",
            "2",
            "--set",
            "simulation.duration=5",
            "--out",
            str(tmp_path),
            "--quiet",
        ],
    )
    assert res.exit_code == 0, res.output
    assert [int(r["seed"]) for r in csv.DictReader((tmp_path / "sweep.csv").open())] == [4, 1, 3]
