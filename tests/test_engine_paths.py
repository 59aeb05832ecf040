"""The cascade's two ways to DAQP, its workspace, and the checks its hot path defers to the kernels."""

import numpy as np
import pytest
from hypothesis import given
from reference import conditional_optima
from strategies import hierarchies

import hqp
from hqp.backends import daqp_native


def through_daqp_solve() -> hqp.HierarchySolver:
    """A cascade on DAQP that calls ``daqp.solve`` from Python (the path taken without the C entry)."""
    loop = hqp.HierarchySolver("hqp", "daqp")
    loop._work.words = None
    return loop


def outcome(loop, case):
    try:
        return loop.solve(case.levels(), lb=case.lb, ub=case.ub, G=case.G0, h=case.h0)
    except hqp.SolverError as exc:
        return type(exc)


def test_daqp_is_called_from_the_kernels_here():
    # the installed DAQP must be one whose struct layouts hqp.backends.daqp_native was written for;
    # if a new DAQP fails this, read its types.h/api.h and extend LAYOUT_VERSIONS (or the layouts)
    assert hqp.HierarchySolver("hqp", "daqp")._backend.native is not None, "DAQP's C entry point not taken"


@given(case=hierarchies())
def test_daqp_from_the_kernels_agrees_with_daqp_solve(case):
    direct = outcome(hqp.HierarchySolver("hqp", "daqp"), case)
    python = outcome(through_daqp_solve(), case)
    if isinstance(direct, type) or isinstance(python, type):
        assert direct is python  # the same clear error, or both solved
        return
    np.testing.assert_allclose(direct.u, python.u, rtol=1e-9, atol=1e-9)
    assert direct.optimised == python.optimised
    assert direct.hold_tolerance == python.hold_tolerance
    assert direct.solve_time > 0
    assert direct.iterations >= 0


@pytest.fixture
def fresh_native(monkeypatch):
    """Forget which DAQP was found, before and after the test."""
    daqp_native._library.cache_clear()
    daqp_native._load.cache_clear()
    yield
    monkeypatch.undo()
    daqp_native._library.cache_clear()
    daqp_native._load.cache_clear()


@pytest.mark.usefixtures("fresh_native")
@pytest.mark.parametrize("how", ["unknown version", "switched off"])
def test_without_the_c_entry_point_daqp_is_called_through_daqp_solve(monkeypatch, how):
    if how == "unknown version":
        monkeypatch.setattr(daqp_native.metadata, "version", lambda name: "99.0.0")
    else:
        monkeypatch.setenv("HQP_DAQP_NATIVE", "0")
    loop = hqp.HierarchySolver("hqp", "daqp")
    assert loop._backend.native is None
    assert loop._work.words is None
    levels = [hqp.Level(A=[1.0, 0.0], b=[2.0]), hqp.Level(A=np.eye(2), b=[0.0, 3.0])]
    np.testing.assert_allclose(loop.solve(levels, lb=[-1, -1], ub=[1, 1]).u, [1.0, 1.0], atol=1e-9)


def test_settings_the_c_struct_lacks_go_to_daqp_solve():
    assert daqp_native.load({"no_such_setting": 1.0}) is None
    assert daqp_native.load({"primal_tol": 1e-9}) is not None


def big_case(rng, n=24, levels=5, rows=8):
    """More held rows and a bigger QP than a fresh workspace has room for."""
    out = []
    for _ in range(levels):
        out.append(
            (rng.standard_normal((2, n)), rng.standard_normal(2), rng.standard_normal((rows, n)), rng.random(rows))
        )
    return out


@pytest.mark.parametrize("solver", ["daqp", "quadprog"])
def test_the_workspace_grows_for_a_big_hierarchy_and_serves_small_ones_after(solver):
    rng = np.random.default_rng(3)
    small = [hqp.Level(A=[1.0, 1.0], b=[1.0]), hqp.Level(A=np.eye(2), b=[2.0, 0.0])]
    rows = big_case(rng)
    n = rows[0][0].shape[1]
    big = [hqp.Level(A=A, b=b, G=G, h=h) for A, b, G, h in rows]
    lb, ub = -np.ones(n), np.ones(n)
    loop = hqp.HierarchySolver("hqp", solver)
    before = loop.solve(small).u
    sol = loop.solve(big, lb=lb, ub=ub)
    assert loop._work.fstate.size > 64
    assert loop._work.qbuf.size > 256
    best = conditional_optima(rows, n, sol.u, lb, ub)
    for k, (c, r) in enumerate(zip(sol.costs, best)):
        assert c <= r + 1e-6 * (1 + abs(r)), f"level {k}: cost {c}, best reachable {r}"
    np.testing.assert_allclose(loop.solve(small).u, before, atol=1e-12)
    np.testing.assert_allclose(before, [1.5, -0.5], atol=1e-9)  # closed form: u1 + u2 = 1, nearest (2, 0)


def test_each_solution_owns_its_u():
    loop = hqp.HierarchySolver("hqp", "daqp")
    first = loop.solve([hqp.Level(A=np.eye(2), b=[1.0, 2.0])])
    loop.solve([hqp.Level(A=np.eye(2), b=[5.0, 6.0])])
    np.testing.assert_allclose(first.u, [1.0, 2.0], atol=1e-9)


@pytest.mark.parametrize("solver", ["daqp", "quadprog"])
@pytest.mark.parametrize(
    ("bounds", "message"),
    [
        (dict(lb=[np.nan, 0.0]), "lb contains NaN"),
        (dict(ub=[1.0, -np.inf]), "ub contains NaN or -inf"),
        (dict(lb=[np.inf, 0.0]), "lb contains NaN or inf"),
        (dict(lb=[0.5, 0.0], ub=[0.2, 1.0]), "lb[0] = 0.5 is above ub[0] = 0.2"),
        (dict(ub=[1.0, 1.0, 1.0]), "ub has 3 entries, expected 2"),
    ],
)
def test_bad_bounds_on_the_hot_path_get_the_checked_message(solver, bounds, message):
    levels = [hqp.Level(A=np.eye(2), b=[1.0, 2.0])]
    with pytest.raises(hqp.InputError) as info:
        hqp.solve(levels, solver=solver, **bounds)
    assert message in str(info.value)


def test_scalar_and_list_bounds_mean_what_they_say():
    levels = [hqp.Level(A=np.eye(2), b=[3.0, -3.0])]
    scalar = hqp.solve(levels, lb=-1.0, ub=1.0).u
    listed = hqp.solve(levels, lb=[-1, -1], ub=[1, 1]).u
    np.testing.assert_allclose(scalar, [1.0, -1.0], atol=1e-9)
    np.testing.assert_allclose(listed, scalar, atol=0)
