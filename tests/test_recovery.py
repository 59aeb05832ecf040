"""The cascade never refuses a feasible hierarchy, is accurate to 1e-6, and says what it recovered."""

import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from reference import conditional_optima

import hqp
from hqp.backends import QP, Backend, QPResult, make_backend
from hqp.bench.problems import feasible_problem

#: the back-ends issue 9 calls exact: each level within 1e-6 (relative) of the lexicographic optimum
EXACT = ["daqp", "quadprog", "clarabel", "piqp", "proxqp", "qpsolvers:proxqp"]
#: the others never refuse either; their measured accuracy (docs/engine.md) is looser
OTHERS = {"osqp": 1e-5, "highs": 1e-6, "daqp_hierarchical": None}
ACCURACY = 1e-6


def solve_case(pb, solver, **kw):
    hr = pb.hierarchies[0]
    return hqp.solve(hr.as_levels(), solver=solver, **hr.bounds(), **kw)


def worst_error(pb, sol):
    """max over levels of (cost - best reachable) / (1 + best): 0 or less is optimal."""
    hr = pb.hierarchies[0]
    best = conditional_optima(hr.levels, hr.n, sol.u, hr.lb, hr.ub, hr.G, hr.h)
    return float(np.max((sol.costs - best) / (1 + np.abs(best))))


def hard_violation(pb, u):
    hr = pb.hierarchies[0]
    v = 0.0
    if hr.lb is not None:
        v = max(v, float(np.max(hr.lb - u)), float(np.max(u - hr.ub)))
    if hr.G is not None:
        v = max(v, float(np.max(hr.G @ u - hr.h)))
    return v


def test_every_backend_of_the_tables_is_installed():
    # the dev extra installs them all: a missing one would silently shrink the test matrix
    have = set(hqp.installed_solvers())
    assert set(EXACT) | set(OTHERS) <= have


@pytest.mark.parametrize("solver", EXACT)
@given(seed=st.integers(0, 2**31 - 1))
def test_an_exact_backend_solves_every_feasible_hierarchy_to_the_optimum(solver, seed):
    pb = feasible_problem(seed)
    sol = solve_case(pb, solver)  # never SolverError: the hard constraints are feasible
    assert worst_error(pb, sol) <= ACCURACY
    assert hard_violation(pb, sol.u) <= 1e-6
    assert len(sol.level_solvers) == len(pb.hierarchies[0].levels)


@pytest.mark.slow
@pytest.mark.parametrize("solver", EXACT)
def test_a_few_hundred_feasible_hierarchies_none_refused_none_off(solver):
    """The done-when of issue 9 on a fixed batch: 300 hierarchies, n 2-30, 2-5 levels."""
    errors = []
    for seed in range(300):
        pb = feasible_problem(seed)
        errors.append(worst_error(pb, solve_case(pb, solver)))
    worst = max(errors)
    assert worst <= ACCURACY, f"{solver}: worst level error {worst:.2e} (seed {int(np.argmax(errors))})"


@pytest.mark.parametrize("solver", list(OTHERS))
def test_the_other_backends_never_refuse_either(solver):
    for seed in range(100):
        pb = feasible_problem(seed)
        sol = solve_case(pb, solver)
        assert hard_violation(pb, sol.u) <= 1e-5
        if OTHERS[solver] is not None:
            assert worst_error(pb, sol) <= OTHERS[solver], f"seed {seed}"


@pytest.mark.parametrize("solver", ["daqp", "quadprog", "clarabel", "piqp", "proxqp", "osqp"])
def test_the_same_call_gives_the_same_u_bit_for_bit(solver):
    # seeds where ProxQP's dense solver gave two different answers (or an answer and a refusal)
    for seed in (8, 13, 21, 31, 45, 58):
        pb = feasible_problem(seed)
        first = solve_case(pb, solver)
        for _ in range(8):
            again = solve_case(pb, solver)
            assert again.u.tobytes() == first.u.tobytes(), f"seed {seed}"
            assert again.recovered == first.recovered


def test_the_workspace_serves_a_big_hierarchy_and_small_ones_after():
    """The test that failed on AVX-512 machines: a 24-variable, 5-level hierarchy between two small ones."""
    rng = np.random.default_rng(3)
    n = 24
    rows = [(rng.standard_normal((2, n)), rng.standard_normal(2), rng.standard_normal((8, n)), rng.random(8))]
    rows += [
        (rng.standard_normal((2, n)), rng.standard_normal(2), rng.standard_normal((8, n)), rng.random(8))
        for _ in range(4)
    ]
    big = [hqp.Level(A=A, b=b, G=G, h=h) for A, b, G, h in rows]
    small = [hqp.Level(A=[1.0, 1.0], b=[1.0]), hqp.Level(A=np.eye(2), b=[2.0, 0.0])]
    lb, ub = -np.ones(n), np.ones(n)
    for solver in EXACT:
        loop = hqp.HierarchySolver("hqp", solver)
        before = loop.solve(small).u
        sol = loop.solve(big, lb=lb, ub=ub)
        best = conditional_optima(rows, n, sol.u, lb, ub)
        assert np.all(sol.costs <= best + ACCURACY * (1 + np.abs(best))), solver
        np.testing.assert_allclose(loop.solve(small).u, before, atol=1e-9)
        np.testing.assert_allclose(before, [1.5, -0.5], atol=1e-7)  # u1 + u2 = 1, nearest (2, 0)


@pytest.mark.skipif(
    not sys.platform.startswith("linux") or os.uname().machine != "x86_64",
    reason="OpenBLAS's x86-64 kernels (OPENBLAS_CORETYPE) exist on x86-64 Linux only",
)
def test_the_outcome_does_not_depend_on_the_cpus_blas_kernels():
    """Issue 9's CI failure came from OpenBLAS picking other kernels on other CPUs: the same
    batch under the AVX2, AVX and SSE3 kernels (every x86-64 CPU with AVX2 runs them) must
    give no refusal and the same level costs within the accuracy guarantee (each within 1e-6
    of the optimum, so within 2e-6 of each other; measured: 1.8e-7 at most)."""
    script = (
        "import numpy as np, hqp\n"
        "from hqp.bench.problems import feasible_problem\n"
        "out = []\n"
        "for seed in range(60):\n"
        "    hr = feasible_problem(seed).hierarchies[0]\n"
        "    sol = hqp.solve(hr.as_levels(), **hr.bounds())\n"
        "    out.append(sol.costs.sum())\n"
        "print(' '.join(repr(float(c)) for c in out))\n"
    )
    results = {}
    for kernel in ("Haswell", "Sandybridge", "Prescott"):
        env = {**os.environ, "OPENBLAS_CORETYPE": kernel}
        done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, f"{kernel}: {done.stderr[-2000:]}"
        results[kernel] = np.array([float(c) for c in done.stdout.split()])
    ref = results["Haswell"]
    for kernel, costs in results.items():
        np.testing.assert_allclose(costs, ref, rtol=2 * ACCURACY, atol=1e-9, err_msg=kernel)


# --- recovery, told --------------------------------------------------------------------------


class Refusing(Backend):
    """A back-end that reports every QP infeasible (what DAQP did on degenerate levels)."""

    name = "refusing"

    def solve(self, qp: QP, slot: int = 0) -> QPResult:
        return QPResult(None, False, "infeasible")


class NanAtLevel(Backend):
    """quadprog, except that its point at one level is NaN."""

    name = "nan-at-level"

    def __init__(self, level: int) -> None:
        super().__init__()
        self.level = level
        self.inner = make_backend("quadprog", "high", {})[0]

    def solve(self, qp: QP, slot: int = 0) -> QPResult:
        res = self.inner.solve(qp, slot)
        return QPResult(np.full_like(res.x, np.nan), True, "optimal") if slot == self.level else res


def two_levels():
    return [hqp.Level(A=[1.0, 1.0], b=[1.0], name="top"), hqp.Level(A=np.eye(2), b=[3.0, 0.0], name="goal")]


def test_a_refused_level_is_recovered_by_the_next_backend_and_the_solution_says_so():
    sol = hqp.solve(two_levels(), solver=Refusing(), lb=[-2, -2], ub=[2, 2], fallbacks=["quadprog"])
    np.testing.assert_allclose(sol.u, [2.0, -1.0], atol=1e-7)  # u1 + u2 = 1, nearest (3, 0) in the box
    assert sol.solver == "refusing"
    assert sol.level_solvers == ("quadprog", "quadprog")
    assert [r.level for r in sol.recovered] == [0, 1]
    top = sol.recovered[0]
    assert top.failed == ("refusing: infeasible",)
    assert top.answered == "quadprog"
    assert str(top) == "level 0 ('top'): refusing: infeasible; answered by quadprog"


def test_a_nan_point_is_a_miss_recovered_at_its_level_only():
    sol = hqp.solve(two_levels(), solver=NanAtLevel(1), lb=[-5, -5], ub=[5, 5], fallbacks=["daqp"])
    np.testing.assert_allclose(sol.u, [2.0, -1.0], atol=1e-7)
    assert sol.level_solvers == ("nan-at-level", "daqp")
    (rec,) = sol.recovered
    assert rec.level == 1
    assert rec.failed[0] == "nan-at-level: a point with NaN or inf"


def test_without_recovery_the_first_miss_is_a_solver_error_naming_level_and_backend():
    with pytest.raises(hqp.SolverError) as info:
        hqp.solve(two_levels(), solver=NanAtLevel(1), lb=[-5, -5], ub=[5, 5], recover=False)
    err = info.value
    assert (err.level, err.level_name, err.solver) == (1, "goal", "nan-at-level")
    assert err.attempts == ("nan-at-level: a point with NaN or inf",)
    assert "no u is returned" in str(err)


def test_when_every_attempt_fails_the_error_lists_them_all():
    with pytest.raises(hqp.SolverError) as info:
        hqp.solve(two_levels(), solver=Refusing(), lb=[-2, -2], ub=[2, 2], fallbacks=[Refusing()])
    assert info.value.attempts == ("refusing: infeasible", "refusing: infeasible")
    assert "level 0 ('top')" in str(info.value)


def test_a_degenerate_vertex_is_opened_by_relaxed_held_rows_and_the_point_polished_back():
    class RefusesTightHolds(Backend):
        """quadprog, but it refuses a QP whose held rows sit closer than 1e-9 to their bound."""

        name = "tight"

        def __init__(self):
            super().__init__()
            self.inner = make_backend("quadprog", "high", {})[0]

        def solve(self, qp: QP, slot: int = 0) -> QPResult:
            if slot == 2 and qp.h is not None and np.min(qp.h, initial=1.0) < 1e-9:
                return QPResult(None, False, "infeasible")
            return self.inner.solve(qp, slot)

    # a set-based wall u1 <= 0.5; then u1 + u2 = 2 ends on the wall (the held row active); then a
    # goal that pulls along u1 + u2 = 2 into the wall: its QP starts on the held row
    levels = [
        hqp.Level(G=[[1.0, 0.0]], h=[0.5], name="wall"),
        hqp.Level(A=[1.0, 1.0], b=[2.0], name="line"),
        hqp.Level(A=np.eye(2), b=[1.0, 1.0], name="goal"),
    ]
    sol = hqp.solve(levels, solver=RefusesTightHolds(), fallbacks=[])
    np.testing.assert_allclose(sol.u, [0.5, 1.5], atol=1e-12)  # on the wall exactly: polished back
    (rec,) = sol.recovered
    assert rec.level == 2
    # the cascade's margin (1e-10) is still too tight for it; its tolerance (1e-6, a back-end of unknown name) opens it
    assert rec.failed == ("tight: infeasible", "tight with active rows relaxed by 1e-10: infeasible")
    assert rec.answered == "tight with active rows relaxed by 1e-06, polished on the QP as built"
    assert sol.hold_tolerance == 0.0  # polished back: nothing was given away


def test_infeasible_hard_constraints_name_the_rows_and_bounds_in_conflict():
    # u1 + u2 <= -1 with u in [0, 1]^2, and a harmless row u1 - u2 <= 5
    G, h = [[1.0, 1.0], [1.0, -1.0]], [-1.0, 5.0]
    for solver in ("daqp", "quadprog", "clarabel", "daqp_hierarchical"):
        with pytest.raises(hqp.InfeasibleError) as info:
            hqp.solve(two_levels(), solver=solver, lb=[0, 0], ub=[1, 1], G=G, h=h)
        err = info.value
        assert err.rows == (0,)
        assert set(err.bounds) == {"lb[0]", "lb[1]"}
        assert err.violation == pytest.approx(1.0)
        assert "row 0 of G u <= h and the bounds" in str(err)


def test_weighted_recovers_too_and_says_so():
    sol = hqp.solve(two_levels(), method="weighted", solver=Refusing(), lb=[-5, -5], ub=[5, 5], fallbacks=["daqp"])
    ref = hqp.solve(two_levels(), method="weighted", solver="daqp", lb=[-5, -5], ub=[5, 5])
    np.testing.assert_allclose(sol.u, ref.u, atol=1e-9)
    (rec,) = sol.recovered
    assert rec.level is None
    assert rec.answered == "daqp"


def test_daqp_hierarchical_falls_back_to_the_cascade_when_it_misses():
    # one iteration is not enough for DAQP's hierarchical call (exit flag 3, its point (0, 0) far
    # off); the cascade answers, each of its level QPs solved by DAQP within that one iteration
    sol = hqp.solve(two_levels(), solver="daqp_hierarchical", lb=[-5, -5], ub=[5, 5], iter_limit=1)
    ref = hqp.solve(two_levels(), solver="quadprog", lb=[-5, -5], ub=[5, 5])
    np.testing.assert_allclose(sol.u, ref.u, atol=1e-9)
    assert sol.solver == "daqp_hierarchical"
    first = sol.recovered[0]
    assert first.level is None
    assert first.failed[0] == "daqp_hierarchical: exit flag 3"
    assert first.answered == "the cascade (daqp)"
    assert sol.level_solvers == ("daqp", "daqp")


def test_daqp_hierarchical_warns_that_it_is_not_held_to_the_guarantee():
    with pytest.warns(hqp.AccuracyWarning, match="not the lexicographic least squares"):
        hqp.HierarchySolver("hqp", "daqp_hierarchical")


class RefusesUntilRetried(Backend):
    """quadprog behind a refusal, except when asked again with its retry setting (as DAQP's proximal retry)."""

    name = "refuses-once"
    retry_settings = ({"again": 1},)

    def solve(self, qp: QP, slot: int = 0) -> QPResult:
        if not self.settings.get("again"):
            return QPResult(None, False, "infeasible")
        return make_backend("quadprog", "high", {})[0].solve(qp, slot)


def _attempts(backend: Backend, fallbacks):
    from hqp.methods.attempts import Attempts

    backend, preset = make_backend(backend, "high", {})
    return Attempts(backend, preset, "high", fallbacks=fallbacks, mu=1e-10)


def _box_qp() -> QP:
    """min 1/2 |x|^2 - (3, 0) x in [-1, 1]^2 with x1 + x2 <= 0.5: x = (1, -0.5)."""
    return QP(np.eye(2), np.array([-3.0, 0.0]), np.array([[1.0, 1.0]]), np.array([0.5]), -np.ones(2), np.ones(2), 0.0)


def test_the_feasibility_check_waits_for_the_first_backends_own_retries():
    """A miss the back-end's retry answers costs no feasibility LP; past the retries the check runs once, first."""
    calls = []
    out = _attempts(RefusesUntilRetried(), ["quadprog"]).solve(
        lambda m: _box_qp(), slot=0, check_feasible=lambda: calls.append(1)
    )
    assert out.answer.label == "refuses-once with again=1"
    np.testing.assert_allclose(out.answer.x, [1.0, -0.5], atol=1e-9)
    assert calls == []  # not run: the retry answered

    out = _attempts(Refusing(), ["quadprog"]).solve(lambda m: _box_qp(), slot=0, check_feasible=lambda: calls.append(1))
    assert out.answer.path == "quadprog"
    assert calls == [1]  # once, before the next back-end

    calls.clear()
    out = _attempts(Refusing(), []).solve(lambda m: _box_qp(), slot=0, check_feasible=lambda: calls.append(1))
    assert out.answer is None
    assert calls == [1]  # no other back-end: at the end, so that an infeasible problem is still said so

    class Infeasible(Exception):
        pass

    def infeasible():
        raise Infeasible

    tried = []

    class Counting(Backend):
        name = "counting"

        def solve(self, qp: QP, slot: int = 0) -> QPResult:
            tried.append(1)
            return QPResult(None, False, "infeasible")

    with pytest.raises(Infeasible):
        _attempts(Refusing(), [Counting()]).solve(lambda m: _box_qp(), slot=0, check_feasible=infeasible)
    assert tried == []  # no fallback tried on a problem the check finds without an answer


def test_infeasible_hard_rows_are_said_so_by_a_backend_that_refuses_with_no_fallback():
    G, h = [[1.0, 1.0]], [-1.0]
    with pytest.raises(hqp.InfeasibleError):
        hqp.solve(two_levels(), solver=Refusing(), lb=[0, 0], ub=[1, 1], G=G, h=h, fallbacks=[])


_PREPARED = r"""
import sys
import numpy as np
import hqp
from hqp.backends import Backend, QPResult

class Refusing(Backend):
    name = "refusing"
    def solve(self, qp, slot=0):
        return QPResult(None, False, "infeasible")

n = 20  # a team's size (one robot's controller loads none of it: tests/test_install.py)
solver = hqp.HierarchySolver("hqp", Refusing())
levels = [hqp.Level(A=np.ones((1, n)), b=[1.0], name="top"), hqp.Level(A=np.eye(n), b=np.arange(n), name="goal")]
if sys.argv[1] == "prepare":
    solver.prepare(n)
loaded = set(sys.modules)
sol = solver.solve(levels, lb=np.full(n, -2.0), ub=np.full(n, 2.0))
print(sol.level_solvers[0], len(set(sys.modules) - loaded), "qpsolvers" in loaded)
"""


@pytest.mark.parametrize("prepared", [True, False])
def test_prepare_finds_the_fallbacks_so_that_no_step_imports_them(prepared):
    """The first miss the first back-end's retries do not answer needs the fallbacks, whose discovery imports
    qpsolvers (0.1-0.2 s): a team's control loop's prepare() takes that, not its step (a fresh interpreter each)."""
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-c", _PREPARED, "prepare" if prepared else "cold"],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    ).stdout.split()
    answered, new_modules, before = out[0], int(out[1]), out[2] == "True"
    assert answered == "daqp"  # the first fallback answered the refused level
    assert before == prepared
    if prepared:
        assert new_modules == 0
    else:
        assert new_modules > 10  # what prepare() took: the step paid for it here
