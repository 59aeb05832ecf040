"""The optimality certificate: a valid bound on every point, tight at the optimum, and the engine acting on it."""

import numpy as np
import pytest
import qpsolvers
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import conditional_optima

import hqp
from hqp.backends import QP, Backend, QPResult, make_backend
from hqp.bench.problems import feasible_problem
from hqp.methods.certificate import certify, estimate_multipliers, polish

MU = 1e-4  # the property tests' regularisation: their reference, quadprog, is exact on these Hessians


def random_qp(seed: int, *, two_sided: bool) -> QP:
    """A strictly convex QP with rows and a box, feasible at x = 0 (every side holds 0), flat but for MU."""
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, 8)), int(rng.integers(1, 6))
    M = rng.standard_normal((int(rng.integers(1, n + 1)), n))
    P = M.T @ M + MU * np.eye(n)
    q = rng.standard_normal(n) * 3
    G = rng.standard_normal((m, n))
    h = rng.random(m)
    g = -rng.random(m) if two_sided else None
    lb, ub = -rng.random(n) - 0.1, rng.random(n) + 0.1
    return QP(P, q, G, h, lb, ub, 0.0, g)


def objective(qp: QP, x: np.ndarray) -> float:
    return 0.5 * float(x @ qp.P @ x) + float(qp.q @ x)


def reference_optimum(qp: QP) -> np.ndarray:
    """quadprog (an exact active-set method, not the engine's default) on the one-sided form."""
    rows = qp.one_sided()
    sol = qpsolvers.solve_problem(qpsolvers.Problem(qp.P, qp.q, rows.G, rows.h, None, None, qp.lb, qp.ub), "quadprog")
    assert sol.found
    return sol.x


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), two_sided=st.booleans(), t=st.floats(0.0, 1.0))
def test_the_bound_holds_for_any_feasible_point_and_any_multipliers(seed, two_sided, t):
    qp = random_qp(seed, two_sided=two_sided)
    best = reference_optimum(qp)
    f_star = objective(qp, best)
    # a feasible point between the optimum and x = 0 (both feasible, the set is convex)
    x = (1.0 - t) * best
    rng = np.random.default_rng(seed + 1)
    z = rng.standard_normal(qp.G.shape[0]) if two_sided else rng.random(qp.G.shape[0])
    z_box = rng.standard_normal(qp.n)
    cert = certify(qp, x, z, z_box, MU, 0.0)  # tolerance 0: every stage of the bound is tried
    assert cert.violation <= 1e-9
    assert cert.gap >= objective(qp, x) - f_star - 1e-9 * (1 + abs(f_star))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), two_sided=st.booleans())
def test_the_optimum_is_certified_with_fitted_multipliers_and_after_a_polish(seed, two_sided):
    qp = random_qp(seed, two_sided=two_sided)
    best = reference_optimum(qp)
    z, z_box = estimate_multipliers(qp, best)
    assert certify(qp, best, z, z_box, MU, 1e-9).holds(1e-9)
    # polished from a point off the optimum, multipliers guessed: the polish lands on it
    start = 0.9 * best
    polished = polish(qp, start, None, None)
    assert polished is not None
    cert = certify(qp, *polished, MU, 1e-9)
    if cert.violation <= 1e-9 and cert.holds(1e-9):  # a polish may fail; when it is taken, it is right
        assert objective(qp, polished[0]) <= objective(qp, best) + 1e-9 * (1 + abs(objective(qp, best)))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), two_sided=st.booleans(), t=st.floats(0.0, 0.5))
def test_fitted_multipliers_are_the_sign_constrained_least_squares_fit_on_the_sides_held(seed, two_sided, t):
    """The fit against scipy's bounded least squares (BVLS) on the sides the point holds, found here apart."""
    from scipy.optimize import lsq_linear

    qp = random_qp(seed, two_sided=two_sided)
    x = (1.0 - t) * reference_optimum(qp)  # the optimum, or a point on the way to it (holding fewer sides)
    z, z_box = estimate_multipliers(qp, x)
    Gx, g = qp.G @ x, qp.P @ x + qp.q

    def held(side, room):
        return np.abs(room) <= 1e-7 * (1.0 + np.abs(side))

    up, down = held(qp.h, qp.h - Gx), (held(qp.g, Gx - qp.g) if two_sided else np.zeros(qp.rows, dtype=bool))
    box_up, box_down = held(qp.ub, qp.ub - x), held(qp.lb, x - qp.lb)
    # every multiplier of its side's sign, zero where no side is held
    assert np.all(z[up & ~down] >= 0.0)
    assert np.all(z[down & ~up] <= 0.0)
    assert np.all(z[~(up | down)] == 0.0)
    assert np.all(z_box[box_up] >= 0.0)
    assert np.all(z_box[box_down] <= 0.0)
    assert np.all(z_box[~(box_up | box_down)] == 0.0)
    eye = np.eye(qp.n)
    columns = [*qp.G[up], *qp.G[down], *eye[box_up], *eye[box_down]]
    residual = np.linalg.norm(g + qp.G.T @ z + z_box)
    if not columns:
        assert residual == pytest.approx(np.linalg.norm(g))
        return
    signs = [1.0] * int(up.sum()) + [-1.0] * int(down.sum()) + [1.0] * int(box_up.sum()) + [-1.0] * int(box_down.sum())
    low = [0.0 if s > 0 else -np.inf for s in signs]
    high = [np.inf if s > 0 else 0.0 for s in signs]
    ref = lsq_linear(np.array(columns).T, -g, bounds=(low, high), method="bvls")
    best = np.linalg.norm(np.array(columns).T @ ref.x + g)
    assert residual <= best + 1e-9 * (1.0 + np.linalg.norm(g))


class Lazy(Backend):
    """DAQP, except that at one level its point is pulled halfway to the level's start (feasible, not optimal)."""

    name = "lazy"

    def __init__(self, level: int, *, multipliers: bool = True) -> None:
        super().__init__()
        self.level = level
        self.multipliers = multipliers
        self.inner = make_backend("daqp", "high", {})[0]

    def solve(self, qp: QP, slot: int = 0) -> QPResult:
        res = self.inner.solve(qp, slot)
        if not res.found:
            return res
        x = 0.5 * res.x if slot == self.level else res.x  # x = 0 is feasible in every level's QP (margins)
        z, z_box = (res.z, res.z_box) if self.multipliers else (None, None)
        return QPResult(x, True, "optimal", res.solve_time, res.iterations, z, z_box)


def test_a_feasible_point_off_the_optimum_is_caught_and_polished_and_the_solution_says_so():
    levels = [
        hqp.Level(A=[[1.0, 1.0, 0.0]], b=[1.0], name="line"),
        hqp.Level(A=np.eye(3), b=[2.0, -1.0, 0.5], name="goal"),
    ]
    lb, ub = -np.ones(3), np.ones(3)
    exact = hqp.solve(levels, solver="quadprog", lb=lb, ub=ub)
    sol = hqp.solve(levels, solver=Lazy(1), lb=lb, ub=ub, fallbacks=[])
    np.testing.assert_allclose(sol.u, exact.u, atol=1e-8)
    (rec,) = sol.recovered
    assert rec.level == 1
    assert rec.failed[0].startswith("lazy: optimality not certified (gap bound")
    assert rec.answered == "lazy, polished on its active set"


def test_without_recovery_an_uncertified_point_is_an_error_not_an_answer():
    levels = [hqp.Level(A=[[1.0, 1.0]], b=[1.0]), hqp.Level(A=np.eye(2), b=[3.0, 0.0])]
    with pytest.raises(hqp.SolverError, match="optimality not certified"):
        hqp.solve(levels, solver=Lazy(1), lb=[-2, -2], ub=[2, 2], recover=False)


@pytest.mark.parametrize("seed", [9, 33, 39])  # hierarchies with hard rows
def test_a_backend_without_multipliers_is_certified_with_fitted_ones(seed):
    pb = feasible_problem(seed)
    hr = pb.hierarchies[0]
    sol = hqp.solve(hr.as_levels(), solver=Lazy(-1, multipliers=False), **hr.bounds())
    # its points are DAQP's, exact: fitted multipliers certify every one it found
    assert not any("optimality not certified" in why for rec in sol.recovered for why in rec.failed)
    best = conditional_optima(hr.levels, hr.n, sol.u, hr.lb, hr.ub, hr.G, hr.h)
    assert np.all(sol.costs - best <= 1e-6 * (1 + np.abs(best)))


@pytest.mark.parametrize("level", [0, 1, 2])
def test_on_random_hierarchies_a_lazy_level_never_reaches_the_user(level):
    for seed in range(40):
        pb = feasible_problem(seed)
        hr = pb.hierarchies[0]
        if level >= len(hr.levels):
            continue
        sol = hqp.solve(hr.as_levels(), solver=Lazy(level), **hr.bounds())
        best = conditional_optima(hr.levels, hr.n, sol.u, hr.lb, hr.ub, hr.G, hr.h)
        worst = float(np.max((sol.costs - best) / (1 + np.abs(best))))
        assert worst <= 1e-6, f"seed {seed}: level error {worst:.2e}, recovered {sol.recovered}"


def test_a_relaxed_point_that_gives_a_level_above_away_is_judged_so():
    """The last resort for a point found with relaxed held rows: refused if a level above loses more than its gap."""
    from hqp.methods.cascade import _keeps_above

    wall = hqp.Level(G=[[1.0, 0.0]], h=[0.5], row_weights=[1e12], name="wall")
    line = hqp.Level(A=[1.0, 1.0], b=[2.0], name="line")
    on_the_wall = np.array([0.5, 1.5])
    judge = _keeps_above([wall, line], [on_the_wall], on_the_wall, None, 2, 1e-7)
    assert judge(np.zeros(2)) == ""  # staying put loses nothing
    assert judge(np.array([1e-10, -1e-10])) == ""  # 1e-10 into the wall at weight 1e12: 5e-9 of cost, within 1e-7
    lost = judge(np.array([1e-6, -1e-6]))  # 1e-6 into the wall at weight 1e12: 0.5 of cost
    assert lost.startswith("it gives level 0 away 0.5 of its cost")


@settings(max_examples=200, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    two_sided=st.booleans(),
    rows=st.booleans(),
    box=st.sampled_from(["both", "lb", "ub", None]),
)
def test_the_small_qps_bound_in_floats_is_numpys(seed, two_sided, rows, box):
    """A control step's QPs are bounded in Python floats; the figures must be the numpy path's, to rounding."""
    from hqp.methods.certificate import _bound, _small_bound

    qp = random_qp(seed, two_sided=two_sided)
    rng = np.random.default_rng(seed + 7)
    h = np.where(rng.random(qp.h.shape[0]) < 0.2, np.inf, qp.h)  # some sides absent
    g = None if qp.g is None else np.where(rng.random(qp.g.shape[0]) < 0.2, -np.inf, qp.g)
    lb = qp.lb if box in ("both", "lb") else None
    ub = np.where(rng.random(qp.n) < 0.2, np.inf, qp.ub) if box in ("both", "ub") else None
    qp = QP(
        qp.P,
        qp.q,
        qp.G if rows else None,
        h if rows else None,
        lb,
        ub,
        float(rng.standard_normal()),
        g if rows else None,
    )
    x = rng.standard_normal(qp.n) * 0.3
    z = rng.standard_normal(qp.rows) * (rng.random(qp.rows) < 0.6)
    z_box = rng.standard_normal(qp.n) * (rng.random(qp.n) < 0.6)
    small, full = _small_bound(qp, x, z, z_box, MU), _bound(qp, x, z, z_box, MU, exact=False)
    assert small is not None
    for a, b in zip(small, full):
        assert a == pytest.approx(b, rel=1e-12, abs=1e-12) or (a == b == np.inf)
    x[0] = np.nan  # not finite: numpy's path, which the acceptance reads NaN from
    assert _small_bound(qp, x, z, z_box, MU) is None


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 40), rank=st.integers(0, 40))
def test_the_exact_stationarity_is_half_rho_p_inverse_rho(seed, n, rank):
    """By Cholesky where P factors: 1/2 rho^T P^-1 rho, against a dense solve of P y = rho."""
    from hqp.methods.certificate import _exact_stationarity

    rng = np.random.default_rng(seed)
    M = rng.standard_normal((min(rank, n), n))
    P = M.T @ M + MU * np.eye(n)  # the engine's Hessians: flat but for the regularisation
    rho = rng.standard_normal(n)
    expected = 0.5 * float(rho @ np.linalg.solve(P, rho))
    assert _exact_stationarity(P, rho, MU) == pytest.approx(expected, rel=1e-8)


def test_where_p_does_not_factor_the_exact_stationarity_floors_its_eigenvalues_at_mu():
    """P = [[1, 1], [1, 1]] (eigenvalues 0 and 2) fails Cholesky; rho = (1, -1) lies on the zero one: |rho|^2 / 2mu."""
    from hqp.methods.certificate import _exact_stationarity

    P = np.ones((2, 2))
    assert _exact_stationarity(P, np.array([1.0, -1.0]), MU) == pytest.approx(1.0 / MU, rel=1e-12)
    # and along the eigenvalue 2: 1/2 * |rho|^2 / 2
    assert _exact_stationarity(P, np.array([1.0, 1.0]), MU) == pytest.approx(0.5, rel=1e-12)


def _kkt(rng: np.random.Generator, n: int, k: int, flat: int) -> np.ndarray:
    """A polish's KKT matrix [[P, C^T], [C, 0]]: P flat but for MU in ``flat`` directions, C k random rows."""
    M = rng.standard_normal((n - flat, n))
    C = rng.standard_normal((k, n))
    return np.block([[M.T @ M + MU * np.eye(n), C.T], [C, np.zeros((k, k))]])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 30), k=st.integers(0, 10), flat=st.integers(0, 30))
def test_the_polishs_kkt_solve_is_a_dense_solve_where_the_matrix_is_regular(seed, n, k, flat):
    from hqp.methods.certificate import _kkt_solve

    rng = np.random.default_rng(seed)
    K = _kkt(rng, n, min(k, n), min(flat, n - 1))
    rhs = rng.standard_normal(K.shape[0])
    s = _kkt_solve(K, rhs)
    # backward stable: the residual at round-off of |K| |s| (whatever K's condition) ...
    eps = np.finfo(float).eps
    assert np.abs(K @ s - rhs).max() <= 100 * K.shape[0] * eps * (np.abs(K).max() * np.abs(s).sum() + np.abs(rhs).max())
    # ... and the SVD's solution within the forward error a backward-stable solve may have
    expected = np.linalg.lstsq(K, rhs, rcond=None)[0]
    np.testing.assert_allclose(s, expected, atol=1e3 * np.linalg.cond(K) * eps * np.abs(expected).max())


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 20), k=st.integers(1, 6))
def test_where_active_rows_repeat_the_kkt_solve_is_the_least_norm_least_squares(seed, n, k):
    """A row held twice makes K singular: the answer is the SVD's least-norm one (numpy's lstsq), not LU's noise."""
    from hqp.methods.certificate import _kkt_solve

    rng = np.random.default_rng(seed)
    K = _kkt(rng, n, min(k, n - 1), 0)
    rows = K.shape[0]
    K = np.block([[K, K[:, n : n + 1]], [K[n : n + 1, :], np.zeros((1, 1))]])  # the first row again
    rhs = rng.standard_normal(rows + 1)
    rhs[-1] = rhs[n]  # consistent: the repeated row asks the same
    expected = np.linalg.lstsq(K, rhs, rcond=None)[0]
    np.testing.assert_allclose(_kkt_solve(K, rhs), expected, atol=1e-8 * (1 + np.abs(expected).max()))
