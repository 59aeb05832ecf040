"""The solver benchmark: its success metric, its mean, resuming, the Dask path, the quick run."""

import csv
import datetime
import math
import statistics
from pathlib import Path

import distributed
import numpy as np
import pytest
from click.testing import CliRunner

import hqp
from hqp.backends import make_backend
from hqp.bench import lexicographic_success, shifted_geometric_mean
from hqp.bench.problems import random_problem, team_problem
from hqp.bench.runner import COLUMNS, Cell, ResultsFile, read_results, reference_costs, run_cells
from hqp.cli import main
from hqp.methods.compiled_cascade import COMPILED_UP_TO


def test_planted_failure_at_level_two_fails():
    ref = [0.5, 2.0, 1.0]
    assert lexicographic_success([0.5, 2.0, 1.0], ref, 1e-7) == (True, 0.0)
    ok, err = lexicographic_success([0.5, 2.1, 0.3], ref, 1e-7)  # optimal at level 1, worse at level 2
    assert not ok
    assert err == pytest.approx(0.1 / 3.0)
    assert not lexicographic_success([0.6, 2.0, 1.0], ref, 1e-7)[0]  # worse at the top
    # better at level 1 than the reference: the levels below cannot be compared any more
    assert lexicographic_success([0.4, 9.0, 9.0], ref, 1e-7)[0]
    assert lexicographic_success([0.5 + 1e-9, 2.0, 1.0], ref, 1e-7)[0]  # within tolerance


def test_planted_failure_through_the_runner():
    """A 'solver' whose level-2 answer is off is caught by the runner's check."""
    from hqp.bench import runner

    problem = random_problem(6, 3, 0)
    ref = reference_costs(problem)
    bad = [r.copy() for r in ref]
    bad[0][1] -= 0.5  # pretend the optimum of level 2 were lower: the real solver is now "worse"
    row = runner.run_cell(Cell(problem.id, "hqp", "daqp", "high"), problem, bad, budget=0.2)
    assert row["success_rate"] == 0.0
    good = runner.run_cell(Cell(problem.id, "hqp", "daqp", "high"), problem, ref, budget=0.2)
    assert good["success_rate"] == 1.0


def test_the_framework_share_compares_the_same_warm_solves(monkeypatch):
    """time_median and solve_median come from the same timed solves: each is the median of its own series.

    The solver here records every solve's wall time, back-end time and build time; the
    row's medians must be those of the timed solves (not of the first, cold one).
    """
    from hqp.bench import runner

    problem = random_problem(10, 3, 1)
    seen: list[tuple[float, float]] = []

    class Recording(hqp.HierarchySolver):
        def solve(self, *args, **kwargs):
            sol = super().solve(*args, **kwargs)
            seen.append((sol.solve_time, sol.build_time))
            return sol

    monkeypatch.setattr(runner, "_make", lambda cell: Recording("hqp", "daqp", accuracy="high", structure="dense"))
    row = runner.run_cell(Cell(problem.id, "hqp", "daqp", "high"), problem, reference_costs(problem), budget=5.0)
    # the check's solve, the warm-up, the 7 timed solves, the cold solve of a new solver
    assert len(seen) == 10
    timed = seen[2:9]
    assert row["solve_median"] == statistics.median(b for b, _ in timed)
    assert row["build_median"] == statistics.median(r for _, r in timed)
    assert row["solve_median"] <= row["time_median"]  # a solve's back-end calls are inside its time


def test_the_framework_share_is_reported_per_set_and_by_inputs_on_random():
    """Rows made by hand: the report's ratios are their geometric means, per set and per size of random."""
    from hqp.bench.report import framework_share

    def row(set_name, n, t, b, solver="daqp"):
        return {
            "set": set_name,
            "n": str(n),
            "method": "hqp",
            "solver": solver,
            "preset": "high",
            "time_median": str(t),
            "solve_median": str(b),
            "solved": "1",
            "small_cascade": "1",
        }

    rows = [
        row("random", 2, 9e-6, 3e-6),  # 3
        row("random", 2, 16e-6, 4e-6),  # 4
        row("random", 50, 2e-4, 1e-4),  # 2
        row("feasible", 7, 5e-5, 5e-5),  # 1
        row("random", 2, 1.0, 1e-9, solver="quadprog"),  # another back-end: not in daqp's share
    ]
    lines = framework_share(rows)
    random_line = next(line for line in lines if line.startswith("| `random`"))
    assert random_line.split("|")[5].strip() == f"{(3 * 4 * 2) ** (1 / 3):.1f}"  # 2.9
    assert next(line for line in lines if line.startswith("| `feasible`")).split("|")[5].strip() == "1.0"
    header, _, shares = lines[-3:]
    assert header == "| inputs | 2 | 50 |"
    assert shares == f"| time / back-end | {math.sqrt(12):.2f} | 2.00 |"


def test_shifted_geometric_mean_by_hand():
    x, s = [1e-5, 4e-5, 1.6e-4], 1e-5
    by_hand = math.exp((math.log(2e-5) + math.log(5e-5) + math.log(1.7e-4)) / 3) - 1e-5
    assert shifted_geometric_mean(x, s) == pytest.approx(by_hand, rel=1e-12)
    assert shifted_geometric_mean([3.0, 3.0], 10.0) == pytest.approx(3.0)
    # a large shift flattens ratios toward the arithmetic mean: why the shift must fit the scale
    assert shifted_geometric_mean([1e-5, 1e-3], 10.0) == pytest.approx(np.mean([1e-5, 1e-3]), rel=1e-3)


def _setup(tmp_path):
    problems = {p.id: p for p in (random_problem(4, 2, 0), team_problem(3))}
    refs = {pid: reference_costs(p) for pid, p in problems.items()}
    cells = [Cell(pid, "hqp", s, "high") for pid in problems for s in ("daqp", "quadprog")]
    return problems, refs, cells


def test_resume_after_an_interrupted_run(tmp_path):
    problems, refs, cells = _setup(tmp_path)
    path = tmp_path / "results.csv"
    results = ResultsFile(path)
    run_cells(cells[:3], problems, refs, results, workers=1)
    results.close()
    text = path.read_text()
    path.write_text(text + text.splitlines()[-1][:25])  # a crash in the middle of writing a row
    results = ResultsFile(path)
    assert len(results.done) == 3
    ran = run_cells(cells, problems, refs, results, workers=1)
    results.close()
    assert ran == 1  # only the missing cell
    rows = read_results(path)
    assert len(rows) == 4
    assert len({(r["problem"], r["solver"]) for r in rows}) == 4
    with path.open() as fh:
        assert next(csv.reader(fh)) == COLUMNS


def test_dask_path_on_a_local_cluster(tmp_path):
    problems, refs, cells = _setup(tmp_path)
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None)
    with cluster, distributed.Client(cluster) as client:
        results = ResultsFile(tmp_path / "results.csv")
        ran = run_cells(cells, problems, refs, results, dask=client)
        results.close()
    assert ran == len(cells)
    rows = read_results(tmp_path / "results.csv")
    assert {float(r["success_rate"]) for r in rows} == {1.0}


def test_quick_bench_writes_results_and_report(tmp_path):
    out = tmp_path / "bench"
    res = CliRunner().invoke(main, ["bench", "--quick", "--out", str(out), "--set", "random", "--set", "teams"])
    assert res.exit_code == 0, res.output
    rows = read_results(out / "results.csv")
    assert len(rows) > 20
    report = (out / "report.md").read_text()
    for part in ("## Machine", "## Answers", "shifted", "time_vs_n.png", "cold / warm", "| small cascade |"):
        assert part in report
    day = datetime.datetime.now(datetime.UTC).date()  # the report says its day (a run may span midnight)
    assert any(f"- made: {d:%Y-%m-%d} (UTC)" in report for d in (day, day - datetime.timedelta(days=1)))
    # the small cascade (compiled: up to COMPILED_UP_TO inputs) answers on DAQP only; its count is of those solved
    for r in rows:
        small, solved = int(r["small_cascade"]), int(r["solved"])
        assert 0 <= small <= solved
        if r["method"] != "hqp" or r["solver"] != "daqp" or int(r["n"]) > COMPILED_UP_TO:
            assert small == 0, r
    assert any(int(r["small_cascade"]) > 0 for r in rows if r["solver"] == "daqp" and int(r["n"]) <= 8)
    # compiled, it takes up to COMPILED_UP_TO inputs: the random set's n = 10 too
    assert any(int(r["small_cascade"]) > 0 for r in rows if r["solver"] == "daqp" and 8 < int(r["n"]) <= COMPILED_UP_TO)
    # rerunning resumes: nothing is redone, the report is rewritten, and --compare works
    res = CliRunner().invoke(
        main,
        [
            "bench",
            "--quick",
            "--out",
            str(out),
            "--set",
            "random",
            "--set",
            "teams",
            "--compare",
            str(out / "results.csv"),
        ],
    )
    assert res.exit_code == 0, res.output
    assert len(read_results(out / "results.csv")) == len(rows)
    assert "## Compared with results.csv" in (out / "report.md").read_text()


def test_a_results_file_of_other_columns_is_not_resumed(tmp_path):
    from hqp.bench.runner import check_resumable

    out = tmp_path / "bench"
    out.mkdir()
    older = [c for c in COLUMNS if c != "small_cascade"]
    (out / "results.csv").write_text(",".join(older) + "\n")
    with pytest.raises(hqp.InputError, match=r"missing: \['small_cascade'\], extra: \[\]"):
        check_resumable(out / "results.csv")
    res = CliRunner().invoke(main, ["bench", "--quick", "--out", str(out), "--set", "random"])
    assert res.exit_code == 2
    assert "cannot be resumed; give another --out" in res.output
    assert (out / "results.csv").read_text() == ",".join(older) + "\n"  # left as it was


def test_bench_rejects_an_unknown_solver(tmp_path):
    res = CliRunner().invoke(main, ["bench", "--quick", "--out", str(tmp_path), "--solver", "nosuch"])
    assert res.exit_code == 2
    assert "nosuch" in res.output


def _fake_work(job):
    """Stands in for a cell in the crash test: one cell kills its process, as a segfault would."""
    import os

    cell, problem, _ = job
    if cell.solver == "quadprog" and problem.id.startswith("teams"):
        os._exit(139)
    from hqp.bench.runner import crashed_row

    row = crashed_row(cell, problem)
    row["note"] = "ran"
    return row


def test_a_backend_that_crashes_its_worker_is_recorded_and_the_run_goes_on(tmp_path, monkeypatch):
    from hqp.bench import runner

    problems, refs, cells = _setup(tmp_path)
    monkeypatch.setattr(runner, "_work", _fake_work)  # inherited by the forked workers
    results = ResultsFile(tmp_path / "results.csv")
    ran = run_cells(cells, problems, refs, results, workers=2)
    results.close()
    assert ran == len(cells)
    rows = read_results(tmp_path / "results.csv")
    notes = {(r["problem"], r["solver"]): r["note"] for r in rows}
    assert notes[("teams/N3", "quadprog")] == "the back-end crashed the worker process"
    assert sum(n == "ran" for n in notes.values()) == len(cells) - 1


def test_overhead_measures_the_library_next_to_the_same_qps_bare():
    from hqp.bench import overhead

    levels = overhead.paper_levels()
    lb, ub = np.full(2, -overhead.BOUND), np.full(2, overhead.BOUND)
    qps = overhead.captured_qps("daqp", levels, lb, ub)
    assert len(qps) == 2  # one QP per level, captured by a recording back-end
    first = hqp.solve(levels, solver="daqp", lb=lb, ub=ub)
    # level 0 works in u itself (Z = I): its QP's solution is u after level 0, within the bounds
    x0 = make_backend("daqp", "high", {})[0].solve(qps[0]).x
    assert np.all(np.abs(x0[:2]) <= overhead.BOUND + 1e-12)
    assert abs(levels[0].A @ x0[:2] - levels[0].b)[0] <= abs(levels[0].A @ first.u - levels[0].b)[0] + 1e-9
    rows = overhead.run(repeat=3, number=10, solvers=["daqp", "quadprog"])
    names = [(r.method, r.solver) for r in rows]
    assert names == [
        ("step/nsb", "numpy"),
        ("step/hqp", "daqp"),
        ("run/nsb", "numpy"),  # the whole mission through hqp.sim
        ("nsb", "numpy"),
        ("strict", "numpy"),
        ("by hand", "daqp (the floor)"),
        ("hqp", "daqp (small (compiled))"),  # the baseline row says which cascade ran: C here
        ("hqp", "daqp (small)"),  # the same in Python (HQP_COMPILED=0), beside it
        ("hqp", "daqp"),
        ("hqp", "quadprog"),
    ]
    assert all(r.library > 0 and r.bare > 0 for r in rows)
    assert rows[2].paired is not None
    assert rows[2].realtime == pytest.approx(0.05 / rows[2].library)  # the mission's dt over its step
    assert rows[5].paired is not None  # the cascade by hand, paired against the same two calls
    baseline = rows[6]  # issue 20's: both the loop and the one-shot, paired against two plain daqp.solve calls
    assert baseline.paired is not None
    assert baseline.paired_one_shot is not None
    assert rows[7].paired is not None  # the Python small cascade, paired against the same two calls
    report = overhead.format_report(rows)
    assert "2 bare daqp calls" in report
    assert "2 daqp.solve, H, f built" in report
    assert "by hand" in report
    assert "ratio" in report
    assert f"{rows[2].realtime:.0f}x real time" in report


def test_the_tail_measures_each_kind_of_run_and_the_machine():
    from hqp.bench.overhead import MISSION
    from hqp.bench.tail import measure

    tail = measure(MISSION, 3, fresh=2, watch=0.05, profile_runs=3)
    assert len(tail.runs) == len(tail.cold) == len(tail.floor) == 3
    assert len(tail.fresh) == 2
    assert len(tail.profile) == len(tail.fresh_profile) == 401  # the run's own steps, one a step
    # each a ratio of two measured times (p99 >= p50 by construction, so only a zero or missing p50 fails it)
    assert all(math.isfinite(r) for r in [*tail.fresh, *tail.runs, *tail.cold, *tail.floor])
    assert min(tail.profile) > 0.0
    assert tail.gaps[3] == 0.05  # the machine's interruptions were watched that long
    text = "\n".join(tail.lines())
    assert "the machine's interruptions on top" in text
    assert "fresh processes, as hqp run" in text


def test_a_run_of_401_steps_has_its_p99_at_its_fifth_slowest_step():
    """What the tail's figures mean: four slow steps leave p99 at the median's, a fifth sets it."""
    from hqp.bench.tail import floor_times, tail_ratio

    assert tail_ratio([1.0] * 397 + [10.0] * 4) == 1.0
    assert tail_ratio([1.0] * 396 + [10.0] * 5) == 10.0
    durations = [50e-6] * 20 + [120e-6] * 10
    times = floor_times(durations)
    assert len(times) == 30
    assert all(t >= d for t, d in zip(times, durations))  # each work lasts its duration; interruptions only add


def test_the_cascade_by_hand_gives_the_library_s_u():
    """The overhead's floor row must do the cascade's work: the same u as hqp on DAQP and on Clarabel, 40 positions."""
    from hqp.bench import overhead

    rng = np.random.default_rng(20)
    lb, ub = np.full(2, -overhead.BOUND), np.full(2, overhead.BOUND)
    obstacle, goal = np.array(overhead.P_OBSTACLE), np.array(overhead.P_GOAL)
    for _ in range(40):
        p = obstacle + rng.uniform(-0.1, 0.1, 2)
        dist = float(np.linalg.norm(p - obstacle))
        levels = [
            hqp.Level(A=(p - obstacle) / dist, b=[overhead.LAMBDA1 * (overhead.SAFE - dist)]),
            hqp.Level(A=np.eye(2), b=goal - p),
        ]
        by_hand = overhead.cascade_by_hand(levels, lb, ub)()
        np.testing.assert_allclose(by_hand, hqp.solve(levels, solver="daqp", lb=lb, ub=ub).u, atol=1e-9)
        np.testing.assert_allclose(by_hand, hqp.solve(levels, solver="clarabel", lb=lb, ub=ub).u, atol=1e-6)


def test_the_whole_step_through_the_library_is_the_hand_written_one():
    """The overhead benchmark's two loops must run the same controller, or their ratio means nothing."""
    from hqp.bench import overhead

    for method, tolerance in (("nsb", 1e-12), ("hqp", 1e-7)):  # round-off; the QP's accuracy
        hand, lib = overhead.hand_written_step(), overhead.library_step(method)
        by_hand = through_library = np.zeros(3)
        for _ in range(400):  # every pose of the benchmark's episode
            by_hand, through_library = hand(by_hand), lib(through_library)
            np.testing.assert_allclose(through_library, by_hand, rtol=0, atol=tolerance)
    np.testing.assert_allclose(by_hand[:2], overhead.P_GOAL, atol=1e-3)  # and it reaches the goal


def test_first_use_runs_each_back_end_in_a_fresh_process_and_gets_the_answer():
    from hqp.bench import first_use, overhead

    rows = first_use.run(["daqp", "quadprog"], repeat=1)
    assert [r.what for r in rows] == ["numpy", "nsb", "daqp", "quadprog"]
    levels = overhead.paper_levels()
    lb, ub = np.full(2, -overhead.BOUND), np.full(2, overhead.BOUND)
    for r in rows[2:]:  # the first solve of a fresh process: the in-process answer of another back-end
        np.testing.assert_allclose(r.u, hqp.solve(levels, solver="clarabel", lb=lb, ub=ub).u, atol=1e-6)
    np.testing.assert_allclose(rows[1].u, hqp.solve(levels, method="nsb", lb=lb, ub=ub).u, atol=1e-12)
    # a whole process is at least its imports and its first solve
    assert all(r.process >= r.imports + r.first > 0 for r in rows)
    report = first_use.format_report(rows)
    assert report.splitlines()[2].split()[0] == "numpy"
    assert "ratio" in report


def test_first_use_rejects_a_back_end_that_is_not_installed():
    from hqp.cli import main

    result = CliRunner().invoke(main, ["first-use", "--solver", "no_such_solver"])
    assert result.exit_code == 2
    assert "'no_such_solver' is not installed" in result.output


@pytest.mark.parametrize("name", ["move_to_goal.yaml", "corridor.yaml", "formation.yaml"])
def test_a_mission_problem_records_every_hierarchy_its_run_solves(name):
    from hqp.bench.problems import MISSIONS_DIR, mission_problem
    from hqp.mission import load_mission
    from hqp.sim import simulation_for

    kind = "team-missions" if name == "formation.yaml" else "missions"
    problem = mission_problem(MISSIONS_DIR / name, steps=20, kind=kind)
    # every step of these runs has a task in, so one hierarchy per step (t = 0 to 20 steps)
    assert len(problem.hierarchies) == 21
    assert problem.id.startswith(f"{kind}/")
    # the recorded first step, solved again, is the command the run's first step was made of
    spec = load_mission(MISSIONS_DIR / name)
    sim = simulation_for(spec)
    first = problem.hierarchies[0]
    assert first.n == sim.lb.size
    levels = [hqp.Level(A=A, b=b, G=G, h=h) for A, b, G, h in first.levels]
    method = sim.coordinator.solver.method
    u = hqp.HierarchySolver(method).solve(levels, lb=first.lb, ub=first.ub).u
    assert np.all(np.isfinite(u))
    assert np.linalg.norm(u) > 0


def test_scaling_times_both_paths_and_reports_growth_and_crossover(tmp_path):
    res = CliRunner().invoke(main, ["scaling", "--sizes", "30,60,120", "--repeat", "1", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "sparse: time grows as N^" in res.output
    assert "dense: time grows as N^" in res.output
    with (tmp_path / "scaling.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(r["robots"]) for r in rows] == [30, 60, 120]
    for r in rows:  # the two paths agree level by level
        assert float(r["cost_gap"]) < 1e-6
    assert (tmp_path / "scaling.png").stat().st_size > 1000
    bad = CliRunner().invoke(main, ["scaling", "--sizes", "ten"])
    assert bad.exit_code == 2
    assert "--sizes" in bad.output


def test_the_whole_step_ratio_pairs_batches_run_back_to_back():
    from hqp.bench.overhead import paired_ratio

    # a load that changes between batches (x1, x1, x3): each pair's ratio is the library's cost, 2x,
    # but one slow pair moves the ratio of the two medians off it
    library, hand = [2.0, 2.2, 6.0], [1.0, 1.0, 3.0]
    assert paired_ratio(library, hand) == 2.0
    assert statistics.median(library) / statistics.median(hand) == pytest.approx(2.2)


def test_the_scaled_flock_starts_clear_of_the_obstacles_with_its_own_spread():
    from hqp.bench.mission_scaling import flock_overrides
    from hqp.mission import load_mission
    from hqp.tasks import pattern

    for robots in (30, 1000, 10_000):
        spec = load_mission(
            Path(__file__).resolve().parent.parent / "missions" / "flock.yaml",
            flock_overrides(robots, "decentralised", 1.0),
        )
        start = np.array([pose[:2] for _, pose in spec.team.members()])
        assert start.shape == (robots, 2)
        assert start[:, 0].max() <= 1.20 - 0.17  # o1's detection distance not reached at the start
        grid = pattern("grid", robots, 0.12)
        own = np.mean(np.sum((grid - grid.mean(axis=0)) ** 2, axis=1))
        assert spec.tasks["compact"].variance == pytest.approx(own, rel=1e-5)


def test_hqp_scaling_missions_runs_each_way_and_reports_the_growth():
    res = CliRunner().invoke(main, ["scaling", "--missions", "8,16", "--central-up-to", "8", "--duration", "0.1"])
    assert res.exit_code == 0, res.output
    rows = [line.split() for line in res.output.splitlines() if line.split()[:1] in (["8"], ["16"])]
    assert [(r[0], r[1], r[2]) for r in rows] == [
        ("8", "central", "3"),
        ("8", "decentralised", "3"),
        ("16", "decentralised", "3"),
        ("8", "IR-SIM", "step"),  # IR-SIM's own step ("IR-SIM step", two words), 0.1 s at 0.05 s: 2 steps
        ("16", "IR-SIM", "step"),
    ]
    assert [r[3] for r in rows[3:]] == ["2", "2"]
    assert all(float(r[-4]) > 0 for r in rows)  # the mean step [ms]
    assert "growth, decentralised: N^" in res.output
    assert "growth, IR-SIM step: N^" in res.output


def test_a_scaling_run_that_fails_is_said_after_the_rows_before_it(monkeypatch):
    from hqp.bench import mission_scaling

    def fails(robots, duration, dt=0.05):
        raise RuntimeError(f"IR-SIM world of {robots}: MemoryError")

    monkeypatch.setattr(mission_scaling, "run_irsim", fails)
    res = CliRunner().invoke(main, ["scaling", "--missions", "8", "--central-up-to", "0", "--duration", "0.1"])
    assert res.exit_code == 1
    assert "8 decentralised" in " ".join(res.output.split())  # the row measured before the failure
    assert "Error: IR-SIM world of 8: MemoryError" in res.output
    assert "Traceback" not in res.output


def test_irsims_own_step_is_timed_on_a_world_of_that_many_moving_robots():
    from hqp.bench.mission_scaling import irsim_world, run_irsim

    world = irsim_world(250, 0.05)
    assert world["robot"][0]["number"] == 250
    radius = world["robot"][0]["distribution"]["radius"]
    assert 2 * np.pi * radius / 250 == pytest.approx(0.628, rel=1e-3)  # the 100-robot swap's arc a robot
    assert world["world"]["width"] / 2 > radius + 0.2  # the circle and the bodies inside the world
    row = run_irsim(12, 0.25)  # the child checks it made 12 robots; every one must have moved
    assert (row.robots, row.solving, row.steps) == (12, "IR-SIM step", 5)
    assert 0 < row.p50 <= row.p99
    res = CliRunner().invoke(main, ["scaling", "--missions", "1,x"])
    assert res.exit_code == 2 and "--missions" in res.output  # noqa: PT018
