"""The compiled small cascade (C, DAQP's C API) against the Python one, the general cascade and a reference."""

import daqp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import conditional_optima
from strategies import hierarchies, make_case

import hqp
from hqp.backends import make_backend
from hqp.backends.direct import DaqpBackend
from hqp.methods import compiled_cascade
from hqp.methods.attempts import Attempts
from hqp.methods.cascade import solve_cascade
from hqp.methods.compiled_cascade import (
    COMPILED_UP_TO,
    UNREADABLE,
    Declined,
    compiled_fits,
    compiled_retry,
    compiled_settings,
    compiled_view,
    solve_compiled_cascade,
)
from hqp.methods.small_cascade import SMALL, fits, solve_small_cascade
from hqp.problem import Hierarchy, build_hierarchy
from hqp.solution import DENSE_AFTER_SMALL, SMALL_COMPILED
from hqp.solution import SMALL as PYTHON_SMALL
from hqp.solver import EPSILON

BACKEND, PRESET = make_backend("daqp", "high", {})


def test_the_extension_is_built_with_the_python_modules_tolerances():
    # the package's install builds it wherever a C compiler is (CI's clean clone included); STATUS says why not
    assert compiled_cascade.available(), compiled_cascade.STATUS
    assert compiled_cascade.STATUS == "built"


def _hierarchy(case):
    return build_hierarchy(case.levels(), lb=case.lb, ub=case.ub, G=case.G0, h=case.h0).well_scaled()


#: DAQP's retry of a level it misses, as a solver with recovery asks it
RETRY = compiled_retry(BACKEND)


def _compiled(hierarchy, gap=PRESET.gap, epsilon=EPSILON, retry=RETRY):
    """The compiled cascade's CascadeResult, or None where it declined (the reason checked to be said)."""
    native = compiled_settings(BACKEND.settings)
    out = solve_compiled_cascade(hierarchy, native, PRESET.tolerance, gap, epsilon=epsilon, rcond=1e-10, retry=retry)
    if isinstance(out, Declined):
        assert out.reason  # a decline says why (Solution.declined)
        return None
    return out


def _python(hierarchy, epsilon=EPSILON):
    return solve_small_cascade(hierarchy, daqp.solve, BACKEND.settings, PRESET, epsilon=epsilon, rcond=1e-10)


@settings(max_examples=300)
@given(case=hierarchies(hard_rows=False, max_n=SMALL))
def test_the_compiled_cascade_is_the_lexicographic_optimum_and_the_python_cascades_answer(case):
    h = _hierarchy(case)
    assert fits(h)
    compiled = _compiled(h)
    if compiled is None:  # declined: the general cascade answers (counted by the next test)
        return
    best = conditional_optima(case.rows, case.n, compiled.u, case.lb, case.ub)
    python = _python(h)
    for k, level in enumerate(case.levels()):
        cost, reachable = level.cost(compiled.u), best[k]
        assert cost <= reachable + 1e-6 * (1 + abs(reachable)), f"level {k}: {cost:.10g} > {reachable:.10g}"
        if python is not None:  # each level's residuals are unique: its cost is the Python cascade's
            other = level.cost(python.u)
            assert abs(cost - other) <= 1e-6 * (1 + abs(other)), f"level {k}: {cost:.10g} against {other:.10g}"
    if python is not None:
        assert compiled.level_solvers == python.level_solvers
        assert compiled.optimised == python.optimised
    if case.lb is not None:
        assert np.all(compiled.u >= case.lb - 1e-9)
        assert np.all(compiled.u <= case.ub + 1e-9)


@settings(max_examples=150, deadline=None)
@given(case=hierarchies(hard_rows=True, max_n=16))
def test_with_hard_rows_and_more_inputs_it_is_the_lexicographic_optimum_under_them(case):
    """More than the Python cascade takes: hard rows G u <= h under every level, up to COMPILED_UP_TO inputs."""
    h = _hierarchy(case)
    assert compiled_fits(h)
    compiled = _compiled(h)
    if compiled is None:
        return
    best = conditional_optima(case.rows, case.n, compiled.u, case.lb, case.ub, case.G0, case.h0)
    for k, level in enumerate(case.levels()):
        cost, reachable = level.cost(compiled.u), best[k]
        assert cost <= reachable + 1e-6 * (1 + abs(reachable)), f"level {k}: {cost:.10g} > {reachable:.10g}"
    if case.G0 is not None:
        assert np.all(case.G0 @ compiled.u <= case.h0 + 1e-7 * np.linalg.norm(case.G0, axis=1))
    if case.lb is not None:
        assert np.all(compiled.u >= case.lb - 1e-9)
        assert np.all(compiled.u <= case.ub + 1e-9)


@settings(max_examples=100, deadline=None)
@given(case=hierarchies(hard_rows=True, max_n=16), exponents=st.lists(st.integers(-40, 40), min_size=6, max_size=6))
def test_rows_read_scaled_give_the_scaled_hierarchys_answer_to_the_bit(case, exponents):
    """The rows read scaled (the solver's path: no scaled levels made) against the levels ``well_scaled`` makes."""
    levels = [
        hqp.Level(A=lv.A * 2.0**e, b=lv.b * 2.0**e, G=lv.G * 2.0**e, h=lv.h * 2.0**e, row_weights=lv.row_weights)
        for lv, e in zip(case.levels(), exponents)
    ]
    given_rows = build_hierarchy(levels, lb=case.lb, ub=case.ub, G=case.G0, h=case.h0)
    made = given_rows.well_scaled()
    assert (compiled_view(given_rows).scales is None) == (made is given_rows)
    assert compiled_view(made).scales is None  # its levels' rows are of about one size
    native = compiled_settings(BACKEND.settings)
    read = solve_compiled_cascade(given_rows, native, PRESET.tolerance, PRESET.gap, epsilon=EPSILON, rcond=1e-10)
    ref = solve_compiled_cascade(made, native, PRESET.tolerance, PRESET.gap, epsilon=EPSILON, rcond=1e-10)
    assert type(read) is type(ref)
    if isinstance(ref, Declined):
        assert read == ref
    else:
        assert read.u.tobytes() == ref.u.tobytes()
        assert (read.level_solvers, read.iterations) == (ref.level_solvers, ref.iterations)


@pytest.mark.parametrize("n", [24, COMPILED_UP_TO])
def test_at_its_largest_it_is_the_general_cascades_answer(n):
    rng = np.random.default_rng([20261221, n])
    taken = 0
    for _ in range(12):
        case = make_case(rng, hard_rows=True, max_n=n)
        h = _hierarchy(case)
        compiled = _compiled(h)
        if compiled is None:
            continue
        taken += 1
        general = solve_cascade(h, Attempts(BACKEND, PRESET, "high", mu=EPSILON), epsilon=EPSILON, rcond=1e-10)
        for k, level in enumerate(case.levels()):
            cost, other = level.cost(compiled.u), level.cost(general.u)
            assert abs(cost - other) <= 1e-6 * (1 + abs(other)), f"level {k}: {cost:.10g} against {other:.10g}"
    assert taken >= 10


def test_what_it_takes_and_what_it_leaves_to_the_general_cascade():
    rng = np.random.default_rng(6)
    wide = rng.standard_normal((2, COMPILED_UP_TO))
    assert compiled_fits(build_hierarchy([hqp.Level(A=wide, b=[1.0, 2.0])], G=wide[:1], h=[1.0]))
    wider = rng.standard_normal((1, COMPILED_UP_TO + 1))
    assert not compiled_fits(build_hierarchy([hqp.Level(A=wider, b=[1.0])]))
    tall = rng.standard_normal((COMPILED_UP_TO + 1, 3))
    assert not compiled_fits(build_hierarchy([hqp.Level(G=tall, h=np.ones(COMPILED_UP_TO + 1))]))
    level = hqp.Level(A=rng.standard_normal((1, 12)), b=[1.0])
    sol = hqp.HierarchySolver("hqp", "daqp").solve([level], G=-np.eye(12)[:1], h=[0.0])  # 12 inputs, a hard row
    assert sol.cascade == SMALL_COMPILED


def test_hard_rows_that_admit_no_u_are_the_general_cascades_to_prove():
    """u1 <= -1 and -u1 <= -1: DAQP finds no point, the compiled cascade declines, the general one names the rows."""
    level = hqp.Level(A=np.eye(2), b=[0.0, 0.0])
    with pytest.raises(hqp.InfeasibleError, match="rows 0, 1 of G u <= h"):
        hqp.HierarchySolver("hqp", "daqp").solve([level], G=[[1.0, 0.0], [-1.0, 0.0]], h=[-1.0, -1.0])


@pytest.mark.parametrize("inequalities", [False, True])
def test_it_answers_nearly_every_tiny_hierarchy_and_the_solution_says_which_cascade_did(inequalities):
    rng = np.random.default_rng(20261221)
    cases = [make_case(rng, inequalities=inequalities, hard_rows=False, max_n=SMALL) for _ in range(300)]
    taken = [_compiled(_hierarchy(c)) is not None for c in cases]
    assert sum(taken) >= 0.9 * len(cases), sum(taken)
    solver = hqp.HierarchySolver("hqp", "daqp")
    said = [solver.solve(c.levels(), lb=c.lb, ub=c.ub).cascade for c in cases]
    assert said == [SMALL_COMPILED if took else DENSE_AFTER_SMALL for took in taken]


def test_the_paper_case_through_the_solver_is_the_box_vertex():
    from hqp.bench.overhead import BOUND, paper_levels

    levels, lb, ub = paper_levels(), np.full(2, -BOUND), np.full(2, BOUND)
    sol = hqp.HierarchySolver("hqp", "daqp").solve(levels, lb=lb, ub=ub)
    assert sol.cascade == SMALL_COMPILED
    assert sol.level_solvers == ("daqp", "daqp")
    assert sol.iterations > 0  # DAQP's C calls, counted
    assert sol.solve_time > 0.0  # and timed
    # by hand (tests/test_small_cascade.py): the obstacle row asks more than the box gives; the nearest point is
    # the box's vertex sign(rhat) 0.05
    p, po = np.array([0.13, -0.045]), np.array([0.20, -0.05])
    rhat = (p - po) / np.linalg.norm(p - po)
    np.testing.assert_allclose(sol.u, np.sign(rhat) * BOUND, atol=1e-9)
    assert hqp.solve(levels, lb=lb, ub=ub).cascade == SMALL_COMPILED  # the one-shot call too


def test_dependent_rows_fix_one_direction_in_the_null_space():
    """Three rows of rank two (the third the sum of the others) take the Jacobi SVD's path and its rank test."""
    rng = np.random.default_rng(8)
    A = rng.standard_normal((2, 5))
    A = np.vstack([A, A[0] + A[1]])
    b = np.array([1.0, -0.5, 0.5])  # consistent: the third side the sum of the others
    goal = rng.standard_normal(5)
    levels = [hqp.Level(A=A, b=b), hqp.Level(A=np.eye(5), b=goal)]
    h = build_hierarchy(levels)
    compiled = _compiled(h)
    assert compiled is not None
    # closed form: u = A+ b + (I - A+ A) goal (the first level met exactly, the goal's projection on its null space)
    pinv = np.linalg.pinv(A)
    expected = pinv @ b + (np.eye(5) - pinv @ A) @ goal
    np.testing.assert_allclose(compiled.u, expected, atol=1e-7)


def test_rows_it_cannot_read_in_place_go_to_the_python_small_cascade():
    A = np.asfortranarray(np.array([[1.0, 2.0], [3.0, 4.0]]))  # not C-contiguous
    level = hqp.Level.from_arrays(A, np.ones(2), np.zeros((0, 2)), np.zeros(0))
    h = Hierarchy((level,), 2, None, None, None)
    assert _compiled(h) is UNREADABLE
    sol = hqp.HierarchySolver("hqp", "daqp").solve_hierarchy(h)
    assert sol.cascade == PYTHON_SMALL
    assert "could not read the rows in place" in sol.declined  # the fallback is said
    np.testing.assert_allclose(sol.u, np.linalg.solve(A, np.ones(2)), atol=1e-7)
    wide = np.asfortranarray(np.eye(12))  # beyond the Python small cascade: the general one, said too
    big = hqp.Level.from_arrays(wide, np.ones(12), np.zeros((0, 12)), np.zeros(0))
    sol = hqp.HierarchySolver("hqp", "daqp").solve_hierarchy(Hierarchy((big,), 12, None, None, None))
    assert sol.cascade == "dense"
    assert "could not read the rows in place" in sol.declined
    np.testing.assert_allclose(sol.u, np.ones(12), atol=1e-7)


def test_arrays_of_sizes_that_do_not_match_are_not_read_past_their_end():
    """Level.from_arrays trusts its caller: a b shorter than A's rows is refused by the C, not read beyond."""
    level = hqp.Level.from_arrays(np.ones((2, 2)), np.ones(1), np.zeros((0, 2)), np.zeros(0), check=False)
    assert _compiled(Hierarchy((level,), 2, None, None, None)) is UNREADABLE
    weights = hqp.Level.from_arrays(np.ones((2, 2)), np.ones(2), np.zeros((0, 2)), np.zeros(0), row_weights=np.ones(1))
    assert _compiled(Hierarchy((weights,), 2, None, None, None)) is UNREADABLE


def test_hqp_compiled_0_takes_the_python_small_cascade(monkeypatch):
    from hqp.bench.overhead import BOUND, paper_levels

    levels, lb, ub = paper_levels(), np.full(2, -BOUND), np.full(2, BOUND)
    monkeypatch.setenv("HQP_COMPILED", "0")
    python = hqp.HierarchySolver("hqp", "daqp").solve(levels, lb=lb, ub=ub)
    assert python.cascade == PYTHON_SMALL
    assert hqp.solve(levels, lb=lb, ub=ub).cascade == PYTHON_SMALL  # the one-shot's kept solvers know it too
    monkeypatch.setenv("HQP_COMPILED", "1")
    compiled = hqp.HierarchySolver("hqp", "daqp").solve(levels, lb=lb, ub=ub)
    assert compiled.cascade == SMALL_COMPILED
    np.testing.assert_allclose(compiled.u, python.u, atol=1e-12)
    monkeypatch.setenv("HQP_COMPILED", "yes")
    with pytest.raises(hqp.InputError, match="HQP_COMPILED: expected 0 or 1, found 'yes'"):
        hqp.HierarchySolver("hqp", "daqp")


def test_the_back_ends_settings_reach_daqps_c_call():
    """One iteration is too few for the paper's case: the C call stops, the cascade declines, the general one solves."""
    from hqp.bench.overhead import BOUND, paper_levels

    levels, lb, ub = paper_levels(), np.full(2, -BOUND), np.full(2, BOUND)
    sol = hqp.HierarchySolver("hqp", "daqp", iter_limit=1).solve(levels, lb=lb, ub=ub)
    assert sol.cascade == DENSE_AFTER_SMALL
    assert sol.declined.startswith("level 0: DAQP's exit flag -")  # DAQP's iteration limit, named
    assert compiled_settings({"not_a_daqp_setting": 1}) is None  # the Python small cascade then takes them


def test_a_certificate_it_cannot_meet_or_a_nan_declines():
    case = make_case(np.random.default_rng(3), inequalities=False, hard_rows=False)
    h = _hierarchy(case)
    assert _compiled(h) is not None
    assert _compiled(h, gap=0.0) is None  # no gap: no point is certified
    native = compiled_settings(BACKEND.settings)
    said = solve_compiled_cascade(h, native, PRESET.tolerance, 0.0, epsilon=EPSILON, rcond=1e-10)
    assert said == Declined("level 0: its point not certified as DAQP gave it")
    # with DAQP's retry asked: a point its retry gives is held to the same certificate, and declined alike
    said = solve_compiled_cascade(h, native, PRESET.tolerance, 0.0, epsilon=EPSILON, rcond=1e-10, retry=RETRY)
    assert said == Declined("level 0: its point not certified, and its point not certified with its retry settings")
    level = hqp.Level.from_arrays(np.array([[np.nan, 1.0]]), np.zeros(1), np.zeros((0, 2)), np.zeros(0), check=False)
    assert _compiled(Hierarchy((level,), 2, None, None, None)) is None


def test_damping_is_the_regularisation_of_every_level():
    case = make_case(np.random.default_rng(11), inequalities=False, hard_rows=False)
    h = _hierarchy(case)
    eps = 0.1**2 + EPSILON
    compiled, python = _compiled(h, epsilon=eps), _python(h, epsilon=eps)
    assert compiled is not None
    assert python is not None
    np.testing.assert_allclose(compiled.u, python.u, atol=1e-7)


def _feasible_with_retries(count):
    """Hierarchies of ``hqp.bench.problems.feasible_problem`` (seeds no other test uses) up to 64 inputs."""
    from hqp.bench.problems import feasible_problem

    return [feasible_problem(seed).hierarchies[0] for seed in range(91000, 91000 + count)]


def test_a_level_daqp_misses_is_asked_again_with_its_retry_settings_and_the_solution_says_so():
    """The general cascade's first recovery, in C: DAQP's proximal iterations where it called a level infeasible,
    or gave a point the certificate did not accept."""
    solver = hqp.HierarchySolver("hqp", "daqp")
    strict = hqp.HierarchySolver("hqp", "daqp", recover=False)
    retried = 0
    missed = {DaqpBackend.status(flag) for flag in range(-8, 0)} | {"optimality not certified"}
    seen = set()
    for hr in _feasible_with_retries(60):
        levels, bounds = hr.as_levels(), hr.bounds()
        sol = solver.solve(levels, **bounds)
        if sol.cascade != SMALL_COMPILED or not sol.recovered:
            continue
        retried += 1
        for rec in sol.recovered:  # as the general cascade's recovery words it
            first = rec.failed[0].removeprefix("daqp: ")
            assert first in missed
            seen.add(first)
            assert rec.answered == "daqp with eps_prox=0.0001, eta_prox=1e-10"
            assert sol.level_solvers[rec.level] == "daqp"
        # the answer is the lexicographic optimum (the independent reference) ...
        best = conditional_optima(hr.levels, hr.n, sol.u, hr.lb, hr.ub, hr.G, hr.h)
        for k, level in enumerate(levels):
            cost, reachable = level.cost(sol.u), best[k]
            assert cost <= reachable + 1e-6 * (1 + abs(reachable)), f"level {k}: {cost:.10g} > {reachable:.10g}"
        # ... and without recovery the compiled cascade does not retry: it declines the miss, and the general
        # cascade (another null-space basis, where DAQP may not miss) answers without recovering, or raises
        try:
            other = strict.solve(levels, **bounds)
        except hqp.SolverError:
            continue
        assert other.cascade == DENSE_AFTER_SMALL
        assert other.recovered == ()
    assert retried >= 5, retried  # the retry is exercised, not only allowed
    assert {"infeasible", "optimality not certified"} <= seen, seen  # for both kinds of miss


def test_a_miss_its_retry_does_not_answer_declines_and_says_both():
    native = compiled_settings({**BACKEND.settings, "iter_limit": 1})
    retry = compiled_retry(make_backend("daqp", "high", {"iter_limit": 1})[0])
    from hqp.bench.overhead import BOUND, paper_levels

    h = build_hierarchy(paper_levels(), lb=np.full(2, -BOUND), ub=np.full(2, BOUND))
    said = solve_compiled_cascade(h, native, PRESET.tolerance, PRESET.gap, epsilon=EPSILON, rcond=1e-10, retry=retry)
    assert isinstance(said, Declined)
    both = "level 0: DAQP's exit flag -4, and DAQP's exit flag -4 with its retry settings"
    assert said.reason.startswith(both), said.reason
