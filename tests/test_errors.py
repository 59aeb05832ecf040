"""Bad input raises a ValueError subclass naming the level and what is wrong; failures never pass silently."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hqp


def two_levels():
    return [hqp.Level(A=[1.0, 0.0], b=[1.0], name="top"), hqp.Level(A=np.eye(2), b=[0.0, 0.0], name="goal")]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(A=np.eye(2), b=[1.0, 2.0, 3.0], name="goal"), "level 'goal': A has 2 rows but b has 3"),
        (dict(A=[[1.0, np.nan]], b=[1.0], name="obstacle"), "level 'obstacle': A contains NaN or inf"),
        (dict(A=[[1.0, 0.0]], b=[np.inf]), "b contains NaN or inf"),
        (dict(A=[[1.0, 0.0]]), "A and b must be given together"),
        (dict(), "has no rows"),
        (dict(A=[[1.0, 0.0]], b=[1.0], G=[[1.0, 0.0, 0.0]], h=[0.0]), "A has 2 columns but G has 3"),
        (dict(A=[[1.0, 0.0]], b=[1.0], alpha=-1.0), "alpha must be a finite number >= 0"),
        (dict(A=[[1.0, 0.0]], b=[1.0], row_weights=[1.0, 2.0]), "row_weights has 2 entries, expected one per row (1"),
        (dict(A=[["a", 0.0]], b=[1.0]), "A must be a numeric matrix"),
    ],
)
def test_malformed_level(kwargs, message):
    with pytest.raises(hqp.InputError) as info:
        hqp.Level(**kwargs)
    assert message in str(info.value)
    assert isinstance(info.value, ValueError)


def test_levels_of_different_widths_name_the_level():
    levels = [hqp.Level(A=[1.0, 0.0], b=[1.0]), hqp.Level(A=np.eye(3), b=np.zeros(3), name="wide")]
    with pytest.raises(ValueError, match=r"level 1 \('wide'\): rows have 3 columns, level 0 has 2"):
        hqp.solve(levels)


def test_unknown_solver_lists_the_installed_ones_and_the_extra():
    with pytest.raises(hqp.SolverNotFound) as info:
        hqp.solve(two_levels(), solver="gurobi-but-misspelt")
    msg = str(info.value)
    assert "'gurobi-but-misspelt'" in msg
    for name in ("daqp", "proxqp", "osqp", "quadprog"):
        assert name in msg
    assert "[solvers]" in msg
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("method", ["nsb", "strict"])
def test_inequality_rows_given_to_closed_forms(method):
    levels = [hqp.Level(A=[1.0, 0.0], b=[1.0]), hqp.Level(A=np.eye(2), b=[0, 0], G=[[0.0, 1.0]], h=[0.0], name="g")]
    with pytest.raises(hqp.InputError, match=rf"level 1 \('g'\) has 1 inequality rows; method '{method}'"):
        hqp.solve(levels, method=method)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(method="magic"), "method must be one of nsb, strict, hqp, weighted"),
        (dict(method="nsb", solver="daqp"), "closed-form and takes no solver"),
        (dict(accuracy="extreme"), "accuracy must be one of"),
        (dict(damping=-0.1), "damping must be a finite number >= 0"),
        (dict(lb=[1.0, 1.0], ub=[0.0, 0.0]), "lb[0] = 1.0 is above ub[0] = 0.0"),
        (dict(lb=[0.0, 0.0, 0.0]), "lb has 3 entries, expected 2"),
        (dict(method="weighted", solver="daqp_hierarchical"), "use it with method='hqp'"),
        (dict(G=[[1.0, 0.0]], h=[0.0, 1.0]), "G has 1 rows but h has 2"),
        (dict(method="nsb", lb=[0.1, 0.1], ub=[1.0, 1.0]), "needs lb <= 0 <= ub"),
    ],
)
def test_bad_options(kwargs, message):
    with pytest.raises(hqp.InputError) as info:
        hqp.solve(two_levels(), **kwargs)
    assert message in str(info.value)


def test_empty_hierarchy():
    with pytest.raises(hqp.InputError, match="levels is empty"):
        hqp.solve([])


@pytest.mark.parametrize("solver", ["daqp", "quadprog", "proxqp", "osqp", "clarabel", "daqp_hierarchical"])
def test_infeasible_hard_constraints_are_a_clear_error(solver):
    # u1 <= -1 and u1 >= 1 as hard rows
    with pytest.raises(hqp.InfeasibleError, match="hard constraints admit no u: rows 0, 1 of G u <= h"):
        hqp.solve(two_levels(), solver=solver, G=[[1.0, 0.0], [-1.0, 0.0]], h=[-1.0, -1.0])


def test_a_failing_backend_without_recovery_names_the_level_and_the_backend():
    # one iteration is not enough for OSQP: the error names level and back-end, no u comes back
    levels = [hqp.Level(A=[1.0, 1.0], b=[1.0], name="top"), hqp.Level(A=np.eye(2), b=[3.0, 0.0], name="goal")]
    with pytest.raises(hqp.SolverError) as info:
        hqp.solve(levels, solver="osqp", max_iter=1, lb=[-2, -2], ub=[2, 2], recover=False)
    err = info.value
    assert (err.level, err.level_name, err.solver) == (0, "top", "osqp")
    for part in ("level 0 ('top')", "osqp: maximum iterations reached", "no u is returned"):
        assert part in str(err)


def test_with_recovery_the_same_failure_is_answered_by_another_backend():
    levels = [hqp.Level(A=[1.0, 1.0], b=[1.0], name="top"), hqp.Level(A=np.eye(2), b=[3.0, 0.0], name="goal")]
    sol = hqp.solve(levels, solver="osqp", max_iter=1, lb=[-2, -2], ub=[2, 2])
    np.testing.assert_allclose(sol.u, [2.0, -1.0], atol=1e-7)
    assert sol.level_solvers == ("daqp", "daqp")
    assert all(r.failed[0] == "osqp: maximum iterations reached" for r in sol.recovered)


def test_a_backend_that_raises_becomes_a_solver_error_naming_level_and_backend():
    from hqp.backends import Backend

    class Raising(Backend):
        name = "raising"

        def solve(self, qp, slot=0):
            raise RuntimeError("the solver's own failure")

    with pytest.raises(hqp.SolverError) as info:
        hqp.solve(two_levels(), solver=Raising(), recover=False)
    assert "level 0 ('top')" in str(info.value)
    assert "raising: RuntimeError: the solver's own failure" in str(info.value)


def test_every_backend_accepts_every_preset_on_both_paths():
    for solver in hqp.installed_solvers():
        for accuracy in ("default", "low", "mid", "high"):
            sol = hqp.solve(two_levels(), solver=solver, accuracy=accuracy, lb=[-5, -5], ub=[5, 5])
            np.testing.assert_allclose(sol.u, [1.0, 0.0], atol=1e-2)
            assert sol.recovered == (), (solver, accuracy, sol.recovered)


@pytest.mark.parametrize("solver", ["daqp", "daqp_hierarchical", "quadprog", "proxqp", "osqp", "qpsolvers:daqp"])
def test_a_setting_the_backend_does_not_know_is_refused_before_any_solve(solver):
    # before, it was a miss at every level that recovery answered with another back-end
    with pytest.raises(hqp.InputError, match=r"solver settings \['no_such_setting'\]: back-end .* refused them"):
        hqp.solve(two_levels(), solver=solver, no_such_setting=1.0)


def test_a_setting_of_the_wrong_type_is_refused_too():
    with pytest.raises(hqp.InputError, match=r"iter_limit.*daqp.*TypeError"):
        hqp.solve(two_levels(), solver="daqp", iter_limit="many")


def test_a_closed_form_method_takes_no_fallbacks():
    with pytest.raises(hqp.InputError, match="fallbacks given to closed-form method 'nsb'"):
        hqp.solve(two_levels(), method="nsb", fallbacks=["daqp"])


def test_a_backend_instance_takes_no_settings():
    from hqp.backends import make_backend

    backend = make_backend("daqp", "high", {})[0]
    with pytest.raises(hqp.InputError, match="given with a back-end instance"):
        hqp.solve(two_levels(), solver=backend, primal_tol=1e-9)


@pytest.mark.parametrize("n", [-1, 2.5, "100", True, None])
def test_prepare_takes_a_number_of_inputs(n):
    with pytest.raises(hqp.InputError, match=r"HierarchySolver.prepare: n must be an integer >= 0 \(the inputs\), got"):
        hqp.HierarchySolver("hqp").prepare(n)


@settings(max_examples=200)
@given(
    shape=st.tuples(st.integers(1, 6), st.integers(1, 9)),
    exponent=st.floats(-8, 8),
    weighted=st.booleans(),
    bad=st.sampled_from([None, np.nan, np.inf, -np.inf]),
    seed=st.integers(0, 2**32 - 1),
)
def test_from_arrays_checks_and_row_size_in_python_floats_are_numpys(shape, exponent, weighted, bad, seed):
    """A control step's small rows are checked and measured in Python floats: the same verdicts as numpy's."""
    rng = np.random.default_rng(seed)
    m, n = shape
    A = rng.standard_normal((m, n)) * 10.0**exponent
    G = rng.standard_normal((2, n))
    weights = rng.uniform(0.0, 3.0, m + 2) if weighted else None
    if bad is not None:
        A[rng.integers(m), rng.integers(n)] = bad
        with pytest.raises(hqp.InputError, match="A contains NaN or inf"):
            hqp.Level.from_arrays(A, np.ones(m), G, np.ones(2), row_weights=weights)
        return
    level = hqp.Level.from_arrays(A, np.ones(m), G, np.ones(2), row_weights=weights)
    scale = np.ones(m) if weights is None else np.sqrt(weights[:m])
    expected = max(float(np.max(np.abs(A).max(axis=1) * scale)), float(np.abs(G).max()))
    assert level.row_size == expected
