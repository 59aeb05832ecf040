"""The sparse cascade (structure="sparse"): the same lexicographic optimum as the dense one, certified apart."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import conditional_optima
from scipy import sparse
from strategies import hierarchies

import hqp
from hqp.bench.problems import team_hierarchy_levels
from hqp.errors import InputError
from hqp.methods.cascade import MET, MET_BELOW
from hqp.methods.compiled_cascade import COMPILED_UP_TO
from hqp.methods.sparse_cascade import Speculation
from hqp.solver import SPARSE_FROM

TOL = 1e-6  # the guarantee of docs/engine.md for the exact back-ends


def rows_of(levels):
    return [(lv.A, lv.b, lv.G, lv.h) for lv in levels]


def assert_optimal(rows, n, sol, lb=None, ub=None, G0=None, h0=None):
    best = conditional_optima(rows, n, sol.u, lb, ub, G0, h0)
    for k, (c, r) in enumerate(zip(sol.costs, best)):
        assert c <= r + TOL * (1 + abs(r)), f"level {k}: cost {c:.10g}, best reachable {r:.10g}"


@settings(max_examples=60, deadline=None)
@given(case=hierarchies())
def test_the_sparse_cascade_is_the_lexicographic_optimum(case):
    sol = hqp.HierarchySolver("hqp", structure="sparse").solve(
        case.levels(), lb=case.lb, ub=case.ub, G=case.G0, h=case.h0
    )
    assert_optimal(case.rows, case.n, sol, case.lb, case.ub, case.G0, case.h0)
    # every level by a sparse back-end (or met at the point above: no QP), or the fallback to the dense
    # cascade is on record
    sparse_levels = [s for s in sol.level_solvers if s is not None]
    assert all(s.endswith("(sparse)") or s in (MET, MET_BELOW) for s in sparse_levels) or sol.recovered


@pytest.mark.parametrize("robots", [3, 10, 30])
def test_team_hierarchies_sparse_and_dense_agree_and_are_certified(robots):
    levels, lb, ub = team_hierarchy_levels(robots)
    n = 2 * robots
    dense = hqp.HierarchySolver("hqp", structure="dense").solve(levels, lb=lb, ub=ub)
    sparse_ = hqp.HierarchySolver("hqp", structure="sparse").solve(levels, lb=lb, ub=ub)
    assert all(s in ("piqp (sparse)", MET, MET_BELOW) for s in sparse_.level_solvers)
    assert sparse_.solver == "piqp (sparse)"  # the report names the back-end that answered
    assert dense.solver == "daqp"
    assert sparse_.cascade == "sparse"  # and the cascade that ran (the compiled small cascade's up to 64 rows)
    rows = max(max(level.m, level.p) for level in levels)
    assert dense.cascade == ("small (compiled)" if max(n, rows) <= COMPILED_UP_TO else "dense")
    assert not sparse_.recovered
    for c, r in zip(sparse_.costs, dense.costs):
        assert abs(c - r) <= TOL * (1 + abs(r))
    assert_optimal(rows_of(levels), n, sparse_, lb, ub)
    assert np.all(sparse_.u >= lb - 1e-8)
    assert np.all(sparse_.u <= ub + 1e-8)


@pytest.mark.parametrize("gain", [1e2, 1e4])
def test_a_level_of_large_cost_is_solved_to_its_optimum_all_the_same(gain):
    """The sparse cascade divides a level's objective by its cost from above (the back-ends' tolerances are
    absolute); the optimum must not move: every level certified apart, and the dense cascade's costs."""
    levels, lb, ub = team_hierarchy_levels(30)
    last = levels[-1]
    levels[-1] = hqp.Level(A=last.A, b=gain * last.b, name=last.name)  # cost ~ gain^2 / 2, bounds hold u
    sol = hqp.HierarchySolver("hqp", structure="sparse").solve(levels, lb=lb, ub=ub)
    dense = hqp.HierarchySolver("hqp", structure="dense").solve(levels, lb=lb, ub=ub)
    assert sol.costs[-1] > 0.1 * gain**2  # the level is far from met
    assert_optimal(rows_of(levels), 60, sol, lb, ub)
    for c, r in zip(sol.costs, dense.costs):
        assert abs(c - r) <= TOL * (1 + abs(r))


def test_auto_takes_the_sparse_path_from_sparse_from_variables_and_a_named_dense_backend_keeps_dense():
    small, lb_s, ub_s = team_hierarchy_levels(SPARSE_FROM // 2 - 10)
    large, lb_l, ub_l = team_hierarchy_levels(SPARSE_FROM // 2 + 10)
    auto = hqp.HierarchySolver("hqp")
    assert all("(sparse)" not in s for s in auto.solve(small, lb=lb_s, ub=ub_s).level_solvers)
    large_solvers = auto.solve(large, lb=lb_l, ub=ub_l).level_solvers
    assert all(s.endswith("(sparse)") or s in (MET, MET_BELOW) for s in large_solvers)
    named = hqp.HierarchySolver("hqp", solver="daqp")
    assert all("(sparse)" not in s for s in named.solve(large, lb=lb_l, ub=ub_l).level_solvers)
    with pytest.raises(InputError, match="structure='sparse' is a path of method 'hqp'"):
        hqp.HierarchySolver("nsb", structure="sparse")
    with pytest.raises(InputError, match="structure must be"):
        hqp.HierarchySolver("hqp", structure="csr")


def test_sparse_rows_are_kept_as_they_came():
    A = sparse.random(30, 40, density=0.05, format="coo", random_state=1)
    level = hqp.Level(A=A, b=np.ones(30))
    kept, _ = level.sparse()
    assert sparse.isspmatrix_csr(kept) or isinstance(kept, sparse.csr_array | sparse.csr_matrix)
    assert kept.nnz == A.tocsr().nnz
    assert np.array_equal(kept.toarray(), level.A)


def test_a_level_the_sparse_backends_miss_falls_back_to_the_dense_cascade_on_record():
    levels, lb, ub = team_hierarchy_levels(10)
    solver = hqp.HierarchySolver("hqp", structure="sparse")
    solver.sparse_solvers = ["no_such_backend"]  # every sparse attempt misses
    sol = solver.solve(levels, lb=lb, ub=ub)
    assert sol.recovered
    assert sol.recovered[0].answered.startswith("dense cascade")
    assert sol.cascade == "dense (the sparse cascade missed)"
    dense = hqp.HierarchySolver("hqp", structure="dense").solve(levels, lb=lb, ub=ub)
    assert np.allclose(sol.costs, dense.costs, atol=1e-9)
    strict = hqp.HierarchySolver("hqp", structure="sparse", recover=False)
    strict.sparse_solvers = ["no_such_backend"]
    with pytest.raises(hqp.SolverError, match="no sparse back-end solved it"):
        strict.solve(levels, lb=lb, ub=ub)


def test_presets_and_settings_keep_the_dense_path_and_are_refused_by_the_sparse_one():
    levels, lb, ub = team_hierarchy_levels(SPARSE_FROM // 2 + 10)
    low = hqp.HierarchySolver("hqp", "piqp", accuracy="low")  # a preset is the dense back-end's
    assert all("(sparse)" not in s for s in low.solve(levels, lb=lb, ub=ub).level_solvers)
    with pytest.raises(InputError, match="apply to the dense path"):
        hqp.HierarchySolver("hqp", "piqp", structure="sparse", accuracy="low")


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 25), st.integers(1, 25), st.floats(0.0, 1.0), st.integers(0, 2**31 - 1))
def test_row_maxima_of_a_sparse_matrix_are_scipys(m, n, density, seed):
    """The rows' largest magnitudes from the CSR arrays, against scipy's own |M|.max(axis=1) (empty rows: 0)."""
    from hqp.level import _row_maxima

    M = sparse.random(m, n, density=density, format="csr", random_state=seed)
    M.data -= 0.5
    np.testing.assert_array_equal(_row_maxima(M), np.asarray(abs(M).max(axis=1).todense()).ravel())


def test_a_sparse_back_end_that_misses_a_level_is_on_record():
    """The second back-end's answer is taken, and the first one's miss is a Recovery of that level, not silent."""
    from hqp.methods.sparse_cascade import solve_sparse_cascade
    from hqp.problem import build_hierarchy
    from hqp.solver import EPSILON

    levels, lb, ub = team_hierarchy_levels(10)
    hierarchy = build_hierarchy(levels, lb=lb, ub=ub)
    # each level solved on its own in both (a level held as met goes to the first back-end only)
    plain = solve_sparse_cascade(hierarchy, ("piqp",), epsilon=EPSILON, speculation=_Never())
    missed = solve_sparse_cascade(hierarchy, ("nosuch", "piqp"), epsilon=EPSILON, speculation=_Never())
    solved = [k for k, s in enumerate(missed.level_solvers) if s == "piqp (sparse)"]
    assert solved
    assert [r.level for r in missed.recovered] == solved
    assert all("nosuch (sparse)" in r.failed[0] and r.answered == "piqp (sparse)" for r in missed.recovered)
    assert not plain.recovered
    np.testing.assert_array_equal(missed.u, plain.u)


def test_a_csr_that_repeats_an_entry_or_leaves_a_row_unsorted_is_read_as_its_sum():
    """scipy allows a CSR matrix to hold an entry twice (it means their sum) and rows out of order."""
    rng = np.random.default_rng(3)
    n = 12
    dense = rng.standard_normal((4, n)) * (rng.random((4, n)) < 0.4)
    rows, cols = np.nonzero(dense)
    vals = dense[rows, cols]
    # each entry split in two halves, the second copy listed first: duplicates, unsorted within rows
    data = np.concatenate([vals / 2, vals / 2])
    r2, c2 = np.concatenate([rows, rows]), np.concatenate([cols, cols])
    order = np.lexsort((-c2, r2))
    indptr = np.concatenate([[0], np.cumsum(np.bincount(r2, minlength=4))])
    messy = sparse.csr_matrix((data[order], c2[order], indptr), shape=(4, n))
    assert not messy.has_canonical_format
    from hqp.methods.sparse_cascade import _Rows

    rows = _Rows(n + 4)
    rows.add(messy, np.zeros(4), identity=(n, -1.0))  # the level's own rows with their slacks, as the QP gets them
    M, _ = rows.matrix()
    assert M.has_canonical_format  # each entry once: what the back-ends are handed
    np.testing.assert_array_equal(M.toarray(), np.hstack((dense, -np.eye(4))))
    b = rng.standard_normal(4)
    goal = hqp.Level(A=np.eye(n), b=rng.standard_normal(n))
    lb, ub = -np.ones(n), np.ones(n)
    got = hqp.HierarchySolver("hqp", structure="sparse").solve([hqp.Level(A=messy, b=b), goal], lb=lb, ub=ub)
    ref = hqp.HierarchySolver("hqp", structure="dense").solve([hqp.Level(A=dense, b=b), goal], lb=lb, ub=ub)
    np.testing.assert_allclose(got.u, ref.u, atol=1e-6)


class _Never(Speculation):
    """No level held as met: each solved on its own (the cascade before levels were held as met)."""

    def allowed(self, level: int) -> bool:
        return False


def _counting_qps(monkeypatch) -> list[int]:
    """Every level QP the sparse cascade hands a back-end, counted."""
    import hqp.methods.sparse_cascade as sc

    calls, solve = [], sc._solve_qp
    monkeypatch.setattr(sc, "_solve_qp", lambda problem, solvers: (calls.append(1), solve(problem, solvers))[1])
    return calls


def test_a_clearance_level_met_by_the_level_below_takes_no_qp_and_changes_no_optimum(monkeypatch):
    """30 robots: pairs closer than the clearance at u = 0, so the top level is not met where it starts; the formation
    level's point meets it. Two QPs instead of three, each level's cost the dense cascade's and the brute-force
    reference's, the point that of the cascade solving every level (within the back-end's tolerance)."""
    from hqp.methods.sparse_cascade import solve_sparse_cascade
    from hqp.problem import build_hierarchy
    from hqp.solver import EPSILON

    levels, lb, ub = team_hierarchy_levels(30)
    hierarchy = build_hierarchy(levels, lb=lb, ub=ub)
    assert (levels[0].G @ np.zeros(60) > levels[0].h).any()  # not met at the start
    calls = _counting_qps(monkeypatch)
    held = solve_sparse_cascade(hierarchy, ("piqp",), epsilon=EPSILON)
    assert held.level_solvers == (MET_BELOW, "piqp (sparse)", "piqp (sparse)")
    assert len(calls) == 2
    each = solve_sparse_cascade(hierarchy, ("piqp",), epsilon=EPSILON, speculation=_Never())
    assert each.level_solvers == ("piqp (sparse)",) * 3
    assert len(calls) == 5
    np.testing.assert_allclose(held.u, each.u, atol=1e-6)
    sol = hqp.HierarchySolver("hqp", structure="sparse").solve(levels, lb=lb, ub=ub)
    dense = hqp.HierarchySolver("hqp", structure="dense").solve(levels, lb=lb, ub=ub)
    assert sol.level_solvers[0] == MET_BELOW
    assert sol.not_met_below == ()
    for c, r in zip(sol.costs, dense.costs):
        assert abs(c - r) <= TOL * (1 + abs(r))
    assert_optimal(rows_of(levels), 60, sol, lb, ub)
    assert (levels[0].G @ sol.u <= levels[0].h + 1e-7).all()  # the rows held as met are met


def test_a_level_the_level_below_cannot_meet_is_solved_on_its_own_and_the_solver_remembers(monkeypatch):
    """|u| <= 1 mm/s: the close pairs cannot all part (the level's optimum costs > 0), so the formation level's QP
    with the clearance rows held finds no point; the level is then solved on its own, to the dense cascade's optimum,
    and a persistent solver solves it on its own in its next two solves without trying again (one QP fewer each)."""
    levels, lb, ub = team_hierarchy_levels(30)
    lb, ub = lb / 50, ub / 50
    dense = hqp.HierarchySolver("hqp", structure="dense").solve(levels, lb=lb, ub=ub)
    assert dense.costs[0] > 1e-6
    calls = _counting_qps(monkeypatch)
    solver = hqp.HierarchySolver("hqp", structure="sparse")
    sol = solver.solve(levels, lb=lb, ub=ub)
    assert sol.level_solvers == ("piqp (sparse)",) * 3
    assert not sol.recovered  # a guess that failed is not a back-end's miss
    assert sol.not_met_below == (0,)  # but it is said
    assert len(calls) == 4  # the failed guess, then the three levels
    for c, r in zip(sol.costs, dense.costs):
        assert abs(c - r) <= TOL * (1 + abs(r))
    assert_optimal(rows_of(levels), 60, sol, lb, ub)
    for expected, guessed in ((7, ()), (10, ()), (14, (0,))):  # two solves without a guess, then one again
        assert solver.solve(levels, lb=lb, ub=ub).not_met_below == guessed
        assert len(calls) == expected


def test_a_speculation_waits_twice_as_long_after_each_miss_in_a_row_up_to_its_longest():
    s = Speculation()
    assert s.allowed(0)
    assert s.allowed(1)
    waits = []
    for _ in range(8):
        s.missed(0)
        n = 0
        while not s.allowed(0):
            n += 1
        waits.append(n)
    assert waits == [2, 4, 8, 16, 32, 64, 64, 64]
    assert s.allowed(1)  # another level's guesses are its own
    s.met(0)
    s.missed(0)
    assert [s.allowed(0) for _ in range(3)] == [False, False, True]  # a met guess starts the doubling again


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 12), st.integers(1, 12), st.floats(0.0, 1.0), st.integers(0, 3), st.integers(0, 2**31 - 1))
def test_a_levels_rows_with_their_slack_columns_are_scipys_hstack(m, n, density, gap, seed):
    """[M | 0 | -I]: the level's rows, ``gap`` zero columns, then one slack column a row, against scipy's hstack."""
    from hqp.methods.sparse_cascade import _Rows

    M = sparse.random(m, n, density=density, format="csr", random_state=seed)
    rows = _Rows(n + gap + m)
    rows.add(M, np.arange(m, dtype=float), identity=(n + gap, -1.0))
    got, rhs = rows.matrix()
    if not m:
        assert got is None
        return
    expected = sparse.hstack([M, sparse.csr_matrix((m, gap)), -sparse.eye(m)]).toarray()
    np.testing.assert_array_equal(got.toarray(), expected)
    assert got.has_canonical_format
    np.testing.assert_array_equal(rhs, np.arange(m))


def test_a_nan_in_a_row_is_never_taken_as_met():
    """Python's max() drops a NaN it meets second (``max(0.0, nan)`` is 0.0): the checks of a level's answer keep it."""
    from hqp.methods.sparse_cascade import _bounds_violation, _Held
    from hqp.problem import build_hierarchy

    held = _Held()
    held.hold_met(hqp.Level(G=np.array([[1.0, 0.0]]), h=np.array([0.0])), sparse.csr_matrix([[np.nan, 0.0]]))
    assert np.isnan(held.violation(np.array([0.1, 0.0])))
    inf = np.full(2, np.inf)
    assert np.isnan(_bounds_violation(np.zeros(2), -inf, inf, sparse.csr_matrix([[np.nan, 1.0]]), np.zeros(1)))
    # a level built unchecked with a NaN, held as met by the level below: an error that names it, not an answer
    G = sparse.csr_matrix(np.array([[1.0, np.nan], [1.0, 1.0]]))
    no_rows = sparse.csr_matrix((0, 2))
    bad = hqp.Level.from_arrays(no_rows, np.zeros(0), G, np.array([-1.0, 0.5]), name="bad", check=False)
    good = hqp.Level(A=np.eye(2), b=np.array([1.0, 2.0]), name="go")
    with pytest.raises(hqp.SolverError, match=r"'bad'.*NaN or inf"):
        hqp.HierarchySolver("hqp", structure="sparse", recover=False).solve_hierarchy(build_hierarchy([bad, good]))
