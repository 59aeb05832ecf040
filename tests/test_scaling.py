"""Rows of any size: a level's answer does not depend on the units its rows are written in.

Multiplying a level's rows (``A`` with ``b``, ``G`` with ``h``) by one positive number does
not change the lexicographic optimum. The QP cascade's regularisation and its back-ends'
tolerances are absolute, so before the fix a level of rows 1e-5 in size was answered far
off (u = 0.25 for 0.5, on DAQP). The reference is the strict recursion (its rank test
is relative: it does not care) and the same hierarchy written in rows of size one.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hqp

SCALES = st.sampled_from([1e-8, 1e-5, 1e-3, 0.01, 0.1, 1.0, 10.0, 1e3, 1e5, 1e8])


def equality_levels(seed: int, scales) -> list[hqp.Level]:
    rng = np.random.default_rng(seed)
    n = 5
    out = []
    for rows, s in zip((2, 2, 3), scales):
        A = rng.normal(size=(rows, n))
        b = rng.normal(size=rows)
        out.append(hqp.Level(A=s * A, b=s * b))
    return out


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000), s1=SCALES, s2=SCALES, s3=SCALES, solver=st.sampled_from(["daqp", "quadprog", "proxqp"])
)
def test_the_cascade_gives_the_strict_answer_whatever_the_rows_size(seed, s1, s2, s3, solver):
    levels = equality_levels(seed, (s1, s2, s3))
    strict = hqp.solve(levels, method="strict").u
    u = hqp.solve(levels, method="hqp", solver=solver).u
    np.testing.assert_allclose(u, strict, atol=1e-6 * max(1.0, np.abs(strict).max()))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), s=SCALES)
def test_inequality_rows_of_any_size_give_the_answer_of_rows_of_size_one(seed, s):
    rng = np.random.default_rng(seed)
    n = 4
    G = rng.normal(size=(3, n))
    h = rng.normal(size=3)
    A = rng.normal(size=(2, n))
    b = rng.normal(size=2)
    goal = hqp.Level(A=np.eye(n), b=rng.normal(size=n))
    ref = hqp.solve(
        [hqp.Level(G=G, h=h), hqp.Level(A=A, b=b), goal], method="hqp", lb=-5 * np.ones(n), ub=5 * np.ones(n)
    ).u
    u = hqp.solve(
        [hqp.Level(G=s * G, h=s * h), hqp.Level(A=s * A, b=s * b), goal],
        method="hqp",
        lb=-5 * np.ones(n),
        ub=5 * np.ones(n),
    ).u
    np.testing.assert_allclose(u, ref, atol=1e-6)


def test_the_issue_case_one_level_of_rows_1e_5():
    for solver in ("daqp", "osqp", "proxqp", "quadprog", "clarabel"):
        A = 1e-5 * np.eye(2)
        sol = hqp.solve([hqp.Level(A=A, b=A @ [0.5, 0.5]), hqp.Level(A=np.eye(2), b=[1.0, 1.0])], solver=solver)
        np.testing.assert_allclose(sol.u, [0.5, 0.5], atol=1e-6, err_msg=solver)
        assert sol.levels[0].cost == pytest.approx(0.0, abs=1e-20)  # the report is in the rows' own units


@pytest.mark.parametrize("entry", [1e60, 1e-60])
def test_rows_beyond_floating_point_are_refused_not_answered_with_zeros(entry):
    for method in ("nsb", "strict", "weighted", "hqp"):
        with pytest.raises(hqp.InputError, match="scale the level's rows"):
            hqp.solve([hqp.Level(A=entry * np.eye(2), b=[entry, entry])], method=method)
