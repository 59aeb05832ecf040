"""The QP cascade (method="hqp") against independent references, on every installed back-end."""

import numpy as np
import pytest
from hypothesis import given
from reference import conditional_optima
from strategies import hierarchies, make_case

import hqp

# Per-back-end tolerance on level costs: cost <= best reachable + TOL * (1 + best), at the
# default accuracy ("high"). The exact back-ends are held to the guarantee of docs/engine.md;
# first-order OSQP is the loosest (measured worst 2.2e-6 on the random set).
TOL = {
    "daqp": 1e-6,
    "quadprog": 1e-6,
    "proxqp": 1e-6,
    "clarabel": 1e-6,
    "piqp": 1e-6,
    "highs": 1e-6,
    "osqp": 1e-5,
}
BACKENDS = list(TOL)


def assert_lexicographically_optimal(case, sol, tol):
    """Feasible, and no level could do better than ``tol`` while the levels above keep their values."""
    best = conditional_optima(case.rows, case.n, sol.u, case.lb, case.ub, case.G0, case.h0)
    for k, (c, r) in enumerate(zip(sol.costs, best)):
        assert c <= r + tol * (1 + abs(r)), f"level {k}: cost {c:.10g}, best reachable {r:.10g}"


def assert_lexicographically_equal(costs, ref, tol):
    """Compare level by level; the first level that differs decides."""
    for k, (c, r) in enumerate(zip(costs, ref)):
        assert abs(c - r) <= tol * (1 + abs(r)), f"level {k}: cost {c:.10g}, reference {r:.10g}"


def case_args(case):
    return dict(lb=case.lb, ub=case.ub, G=case.G0, h=case.h0)


@pytest.mark.parametrize("solver", BACKENDS)
@given(case=hierarchies())
def test_hqp_is_the_lexicographic_optimum(solver, case):
    sol = hqp.solve(case.levels(), method="hqp", solver=solver, **case_args(case))  # never refused
    assert_lexicographically_optimal(case, sol, TOL[solver])
    for k, report in enumerate(sol.levels):
        assert report.name == f"L{k}"
    if case.lb is not None:
        assert np.all(sol.u >= case.lb - 10 * TOL[solver])
        assert np.all(sol.u <= case.ub + 10 * TOL[solver])
    if case.G0 is not None:
        assert np.all(case.G0 @ sol.u <= case.h0 + 10 * TOL[solver])


@given(case=hierarchies(inequalities=False, bounds=False, hard_rows=False))
def test_equality_only_hqp_matches_strict(case):
    strict = hqp.solve(case.levels(), method="strict")
    cascade = hqp.solve(case.levels(), method="hqp", solver="daqp")
    assert_lexicographically_equal(cascade.costs, strict.costs, 1e-7)


def test_daqp_native_hierarchy_is_mostly_the_lexicographic_optimum():
    """DAQP's own hierarchy is a fast alternative, not a reference: its measured miss rate is bounded.

    Measured here on 300 random hierarchies: no failure, 2 misses (equality-only hierarchies
    where a conflicting, dependent level makes DAQP leave the last free direction unused).
    """
    misses = 0
    total = 0
    for seed in range(60):
        for flags in ({}, dict(inequalities=False, bounds=False, hard_rows=False)):
            case = make_case(np.random.default_rng(seed), **flags)
            sol = hqp.solve(case.levels(), method="hqp", solver="daqp_hierarchical", **case_args(case))
            try:
                assert_lexicographically_optimal(case, sol, 1e-5)
            except AssertionError:
                misses += 1
            total += 1
    assert misses <= 3, f"DAQP's hierarchy missed the optimum on {misses} of {total} hierarchies"


def test_daqp_native_hierarchy_on_the_paper_case():
    levels = [hqp.Level(A=[0.6, 0.8], b=[0.5]), hqp.Level(A=np.eye(2), b=[0.3, -0.4])]
    strict = hqp.solve(levels, method="strict")
    native = hqp.solve(levels, method="hqp", solver="daqp_hierarchical", lb=[-1, -1], ub=[1, 1])
    np.testing.assert_allclose(native.u, strict.u, atol=1e-6)


def test_conflicting_levels_keep_the_higher_one():
    # u1 = 1 (top) against u1 = -1 (below), with u2 free: the lower level loses entirely in u1
    levels = [hqp.Level(A=[1.0, 0.0], b=[1.0]), hqp.Level(A=np.eye(2), b=[-1.0, 3.0])]
    for solver in BACKENDS:
        np.testing.assert_allclose(hqp.solve(levels, solver=solver).u, [1.0, 3.0], atol=1e-4)


def test_inequality_level_binds_only_near_its_bound():
    # level 0: u1 <= 0.5 (set-based); level 1: reach u = (1, 1)
    levels = [hqp.Level(G=[[1.0, 0.0]], h=[0.5]), hqp.Level(A=np.eye(2), b=[1.0, 1.0])]
    np.testing.assert_allclose(hqp.solve(levels).u, [0.5, 1.0], atol=1e-8)
    levels = [hqp.Level(G=[[1.0, 0.0]], h=[2.0]), hqp.Level(A=np.eye(2), b=[1.0, 1.0])]
    np.testing.assert_allclose(hqp.solve(levels).u, [1.0, 1.0], atol=1e-8)


def test_infeasible_inequality_level_is_least_violated_and_held():
    # level 0 asks u1 <= -1 and u1 >= 1: best is u1 = 0 with both violated by 1; level 1 cannot undo it
    levels = [hqp.Level(G=[[1.0, 0.0], [-1.0, 0.0]], h=[-1.0, -1.0]), hqp.Level(A=np.eye(2), b=[5.0, 2.0])]
    for solver in BACKENDS:
        sol = hqp.solve(levels, solver=solver)
        np.testing.assert_allclose(sol.u, [0.0, 2.0], atol=1e-3)
        np.testing.assert_allclose(sol.levels[0].violation, [1.0, 1.0], atol=1e-3)


def test_bounds_hold_under_every_level():
    levels = [hqp.Level(A=np.eye(2), b=[3.0, -3.0])]
    for solver in BACKENDS:
        sol = hqp.solve(levels, solver=solver, lb=[-1, -1], ub=[1, 1])
        np.testing.assert_allclose(sol.u, [1.0, -1.0], atol=1e-5)


def test_empty_null_space_stops_early():
    levels = [
        hqp.Level(A=np.eye(3), b=[1.0, 2.0, 3.0]),
        hqp.Level(A=[1.0, 1.0, 1.0], b=[0.0]),
        hqp.Level(G=[[1.0, 0.0, 0.0]], h=[0.0]),
    ]
    sol = hqp.solve(levels, solver="daqp")
    np.testing.assert_allclose(sol.u, [1.0, 2.0, 3.0], atol=1e-9)
    assert [r.optimised for r in sol.levels] == [True, False, False]


def test_held_rows_are_held_as_they_are_without_a_margin():
    # the wall u1 + u2 <= 0.5 is met at level 0 and held at level 1, which pulls into it
    levels = [hqp.Level(G=[[1.0, 1.0]], h=[0.5]), hqp.Level(A=np.eye(2), b=[1.0, 1.0])]
    for solver in BACKENDS:
        sol = hqp.solve(levels, solver=solver)
        assert sol.hold_tolerance == 0.0, solver
        assert sol.levels[0].violation[0] <= 1e-12, solver  # on the wall, not past it (an answer past it is refined)
        np.testing.assert_allclose(sol.u, [0.25, 0.25], atol=1e-5)
    unheld = hqp.solve([hqp.Level(A=np.eye(2), b=[1.0, 1.0])])
    assert unheld.hold_tolerance == 0.0


def test_warm_started_solver_matches_cold_solves_over_a_sequence():
    rng = np.random.default_rng(7)
    for solver in ("proxqp", "osqp"):
        loop = hqp.HierarchySolver("hqp", solver)
        for _ in range(20):
            J = rng.standard_normal((1, 2))
            levels = [hqp.Level(A=J, b=rng.standard_normal(1)), hqp.Level(A=np.eye(2), b=rng.standard_normal(2))]
            warm = loop.solve(levels, lb=[-1, -1], ub=[1, 1])
            cold = hqp.solve(levels, solver="daqp", lb=[-1, -1], ub=[1, 1])
            assert_lexicographically_equal(warm.costs, cold.costs, TOL[solver])


def test_sparse_rows_in_any_format_solve_as_their_dense_copies():
    import scipy.sparse as sp

    rng = np.random.default_rng(11)
    A1, A2, G = rng.standard_normal((2, 6)), rng.standard_normal((3, 6)), rng.standard_normal((2, 6))
    b1, b2, h = rng.standard_normal(2), rng.standard_normal(3), np.ones(2)
    dense = hqp.solve([hqp.Level(A=A1, b=b1), hqp.Level(A=A2, b=b2, G=G, h=h)], G=G, h=h + 1.0)
    for fmt in (sp.csr_matrix, sp.csc_matrix, sp.coo_matrix, sp.lil_matrix, sp.csr_array):
        levels = [hqp.Level(A=fmt(A1), b=b1), hqp.Level(A=fmt(A2), b=b2, G=fmt(G), h=h)]
        np.testing.assert_array_equal(hqp.solve(levels, G=fmt(G), h=h + 1.0).u, dense.u)


@pytest.mark.filterwarnings("ignore:Converted matrix")  # qpsolvers, making the reference's rows sparse for clarabel
@pytest.mark.parametrize("structure", ["dense", "sparse"])
@pytest.mark.parametrize("seed", range(6))
def test_a_level_met_at_the_point_above_is_not_solved_and_changes_nothing(structure, seed):
    """Rows all met at u = 0 (h > 0): no QP for them (level_solvers says so), u the direct QP's under them."""
    import qpsolvers

    from hqp.methods.cascade import MET

    rng = np.random.default_rng(seed)
    n = 6
    G1, h1 = rng.normal(size=(5, n)), rng.uniform(0.05, 0.3, 5)
    A2, b2 = rng.normal(size=(3, n)), rng.normal(size=3)
    G3 = rng.normal(size=(2, n))
    h3 = np.abs(G3).sum(axis=1) * 0.4 + 0.05  # met anywhere in the box: at level 2's point too
    A4, b4 = rng.normal(size=(4, n)), 3 * rng.normal(size=4)
    lb, ub = np.full(n, -0.4), np.full(n, 0.4)
    levels = [hqp.Level(G=G1, h=h1), hqp.Level(A=A2, b=b2), hqp.Level(G=G3, h=h3), hqp.Level(A=A4, b=b4)]
    sol = hqp.HierarchySolver("hqp", structure=structure).solve(levels, lb=lb, ub=ub)
    assert sol.level_solvers[0] == MET
    # the reference: level by level, the rows above as constraints, by other back-ends
    eps = 1e-9
    u2 = qpsolvers.solve_qp(A2.T @ A2 + eps * np.eye(n), -A2.T @ b2, G1, h1, lb=lb, ub=ub, solver="quadprog")
    G13 = np.vstack([G1, G3])
    h13 = np.concatenate([h1, h3])
    u4 = qpsolvers.solve_qp(
        A4.T @ A4 + eps * np.eye(n), -A4.T @ b4, G13, h13, A2, A2 @ u2, lb=lb, ub=ub, solver="clarabel"
    )  # an interior point: quadprog refuses the equality rows when level 2 ends on a bound
    assert sol.level_solvers[2] == MET
    np.testing.assert_allclose(A2 @ sol.u, A2 @ u2, atol=1e-6)
    assert 0.5 * np.sum((A4 @ sol.u - b4) ** 2) == pytest.approx(0.5 * np.sum((A4 @ u4 - b4) ** 2), abs=1e-5)
