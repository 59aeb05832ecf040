"""The weighted method (paper Eq. 9): motor schema and layered recovered through weights."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import hqp


def velocity_tasks(vs, alphas):
    return [hqp.Level(A=np.eye(len(v)), b=v, alpha=a) for v, a in zip(vs, alphas)]


@given(st.integers(0, 2**32 - 1), st.integers(2, 4))
def test_identity_tasks_give_the_normalised_weighted_sum(seed, K):
    rng = np.random.default_rng(seed)
    vs = [rng.standard_normal(2) for _ in range(K)]
    alphas = rng.uniform(0.1, 3.0, K)
    expected = sum(a * v for a, v in zip(alphas, vs)) / alphas.sum()
    closed = hqp.solve(velocity_tasks(vs, alphas), method="weighted")
    np.testing.assert_allclose(closed.u, expected, atol=1e-10)
    for solver in ("daqp", "proxqp", "quadprog"):
        qp = hqp.solve(velocity_tasks(vs, alphas), method="weighted", solver=solver)
        np.testing.assert_allclose(qp.u, expected, atol=1e-6)


def test_paper_figure_7_weights():
    v1, v2 = np.array([0.03, 0.01]), np.array([0.0, 0.05])
    u = hqp.solve(velocity_tasks([v1, v2], [1.2, 0.4]), method="weighted").u
    np.testing.assert_allclose(u, (1.2 * v1 + 0.4 * v2) / 1.6, atol=1e-12)


@pytest.mark.parametrize("k", [0, 1, 2])
def test_one_hot_weights_select_the_task(k):
    vs = [np.array([1.0, 0.0]), np.array([0.0, 2.0]), np.array([-1.0, -1.0])]
    alphas = np.zeros(3)
    alphas[k] = 1.0
    np.testing.assert_allclose(hqp.solve(velocity_tasks(vs, alphas), method="weighted").u, vs[k], atol=1e-10)
    u = hqp.solve(velocity_tasks(vs, alphas), method="weighted", solver="daqp").u
    np.testing.assert_allclose(u, vs[k], atol=1e-8)


def test_weighted_with_bounds_and_inequalities_matches_a_hand_solution():
    # minimise (u1 - 2)^2 + (u2 - 2)^2 with u1 + u2 <= 1 as a soft row of weight 1, u <= 0.8
    levels = [hqp.Level(A=np.eye(2), b=[2.0, 2.0]), hqp.Level(G=[[1.0, 1.0]], h=[1.0])]
    u = hqp.solve(levels, method="weighted", solver="daqp", ub=[0.8, 0.8]).u
    # by symmetry u1 = u2 = t; cost (t-2)^2*2 + (2t-1)^2 (t > 0.5) -> t = 1, clipped to 0.8
    np.testing.assert_allclose(u, [0.8, 0.8], atol=1e-8)
    u = hqp.solve(levels, method="weighted", solver="daqp").u
    np.testing.assert_allclose(u, [1.0, 1.0], atol=1e-8)


def test_per_row_weights_inside_a_level_shape_the_compromise():
    level = hqp.Level(A=[[1.0], [1.0]], b=[0.0, 3.0], row_weights=[1.0, 2.0])
    for method in ("strict", "nsb", "weighted"):
        assert hqp.solve([level], method=method).u[0] == pytest.approx(2.0)
    assert hqp.solve([level], method="hqp").u[0] == pytest.approx(2.0, abs=1e-8)


def test_weighted_with_bounds_only_is_the_clipped_least_squares():
    # no inequality rows, only bounds: the box-constrained least squares of u = (3, 3) is (1, 1)
    for solver in ("daqp", "proxqp", "quadprog", "osqp"):
        u = hqp.solve([hqp.Level(A=np.eye(2), b=[3.0, 3.0])], method="weighted", solver=solver, ub=[1, 1]).u
        np.testing.assert_allclose(u, [1.0, 1.0], atol=1e-5)
