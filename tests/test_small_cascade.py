"""The small cascade (Python floats, a daqp.solve a level) against the general cascade and an independent reference."""

import daqp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import conditional_optima
from strategies import hierarchies, make_case

import hqp
from hqp.backends import make_backend
from hqp.backends.base import Preset
from hqp.methods.attempts import Attempts
from hqp.methods.cascade import solve_cascade
from hqp.methods.small_cascade import SMALL, fits, solve_small_cascade
from hqp.problem import build_hierarchy
from hqp.solution import DENSE_AFTER_SMALL, SMALL_COMPILED
from hqp.solution import SMALL as SMALL_CASCADE
from hqp.solver import EPSILON

BACKEND, PRESET = make_backend("daqp", "high", {})


def _hierarchy(case):
    return build_hierarchy(case.levels(), lb=case.lb, ub=case.ub, G=case.G0, h=case.h0).well_scaled()


def _small(hierarchy, preset=PRESET, epsilon=EPSILON):
    return solve_small_cascade(hierarchy, daqp.solve, BACKEND.settings, preset, epsilon=epsilon, rcond=1e-10)


def _general(hierarchy, epsilon=EPSILON):
    attempts = Attempts(BACKEND, PRESET, "high", mu=epsilon)
    return solve_cascade(hierarchy, attempts, epsilon=epsilon, rcond=1e-10)


@settings(max_examples=200)
@given(case=hierarchies(hard_rows=False, max_n=SMALL))
def test_the_small_cascade_is_the_lexicographic_optimum_and_the_general_cascades_answer(case):
    h = _hierarchy(case)
    assert fits(h)
    small = _small(h)
    if small is None:  # declined: the general cascade answers (counted by the next test)
        return
    general = _general(h)
    assert small.optimised == general.optimised
    assert small.level_solvers == general.level_solvers  # a level met where it starts is skipped by both
    best = conditional_optima(case.rows, case.n, small.u, case.lb, case.ub)
    for k, level in enumerate(case.levels()):
        cost, reachable = level.cost(small.u), best[k]
        assert cost <= reachable + 1e-6 * (1 + abs(reachable)), f"level {k}: {cost:.10g} > {reachable:.10g}"
        # the same levels' costs as the general cascade's (the residuals of a level are unique)
        other = level.cost(general.u)
        assert abs(cost - other) <= 1e-6 * (1 + abs(other)), f"level {k}: {cost:.10g} against {other:.10g}"
    if case.lb is not None:
        assert np.all(small.u >= case.lb - 1e-9)
        assert np.all(small.u <= case.ub + 1e-9)


@pytest.mark.parametrize("inequalities", [False, True])
def test_the_small_cascade_answers_nearly_every_tiny_hierarchy(inequalities, monkeypatch):
    monkeypatch.setenv("HQP_COMPILED", "0")  # the Python cascade through the solver (tests/test_compiled_cascade.py: C)
    """Its speed is worth something only if it is taken: declines go to the general cascade (and its recoveries)."""
    rng = np.random.default_rng(20261220)
    cases = [make_case(rng, inequalities=inequalities, hard_rows=False) for _ in range(300)]
    taken = [_small(_hierarchy(c)) is not None for c in cases]
    assert sum(taken) >= 0.9 * len(cases), sum(taken)
    # and the solution says which cascade answered: the small one, or the general one after it declined
    solver = hqp.HierarchySolver("hqp", "daqp", accuracy="high")
    said = [solver.solve(c.levels(), lb=c.lb, ub=c.ub).cascade for c in cases]
    assert said == [SMALL_CASCADE if took else DENSE_AFTER_SMALL for took in taken]


def test_the_paper_case_takes_the_small_cascade_through_the_solver():
    from hqp.bench.overhead import BOUND, paper_levels

    levels, lb, ub = paper_levels(), np.full(2, -BOUND), np.full(2, BOUND)
    sol = hqp.HierarchySolver("hqp", "daqp").solve(levels, lb=lb, ub=ub)
    assert sol.cascade in (SMALL_CASCADE, SMALL_COMPILED)
    reference = _general(build_hierarchy(levels, lb=lb, ub=ub))
    np.testing.assert_allclose(sol.u, reference.u, atol=1e-12)
    assert sol.level_solvers == ("daqp", "daqp")
    assert sol.recovered == ()
    # by hand: the obstacle row asks 10 (0.08 - d) = 0.098 m/s along rhat, more than the box of 0.05 m/s gives;
    # the nearest is the box's vertex sign(rhat) 0.05, unique (both entries of rhat nonzero): the goal moves nothing
    p, po = np.array([0.13, -0.045]), np.array([0.20, -0.05])
    rhat = (p - po) / np.linalg.norm(p - po)
    assert 10.0 * (0.08 - np.linalg.norm(p - po)) > BOUND * np.abs(rhat).sum()
    np.testing.assert_allclose(sol.u, np.sign(rhat) * BOUND, atol=1e-9)


def test_a_point_it_cannot_certify_is_declined_and_the_general_cascade_answers():
    case = make_case(np.random.default_rng(3), inequalities=False, hard_rows=False)
    h = _hierarchy(case)
    assert _small(h) is not None
    # no gap at all: no point is certified, so the small cascade gives none
    assert _small(h, preset=Preset(PRESET.settings, PRESET.tolerance, 0.0)) is None
    # the solver then answers through the general cascade, with the same u
    sol = hqp.HierarchySolver("hqp", "daqp").solve(case.levels(), lb=case.lb, ub=case.ub)
    np.testing.assert_allclose(sol.u, _general(h).u, atol=1e-7)


def test_what_it_does_not_take():
    rng = np.random.default_rng(5)
    A = rng.standard_normal((2, 3))
    assert fits(build_hierarchy([hqp.Level(A=A, b=[1.0, 2.0])], lb=-np.ones(3), ub=np.ones(3)))
    assert fits(build_hierarchy([hqp.Level(G=A, h=[1.0, 2.0]), hqp.Level(A=A, b=[1.0, 2.0])]))
    many = rng.standard_normal((SMALL + 1, 3))
    assert not fits(build_hierarchy([hqp.Level(G=many, h=np.ones(SMALL + 1))]))  # more rows than SMALL
    assert not fits(build_hierarchy([hqp.Level(A=A, b=[1.0, 2.0])], G=A[:1], h=[1.0]))  # hard rows
    wide = rng.standard_normal((1, SMALL + 1))
    assert not fits(build_hierarchy([hqp.Level(A=wide, b=[1.0])]))  # more inputs than SMALL


def test_a_nan_in_the_rows_is_not_answered():
    """A NaN (rows a caller built unchecked) is not the small cascade's to judge: it declines, and the general path
    raises a SolverError listing its attempts (its polish met the NaN as LAPACK's LinAlgError, a traceback, before)."""
    from hqp.problem import Hierarchy

    level = hqp.Level.from_arrays(np.array([[np.nan, 1.0]]), np.zeros(1), np.zeros((0, 2)), np.zeros(0), check=False)
    h = Hierarchy((level,), 2, None, None, None)
    assert fits(h)
    assert _small(h) is None
    said = r"level 0 \('level 0'\): its rows contain NaN or inf \(a level built unchecked\); no back-end solved it"
    with pytest.raises(hqp.SolverError, match=said):
        _general(h)
    with pytest.raises(hqp.SolverError, match=said):
        hqp.HierarchySolver("hqp", "daqp").solve_hierarchy(h)
    finite = hqp.Level.from_arrays(np.array([[1.0, 1.0]]), np.zeros(1), np.zeros((0, 2)), np.zeros(0), check=False)
    assert _general(Hierarchy((finite,), 2, None, None, None)).u.tolist() == [0.0, 0.0]  # finite rows: no such word


def test_damping_is_the_regularisation_of_every_level():
    """With damping, each level's QP adds lambda^2 |z|^2: the same answer as the general cascade."""
    case = make_case(np.random.default_rng(11), inequalities=False, hard_rows=False)
    h = _hierarchy(case)
    eps = 0.1**2 + EPSILON
    small, general = _small(h, epsilon=eps), _general(h, epsilon=eps)
    assert small is not None
    np.testing.assert_allclose(small.u, general.u, atol=1e-7)


def test_a_level_without_rows_leaves_u_as_it_is():
    """A level whose task gave no rows this step (m = 0): its QP is the regularisation alone, z = 0."""
    empty = hqp.Level(A=np.zeros((0, 2)), b=np.zeros(0), name="off")
    goal = hqp.Level(A=np.eye(2), b=[0.3, -0.2], name="goal")
    for levels in ([empty, goal], [goal, empty]):
        h = build_hierarchy(levels, lb=-np.ones(2), ub=np.ones(2))
        small, general = _small(h), _general(h)
        assert small is not None
        assert small.optimised == general.optimised
        np.testing.assert_allclose(small.u, [0.3, -0.2], atol=1e-9)


def test_a_set_based_clearance_over_a_goal():
    """A clearance row over a goal, by hand: the goal's velocity is kept where the row allows it, else projected."""
    goal = hqp.Level(A=np.eye(2), b=[0.04, 0.0], name="goal")
    n = np.array([1.0, 0.0])  # the obstacle ahead: n^T u <= s
    for s_, expect in ((0.05, [0.04, 0.0]), (0.01, [0.01, 0.0]), (-0.02, [-0.02, 0.0])):
        clearance = hqp.Level(G=n[None, :], h=[s_], name="clearance")
        h = build_hierarchy([clearance, goal], lb=-0.05 * np.ones(2), ub=0.05 * np.ones(2))
        small = _small(h)
        assert small is not None
        np.testing.assert_allclose(small.u, expect, atol=1e-9)
        # met where it starts (u = 0 and s >= 0): no QP, as in the general cascade
        assert small.level_solvers[0] == ("none (rows met)" if s_ >= 0 else "daqp")
        assert small.level_solvers == _general(h).level_solvers


def test_a_violated_row_is_fixed_for_the_levels_below():
    """Two rows that cannot both hold: the least violation is kept, and the level below cannot undo it."""
    both = hqp.Level(G=np.array([[1.0, 0.0], [-1.0, 0.0]]), h=[-0.2, -0.2], name="conflict")  # u0 <= -0.2, u0 >= 0.2
    goal = hqp.Level(A=np.eye(2), b=[0.5, 0.3], name="goal")
    h = build_hierarchy([both, goal])
    small = _small(h)
    assert small is not None
    np.testing.assert_allclose(small.u, [0.0, 0.3], atol=1e-7)  # u0 = 0 splits the violation; u1 free for the goal
    np.testing.assert_allclose(small.u, _general(h).u, atol=1e-7)


def test_an_exception_inside_daqp_is_the_general_cascades_to_report():
    """The small cascade gives no answer; the general path's call catches it and names the level (its own test)."""

    def raising(*args, **kwargs):
        raise ValueError("a buffer DAQP did not like")

    h = build_hierarchy([hqp.Level(A=np.eye(2), b=[0.1, 0.2])], lb=-np.ones(2), ub=np.ones(2))
    assert solve_small_cascade(h, raising, {}, PRESET, epsilon=EPSILON, rcond=1e-10) is None


@settings(max_examples=100)
@given(case=hierarchies(hard_rows=False), free=st.lists(st.booleans(), min_size=6, max_size=6))
def test_bounds_with_infinite_sides(case, free):
    """Some inputs unbounded (a side of inf): the rows those bounds give are as the general cascade's."""
    if case.lb is None:
        return
    mask = np.array(free[: case.n])
    case.lb, case.ub = np.where(mask, -np.inf, case.lb), np.where(mask[::-1], np.inf, case.ub)
    h = _hierarchy(case)
    small = _small(h)
    if small is None:
        return
    general = _general(h)
    for k, level in enumerate(case.levels()):
        cost, other = level.cost(small.u), level.cost(general.u)
        assert abs(cost - other) <= 1e-6 * (1 + abs(other)), f"level {k}: {cost:.10g} against {other:.10g}"
    assert np.all(small.u >= case.lb - 1e-9)
    assert np.all(small.u <= case.ub + 1e-9)
