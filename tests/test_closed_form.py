"""NSB (paper Eq. 6) and strict recursion against hand-derived closed forms."""

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import hierarchies

import hqp


def paper_case(p=(0.13, -0.045)):
    """Case study 5.1 at one robot position: obstacle avoidance over move-to-goal [m, m/s]."""
    p = np.array(p)
    po, pg, d, lam1 = np.array([0.20, -0.05]), np.array([0.40, -0.03]), 0.08, 10.0
    dist = np.linalg.norm(p - po)
    rhat = (p - po) / dist
    levels = [
        hqp.Level(A=rhat, b=[lam1 * (d - dist)], name="obstacle_avoidance"),
        hqp.Level(A=np.eye(2), b=pg - p, name="move_to_goal"),
    ]
    return levels, rhat, lam1 * (d - dist), pg - p


def test_paper_case_all_methods_give_v1_plus_tangent_projection():
    levels, rhat, e1, v2 = paper_case()
    v1 = rhat * e1  # J1^† λ1 (d - |p - po|), J1^† = r̂ for a unit row
    expected = v1 + (np.eye(2) - np.outer(rhat, rhat)) @ v2
    for method in ("nsb", "strict", "hqp"):
        np.testing.assert_allclose(hqp.solve(levels, method=method).u, expected, atol=1e-9)


def test_nsb_is_suboptimal_on_non_conflicting_tasks_where_strict_is_not():
    # u = (1, 2, 0) meets both tasks; Eq. (6) projects v2 = A2^† b2 = (1.5, 1.5, 0) and misses
    levels = [hqp.Level(A=[1.0, 0.0, 0.0], b=[1.0]), hqp.Level(A=[1.0, 1.0, 0.0], b=[3.0])]
    nsb = hqp.solve(levels, method="nsb")
    strict = hqp.solve(levels, method="strict")
    np.testing.assert_allclose(nsb.u, [1.0, 1.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(strict.u, [1.0, 2.0, 0.0], atol=1e-12)
    assert nsb.levels[1].cost == pytest.approx(0.125)
    assert strict.levels[1].cost == pytest.approx(0.0, abs=1e-20)
    np.testing.assert_allclose(hqp.solve(levels, method="hqp").u, [1.0, 2.0, 0.0], atol=1e-7)


def test_nsb_three_levels_projects_on_the_level_immediately_above():
    rng = np.random.default_rng(3)
    A = [rng.standard_normal((1, 4)), rng.standard_normal((2, 4)), rng.standard_normal((2, 4))]
    b = [rng.standard_normal(1), rng.standard_normal(2), rng.standard_normal(2)]
    P = [np.linalg.pinv(a) for a in A]
    v = [P[i] @ b[i] for i in range(3)]
    N = [np.eye(4) - P[i] @ A[i] for i in range(3)]
    expected = v[0] + N[0] @ (v[1] + N[1] @ v[2])  # Eq. (6) written out
    levels = [hqp.Level(A=A[i], b=b[i]) for i in range(3)]
    np.testing.assert_allclose(hqp.solve(levels, method="nsb").u, expected, atol=1e-12)


def test_strict_matches_the_siciliano_slotine_projector_form():
    rng = np.random.default_rng(4)
    n = 5
    A = [rng.standard_normal((2, n)), rng.standard_normal((1, n)), rng.standard_normal((3, n))]
    b = [rng.standard_normal(a.shape[0]) for a in A]
    u, NA = np.zeros(n), np.eye(n)  # textbook: u_k = u_{k-1} + (A_k N)^† (b_k - A_k u), N from stacked A
    stacked = np.zeros((0, n))
    for a, bk in zip(A, b):
        u = u + np.linalg.pinv(a @ NA) @ (bk - a @ u)
        stacked = np.vstack([stacked, a])
        NA = np.eye(n) - np.linalg.pinv(stacked) @ stacked
    levels = [hqp.Level(A=a, b=bk) for a, bk in zip(A, b)]
    np.testing.assert_allclose(hqp.solve(levels, method="strict").u, u, atol=1e-10)


def test_full_rank_primary_task_empties_the_null_space():
    levels = [hqp.Level(A=np.eye(2), b=[1.0, 2.0], name="full"), hqp.Level(A=[1.0, 1.0], b=[10.0], name="low")]
    for method in ("nsb", "strict", "hqp"):
        sol = hqp.solve(levels, method=method)
        np.testing.assert_allclose(sol.u, [1.0, 2.0], atol=1e-8)
    assert hqp.solve(levels, method="strict").levels[1].optimised is False
    assert hqp.solve(levels, method="hqp").level("low").optimised is False


def test_damped_pseudo_inverse_is_the_tikhonov_solution():
    A = np.array([[1.0, 1.0], [1.0, 1.0 + 1e-9]])  # nearly singular
    b = np.array([1.0, -1.0])
    lam = 0.1
    expected = np.linalg.solve(A.T @ A + lam**2 * np.eye(2), A.T @ b)
    for method in ("nsb", "strict"):
        u = hqp.solve([hqp.Level(A=A, b=b)], method=method, damping=lam).u
        np.testing.assert_allclose(u, expected, atol=1e-10)
        assert np.all(np.isfinite(u))


def test_saturation_scales_along_the_direction():
    levels, *_ = paper_case()
    free = hqp.solve(levels, method="nsb").u
    sol = hqp.solve(levels, method="nsb", lb=[-0.05, -0.05], ub=[0.05, 0.05])
    assert sol.status == "optimal (saturated)"
    assert np.max(np.abs(sol.u)) == pytest.approx(0.05)
    np.testing.assert_allclose(sol.u / np.linalg.norm(sol.u), free / np.linalg.norm(free), atol=1e-12)
    assert sol.saturation_scale == pytest.approx(0.05 / np.max(np.abs(free)))


@given(hierarchies(inequalities=False, bounds=False, hard_rows=False))
def test_strict_is_lexicographically_optimal(case):
    """Each level's cost under strict is the least squares of that level over the optimal set above.

    Independent check with scipy: the set where the higher levels keep strict's values is
    u0 + null(held) z; the best cost of level k there comes from lstsq.
    """
    sol = hqp.solve(case.levels(), method="strict")
    n = case.n
    held = np.zeros((0, n))
    for k, (A, b, _, _) in enumerate(case.rows):
        Z = scipy.linalg.null_space(held, rcond=1e-10) if held.shape[0] else np.eye(n)
        if Z.shape[1] == 0:
            break
        u0 = sol.u  # any point of the set works: lstsq below re-optimises over the whole null space
        # rcond relative to |A|: A Z is pure round-off when A depends on the rows above
        M = A @ Z
        z = np.linalg.pinv(M, rtol=1e-10 * np.linalg.norm(A) / max(np.linalg.norm(M, 2), 1e-300)) @ (b - A @ u0)
        best = 0.5 * np.sum((A @ (u0 + Z @ z) - b) ** 2)
        assert sol.levels[k].cost <= best + 1e-8 * (1 + best)
        held = np.vstack([held, A])


def test_the_cascades_null_space_matches_scipy():
    # one row by a Householder reflection, more rows by an SVD; the rank is judged against `scale`
    from hqp.linalg import null_space

    rng = np.random.default_rng(11)
    for n in (2, 3, 6):
        for m in (1, 2):
            for _ in range(20):
                rows = rng.standard_normal((m, n))
                rows[0, 0] *= rng.choice([-1.0, 1.0, 0.0])  # both signs of the pivot, and a zero pivot
                Z = null_space(rows, rcond=1e-10)
                assert Z.shape == (n, n - m)
                np.testing.assert_allclose(Z.T @ Z, np.eye(n - m), atol=1e-12)
                np.testing.assert_allclose(rows @ Z, 0.0, atol=1e-12)
                ref = scipy.linalg.null_space(rows)  # same subspace: equal projectors
                np.testing.assert_allclose(Z @ Z.T, ref @ ref.T, atol=1e-12)
    np.testing.assert_allclose(null_space(np.zeros((1, 3)), rcond=1e-10), np.eye(3))
    # round-off rows (a projected block whose rows lie above): no direction, judged against |A| = 1
    for m in (1, 2):
        Z = null_space(np.full((m, 3), 1e-14), rcond=1e-10, scale=1.0)
        np.testing.assert_allclose(Z @ Z.T, np.eye(3), atol=1e-12)  # the whole space is left free


@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 40),
    free=st.floats(0.2, 1.0),
    r=st.integers(0, 12),
    dependent=st.integers(0, 4),
    identity=st.booleans(),
)
def test_the_cascades_restricted_basis_is_z_times_the_svds_null_space(seed, n, free, r, dependent, identity):
    """restricted_basis(Z, F) (QR with pivoting) spans what Z times F's SVD null space spans, and is orthonormal.

    Rows some of which are combinations of the others (the rank below the count), or of
    round-off size (no direction): the rank judged against scale 1 as the SVD's.
    """
    from hqp.linalg import rank_of, restricted_basis

    rng = np.random.default_rng(seed)
    c = n if identity else max(1, round(free * n))
    Z = None if identity else np.linalg.qr(rng.standard_normal((n, c)))[0]
    F = rng.standard_normal((r, c))
    if r and dependent:
        F = np.vstack([F, rng.standard_normal((dependent, r)) @ F])  # in the span of the rows above
    if F.shape[0] and rng.random() < 0.2:
        F[0] = 1e-14 * rng.standard_normal(c)  # a round-off row: no direction (judged against scale 1)
    if F.shape[0]:
        F /= np.maximum(np.linalg.norm(F, axis=1), 1e-300)[:, None] * (1.0 if rng.random() < 0.8 else 1e14)
    got = restricted_basis(Z, F, rcond=1e-10, scale=1.0)
    s = np.linalg.svd(F, compute_uv=False) if F.shape[0] else np.zeros(0)
    k = c - rank_of(s, 1e-10, 1.0)
    assert got.shape == (n, k)
    np.testing.assert_allclose(got.T @ got, np.eye(k), atol=1e-11)
    _, _, Vt = np.linalg.svd(F) if F.shape[0] else (None, None, np.eye(c))
    ref = Vt[c - k :].T  # the right singular vectors of the singular values judged zero
    ref = ref if Z is None else Z @ ref
    np.testing.assert_allclose(got @ got.T, ref @ ref.T, atol=1e-9)  # one subspace: equal projectors
    if F.shape[0] and s[0] > 1e-6:  # unit rows (not all round-off): each fixed row is orthogonal to what is left
        np.testing.assert_allclose(F @ (got if Z is None else Z.T @ got), 0.0, atol=1e-9)


def test_the_closed_forms_of_pinv_solve_are_the_svds_answer():
    from hqp.linalg import pinv, pinv_solve

    rng = np.random.default_rng(5)
    cases = [rng.standard_normal((1, n)) for n in (2, 3, 5)]
    cases += [rng.standard_normal((2, 2)) for _ in range(20)]
    cases += [np.array([[1.0, 2.0], [2.0, 4.0]]), np.array([[1.0, 2.0], [2.0, 4.0 + 1e-12]]), np.zeros((1, 2))]
    cases += [np.zeros((2, 2)), np.eye(2) * 1e-30, np.array([[3.0, 0.0], [0.0, 1e-11]])]
    cases += [np.eye(2), np.diag([2.0, -0.5]), np.diag([0.0, 1.0]), np.diag([-1e-3, 5.0]), np.diag([1.0, -0.0])]
    for M in cases:
        r = rng.standard_normal(M.shape[0])
        for damping in (0.0, 0.3):
            ref = pinv(M, damping=damping) @ r
            np.testing.assert_allclose(pinv_solve(M, r, damping=damping), ref, rtol=1e-9, atol=1e-12)


def test_the_closed_forms_of_solve_and_null_space_are_the_svds_answer():
    from hqp.linalg import solve_and_null_space

    rng = np.random.default_rng(6)
    cases = [rng.standard_normal((1, n)) for n in (2, 3, 5)] + [rng.standard_normal((m, 1)) for m in (1, 2, 4)]
    cases += [np.zeros((1, 3)), np.zeros((2, 1)), np.full((1, 3), 1e-14)]
    for M in cases:
        r = rng.standard_normal(M.shape[0])
        for damping, scale in ((0.0, None), (0.3, None), (0.0, 1.0)):
            z, Z = solve_and_null_space(M, r, damping=damping, scale=scale)
            U, s, Vt = np.linalg.svd(M, full_matrices=True)  # the general path, by hand
            k = int(np.count_nonzero(s > 1e-10 * max(s[0] if s.size else 0.0, scale or 0.0))) if s.size else 0
            inv = s[:k] / (s[:k] ** 2 + damping**2)
            np.testing.assert_allclose(z, Vt[:k].T @ ((U[:, :k].T @ r) * inv), atol=1e-12)
            ref = Vt[k:].T
            assert Z.shape == ref.shape
            np.testing.assert_allclose(Z @ Z.T, ref @ ref.T, atol=1e-12)  # the same subspace


@given(
    st.integers(1, 40).flatmap(
        lambda n: st.tuples(
            *(st.lists(st.floats(-10, 10, allow_subnormal=False), min_size=n, max_size=n) for _ in range(3))
        )
    )
)
def test_saturation_scale_is_the_largest_admissible_factor(data):
    """Both paths of saturate (Python floats up to 16 inputs, masks above) against its definition."""
    from hqp.methods.closed_form import saturate

    u, a, b = (np.array(x) for x in data)
    lb, ub = -np.abs(a), np.abs(b)
    s = saturate(u, lb, ub)
    assert 0.0 <= s <= 1.0
    assert np.all(s * u <= ub + 1e-12)
    assert np.all(s * u >= lb - 1e-12)
    # the largest: by hand, the tightest ratio of a bound to its component
    ratios = [hi / x for x, hi in zip(u, ub) if x > hi] + [lo / x for x, lo in zip(u, lb) if x < lo]
    assert s == pytest.approx(min([1.0, *ratios]), rel=1e-15)


@pytest.mark.parametrize("n", [2, 30])
def test_saturation_refuses_bounds_that_exclude_zero_on_both_paths(n):
    from hqp.methods.closed_form import saturate

    with pytest.raises(hqp.InputError, match="needs lb <= 0 <= ub"):
        saturate(np.zeros(n), np.full(n, 0.1), np.full(n, 1.0))
    with pytest.raises(hqp.InputError, match="needs lb <= 0 <= ub"):
        saturate(np.zeros(n), None, np.full(n, -0.1))


def test_blocks_no_row_ties_are_saturated_alone_each_as_one_robot_would_be():
    """Two robots far apart, each to its goal: nsb scales each robot's Eq. (6) into its own bounds."""
    import hqp
    from hqp.methods.closed_form import coupled_blocks, saturate
    from hqp.tasks import EachRobot, MoveToGoal, RobotAvoidance, TeamState

    team = TeamState.holonomic(np.array([[0.0, 0.0], [10.0, 0.0]]))
    goals = [
        EachRobot(task=MoveToGoal(goal=[5.0, 0.0]), robots=[0]),  # 5 m/s asked of robot 0
        EachRobot(task=MoveToGoal(goal=[10.3, 0.4]), robots=[1]),  # (0.3, 0.4) of robot 1
    ]
    lb, ub = -np.ones(4), np.ones(4)
    sol = hqp.Controller([goals], method="nsb", lb=lb, ub=ub).solve(team)
    # each alone (closed form): robot 0 scaled by 1/5 along its own direction, robot 1 as it asks
    np.testing.assert_allclose(sol.u, [1.0, 0.0, 0.3, 0.4], atol=1e-12)
    assert sol.saturation_scale == pytest.approx(saturate(np.array([5.0, 0.0]), lb[:2], ub[:2]))
    # one robot's inputs are never split, even when no row ties its x to its y
    assert coupled_blocks([np.eye(4)], np.array([0, 0, 1, 1])).tolist() == [0, 0, 1, 1]
    # a row between the two makes them one block: the team is scaled as one, as the paper's saturation
    assert coupled_blocks([np.eye(4), np.array([[1.0, 0.0, -1.0, 0.0]])], np.array([0, 0, 1, 1])) is None
    near = TeamState.holonomic(np.array([[0.0, 0.0], [0.05, 0.0]]))
    pair = RobotAvoidance(safe_distance=0.1, detection_distance=0.2, approaching=False)
    tied = hqp.Controller([[pair], goals], method="nsb", lb=lb, ub=ub).solve(near).u
    free = hqp.Controller([[pair], goals], method="nsb").solve(near).u
    np.testing.assert_allclose(tied, free * saturate(free, lb, ub), atol=1e-12)


@st.composite
def block_matrices(draw):
    """A matrix whose rows fall into blocks no column joins (shuffled), some columns untouched, some blocks
    rank-deficient or tiny next to the others (the rank test is the whole matrix's): a team's level."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    blocks = draw(st.integers(1, 6))
    n = draw(st.integers(32, 70))
    cols = rng.permutation(n)
    cuts = np.sort(rng.choice(np.arange(1, n), size=blocks, replace=False))
    groups = np.split(cols, cuts)[:blocks]  # the last piece's columns stay untouched
    rows = []
    for g in groups:
        k = int(rng.integers(1, 2 * len(g) + 2))
        B = rng.standard_normal((k, len(g)))
        if rng.random() < 0.3:  # rank-deficient: rows repeated
            B = np.vstack([B[: max(1, k // 2)]] * 2)[:k]
        B *= 10.0 ** rng.choice([0.0, -6.0, -11.0], p=[0.7, 0.2, 0.1])  # a block below rcond * s_max
        block = np.zeros((B.shape[0], n))
        block[:, g] = B
        rows.append(block)
    M = np.vstack(rows)[rng.permutation(sum(r.shape[0] for r in rows))]
    return M, rng.standard_normal(M.shape[0])


@given(case=block_matrices(), damping=st.sampled_from([0.0, 0.05]))
def test_pinv_solve_by_independent_blocks_is_the_whole_svds_answer(case, damping):
    from hqp.linalg import RCOND, independent_blocks, pinv_solve

    M, r = case
    U, s, Vt = np.linalg.svd(M, full_matrices=False)  # the whole matrix at once, by hand
    k = int(np.count_nonzero(s > RCOND * s[0])) if s.size and s[0] > 0 else 0
    inv = s[:k] / (s[:k] ** 2 + damping**2)
    ref = Vt[:k].T @ (inv * (U[:, :k].T @ r))
    # the answers agree to the conditioning of what was inverted (a block's small singular values are
    # computed to its own scale there, to the whole matrix's here): a rank decided otherwise is off by O(1)
    kappa = s[0] / s[k - 1] if k else 1.0
    tol = 1e-13 * kappa * max(1.0, float(np.abs(ref).max()))
    np.testing.assert_allclose(pinv_solve(M, r, damping=damping), ref, rtol=0, atol=tol)
    blocks = independent_blocks(M)
    if blocks is not None:  # each row in one block, no entry of a row outside its block's columns
        seen = np.concatenate([rows for rows, _ in blocks])
        assert np.array_equal(np.sort(seen), np.arange(M.shape[0]))
        for rows, cols in blocks:
            outside = np.setdiff1d(np.arange(M.shape[1]), cols)
            assert not M[np.ix_(rows, outside)].any()


@given(case=block_matrices(), damping=st.sampled_from([0.0, 0.05]), scale=st.sampled_from([None, 1.0, 1e3]))
def test_solve_and_null_space_by_independent_blocks_is_the_whole_svds_answer(case, damping, scale):
    from hqp.linalg import RCOND, solve_and_null_space

    M, r = case
    U, s, Vt = np.linalg.svd(M, full_matrices=True)  # the whole matrix at once, by hand
    ref_scale = s[0] if scale is None else max(scale, s[0])
    k = int(np.count_nonzero(s > RCOND * ref_scale)) if ref_scale > 0 else 0
    inv = s[:k] / (s[:k] ** 2 + damping**2)
    ref = Vt[:k].T @ (inv * (U[:, :k].T @ r))
    z, Z = solve_and_null_space(M, r, damping=damping, scale=scale)
    kappa = s[0] / s[k - 1] if k else 1.0
    np.testing.assert_allclose(z, ref, rtol=0, atol=1e-13 * kappa * max(1.0, float(np.abs(ref).max())))
    N = Vt[k:].T
    assert Z.shape == N.shape
    np.testing.assert_allclose(Z.T @ Z, np.eye(Z.shape[1]), atol=1e-12)  # orthonormal
    np.testing.assert_allclose(Z @ Z.T, N @ N.T, atol=1e-12 * kappa)  # the same subspace


def test_the_restricted_basis_leaves_the_callers_basis_as_it_was():
    """Z is read, never written: a Fortran-ordered Z (a previous level's answer) is not overwritten in place."""
    from hqp.linalg import restricted_basis

    rng = np.random.default_rng(3)
    Z = np.asfortranarray(np.linalg.qr(rng.standard_normal((12, 9)))[0])
    before = Z.copy()
    F = rng.standard_normal((3, 9))
    got = restricted_basis(Z, F / np.linalg.norm(F, axis=1)[:, None], rcond=1e-10, scale=1.0)
    np.testing.assert_array_equal(Z, before)
    assert got.shape == (12, 6)
    assert not np.shares_memory(got, Z)


def _blocks_by_hand(rows: np.ndarray, groups: np.ndarray) -> list[set[int]]:
    """The robots joined by rows, directly or in a chain, by union-find over each row's robots."""
    parent = list(range(int(groups.max()) + 1))

    def root(r: int) -> int:
        while parent[r] != r:
            r = parent[r]
        return r

    for row in rows:
        robots = sorted({int(groups[j]) for j in np.flatnonzero(row)})
        for other in robots[1:]:
            parent[root(other)] = root(robots[0])
    out: dict[int, set[int]] = {}
    for r in range(len(parent)):
        out.setdefault(root(r), set()).add(r)
    return sorted(out.values(), key=min)


@given(st.integers(0, 2**32 - 1), st.integers(2, 90), st.integers(0, 40), st.sampled_from(["dense", "sparse"]))
@settings(max_examples=60, deadline=None)
def test_coupled_blocks_are_the_robots_rows_join(seed, robots, pair_rows, kind):
    """Both paths (dense arrays up to DENSE_ROBOTS robots; scipy.sparse beyond, or for sparse rows) by union-find."""
    from scipy import sparse

    from hqp.methods.closed_form import coupled_blocks

    rng = np.random.default_rng(seed)
    groups = np.repeat(np.arange(robots), 2)
    rows = np.zeros((pair_rows, 2 * robots))
    for k in range(pair_rows):  # a pair row: two robots' inputs
        i, j = rng.choice(robots, size=2, replace=False)
        rows[k, 2 * i : 2 * i + 2] = rng.normal(size=2)
        rows[k, 2 * j] = rng.normal()
    goals = np.eye(2 * robots)[rng.permutation(2 * robots)[:robots]]  # some robots' own rows, joining none
    matrices = [rows, goals] if kind == "dense" else [sparse.csr_matrix(rows), sparse.csr_matrix(goals)]
    labels = coupled_blocks(matrices, groups)
    expected = _blocks_by_hand(np.vstack([rows, goals]), groups)
    if labels is None:
        assert len(expected) == 1
        return
    found = {}
    for r in range(robots):
        assert labels[2 * r] == labels[2 * r + 1]  # a robot's inputs are one block
        found.setdefault(int(labels[2 * r]), set()).add(r)
    assert sorted(found.values(), key=min) == expected
