"""Team tasks: Jacobians against finite differences, two-level stacks against Eq. (6), a team round an obstacle."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import hqp
from hqp import robots
from hqp.tasks import (
    Barycenter,
    EachRobot,
    EdgeFormation,
    Formation,
    MoveToGoal,
    ObstacleAvoidance,
    ObstacleClearance,
    PointsClearance,
    PointState,
    RobotAvoidance,
    RobotClearance,
    Spread,
    TeamState,
)

SQUARE = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])

positions = arrays(np.float64, (4, 2), elements=st.floats(-1.0, 1.0))


def team_tasks():
    """Every team task with σ a smooth function of p (the pair tasks with every pair close)."""
    return [
        Barycenter(goal=(1.0, 0.5)),
        Barycenter(goal=(0.0, 0.0), robots=[0, 2]),
        Formation(offsets=SQUARE),
        Formation(offsets=SQUARE[:3] * 2.0, robots=[3, 1, 0]),
        EdgeFormation(edges=[(0, 1, (-0.2, 0.0)), (2, 1, (0.0, 0.2)), (3, 0, (0.0, 0.2))]),
        Spread(variance=0.02),
        Spread(variance=0.01, robots=[1, 2, 3]),
        RobotAvoidance(safe_distance=0.06, detection_distance=10.0),
    ]


def sigma_of(task, p):
    return np.atleast_1d(np.asarray(task.evaluate(TeamState.holonomic(p)).sigma, dtype=float))


@settings(max_examples=40, deadline=None)
@given(positions)
@pytest.mark.parametrize("index", range(len(team_tasks())))
def test_team_task_jacobians_are_the_central_differences(index, p):
    task = team_tasks()[index]
    distances = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(4)
    if distances.min() < 1e-2:  # a pair's distance is not smooth where two robots meet
        return
    J = np.asarray(task.evaluate(TeamState.holonomic(p)).jacobian)
    h = 1e-6
    fd = np.zeros_like(J)
    for c in range(8):
        dp = np.zeros(8)
        dp[c] = h
        fd[:, c] = (sigma_of(task, p + dp.reshape(4, 2)) - sigma_of(task, p - dp.reshape(4, 2))) / (2 * h)
    np.testing.assert_allclose(J, fd, atol=1e-6)


def test_rows_act_through_each_robots_own_control_point():
    # unicycles with offset points: A u must be the rate of σ along the robots' motion
    cps = [robots.OffsetPoint(offset=0.02 + 0.01 * i) for i in range(4)]
    rng = np.random.default_rng(3)
    states = [np.array([*SQUARE[i], rng.uniform(-3, 3)]) for i in range(4)]
    u = rng.uniform(-0.05, 0.05, 8)  # (v, omega) per robot

    def team_sigma(task, ss):
        team = TeamState.of(cps, ss)
        return np.atleast_1d(np.asarray(task.evaluate(team).sigma, dtype=float))

    def moved(h):
        out = []
        for i, s in enumerate(states):
            v, w = u[2 * i : 2 * i + 2]
            out.append(s + h * np.array([v * math.cos(s[2]), v * math.sin(s[2]), w]))
        return out

    team = TeamState.of(cps, states)
    assert team.n == 8
    for task in team_tasks():
        A = task.rows(team).A
        rate = (team_sigma(task, moved(1e-6)) - team_sigma(task, moved(-1e-6))) / 2e-6
        np.testing.assert_allclose(A @ u, rate, atol=1e-7)


@settings(max_examples=40, deadline=None)
@given(positions, st.floats(0.01, 0.06))
def test_formation_over_barycenter_is_eq_6_by_hand(p, variance):
    # Eq. (6) in numpy: v1 + (I - J1^+ J1) v2, with J_p = I
    for top, bottom in (
        (Formation(offsets=SQUARE, gain=2.0), Barycenter(goal=(1.2, 0.0), gain=0.5)),
        (Spread(variance=variance), Barycenter(goal=(-0.3, 0.4))),
        (EdgeFormation(edges=[(0, 1, (-0.2, 0.0)), (1, 2, (0.0, -0.2))]), Formation(offsets=SQUARE)),
    ):
        team = TeamState.holonomic(p)
        levels = []
        for task in (top, bottom):
            _, J, err, _ = task.evaluate(team).arrays(columns=8)
            levels.append((J, task.gain * err))
        (J1, x1), (J2, x2) = levels
        J1p = np.linalg.pinv(J1, rcond=1e-10)
        expected = J1p @ x1 + (np.eye(8) - J1p @ J1) @ (np.linalg.pinv(J2, rcond=1e-10) @ x2)
        u = hqp.Controller([top, bottom], method="nsb").solve(team).u
        np.testing.assert_allclose(u, expected, atol=1e-9)


def test_a_pair_is_in_only_while_the_motion_below_brings_it_closer():
    # robots 0 and 1 closer than the detection distance; the goal below moves robot 0 only
    p = np.array([[0.0, 0.0], [0.08, 0.0], [1.0, 1.0], [2.0, 2.0]])
    avoid = RobotAvoidance(safe_distance=0.06, detection_distance=0.10)
    for goal, in_ in (((0.5, 0.0), True), ((-0.5, 0.0), False)):
        ctrl = hqp.Controller([avoid, EachRobot(task=MoveToGoal(goal=goal), robots=[0])], method="nsb")
        sol = ctrl.solve(TeamState.holonomic(p))
        assert (["RobotAvoidance"] in ctrl.active) is in_
        if in_:  # the pair's row holds: d/dt |p0 - p1| = lambda (d - |p0 - p1|)
            rhat = np.array([-1.0, 0.0])
            rate = rhat @ (sol.u[0:2] - sol.u[2:4])
            assert rate == pytest.approx(1.0 * (0.06 - 0.08), abs=1e-12)
    # without the rule every close pair is in
    rows = RobotAvoidance(safe_distance=0.06, detection_distance=0.10, approaching=False).rows(TeamState.holonomic(p))
    assert rows.A.shape == (1, 8)


def test_each_robot_applies_the_tasks_own_rule_per_robot():
    # robot 0 drives into the obstacle, robot 1 is within reach but drives away, robot 2 is far
    obstacle = ObstacleAvoidance(center=(0.0, 0.0), safe_distance=0.08, detection_distance=0.10, gain=10.0)
    each = EachRobot(task=obstacle)
    p = np.array([[-0.09, 0.0], [0.09, 0.0], [1.0, 0.0], [2.0, 0.0]])
    ctrl = hqp.Controller([each, Barycenter(goal=(10.0, 0.0))], method="nsb")
    sol = ctrl.solve(TeamState.holonomic(p))
    rows = each.rows_below(TeamState.holonomic(p), np.tile([1.0, 0.0], 4))
    assert rows.A.shape == (1, 8)  # robot 0's row only
    np.testing.assert_allclose(rows.A[0], [-1.0, 0, 0, 0, 0, 0, 0, 0])
    # robot 0's row is met: its distance grows at lambda (d - sigma)
    assert -sol.u[0] == pytest.approx(10.0 * (0.08 - 0.09), abs=1e-12)


@pytest.mark.parametrize("obstacle", [(0.60, 0.03), (0.60, 0.0), (0.60, -0.05), (0.55, 0.08)])
@pytest.mark.parametrize("scheme", ["hqp, set-based", "nsb"])
def test_a_square_team_gets_round_the_obstacle_wherever_it_is(obstacle, scheme):
    # formation.yaml's set-up with holonomic points: 0.05 m/s per component, 50 ms steps
    dt, v_max = 0.05, 0.05
    if scheme == "nsb":
        stack = [
            EachRobot(task=ObstacleAvoidance(center=obstacle, safe_distance=0.08, detection_distance=0.10, gain=10.0)),
            RobotAvoidance(safe_distance=0.06, detection_distance=0.10, gain=10.0),
            Formation(offsets=SQUARE, gain=0.5),
            Barycenter(goal=(1.2, 0.0), gain=0.1),  # the saturation scales every robot: small gains
        ]
    else:
        stack = [
            [
                EachRobot(task=ObstacleClearance(center=obstacle, safe_distance=0.08, gain=2.0), within=0.15),
                RobotClearance(safe_distance=0.06, detection_distance=0.15, gain=2.0),
            ],
            Formation(offsets=SQUARE),
            Barycenter(goal=(1.2, 0.0)),
        ]
    ctrl = hqp.Controller(stack, method=scheme.split(",")[0], lb=[-v_max] * 8, ub=[v_max] * 8)
    p = SQUARE.copy()
    to_obstacle, to_robot = np.inf, np.inf
    for _ in range(1400):
        p = p + dt * ctrl.solve(TeamState.holonomic(p)).u.reshape(4, 2)
        to_obstacle = min(to_obstacle, float(np.min(np.linalg.norm(p - obstacle, axis=1))))
        to_robot = min(to_robot, float(np.min(np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(4))))
    barycenter = p.mean(axis=0)
    assert to_obstacle >= 0.08 - 1e-3
    assert to_robot >= 0.06 - 1e-3
    assert np.linalg.norm(barycenter - (1.2, 0.0)) < 0.02
    assert np.sqrt(np.mean(np.sum((p - barycenter - SQUARE) ** 2, axis=1))) < 0.01


def test_bad_team_input_is_named():
    team = TeamState.holonomic(SQUARE)
    with pytest.raises(hqp.InputError, match="3 offsets for 4 robots"):
        Formation(offsets=SQUARE[:3], name="square").rows(team)
    with pytest.raises(hqp.InputError, match=r"robots must be distinct indices in 0\.\.3"):
        Barycenter(robots=[0, 4]).rows(team)
    with pytest.raises(hqp.InputError, match="single-point"):
        EachRobot(task=Barycenter())
    with pytest.raises(hqp.InputError, match="edge 0"):
        EdgeFormation(edges=[(1, 1, (0.0, 0.0))]).rows(team)
    with pytest.raises(hqp.InputError, match="safe_distance <= detection_distance"):
        RobotAvoidance(safe_distance=0.2, detection_distance=0.1)
    with pytest.raises(hqp.InputError, match="shape"):
        TeamState.holonomic([1.0, 2.0])
    for per_row in (RobotAvoidance, lambda **kw: EachRobot(task=MoveToGoal(), **kw)):
        with pytest.raises(hqp.InputError, match="it takes no activation"):  # it would be ignored
            per_row(activation=hqp.tasks.Activation(within=0.1))


def test_head_on_nsb_projects_the_pair_row_away_where_strict_holds_it():
    # docs/teams.md: an obstacle straight ahead of two robots stops the first on its circle;
    # Eq. (6) projects the pair row on the obstacle row's null space and lets the second
    # close in, the strict recursion solves the pair row inside it
    obstacle, dt, v_max = (0.50, 0.10), 0.05, 0.05
    closest = {}
    for method in ("nsb", "strict"):
        stack = [
            EachRobot(task=ObstacleAvoidance(center=obstacle, safe_distance=0.08, detection_distance=0.10, gain=10.0)),
            RobotAvoidance(safe_distance=0.06, detection_distance=0.10, gain=10.0),
            Formation(offsets=SQUARE, gain=0.5),
            Barycenter(goal=(1.2, 0.0), gain=0.1),
        ]
        ctrl = hqp.Controller(stack, method=method, lb=[-v_max] * 8, ub=[v_max] * 8)
        p, closest[method] = SQUARE.copy(), np.inf
        for _ in range(1000):
            p = p + dt * ctrl.solve(TeamState.holonomic(p)).u.reshape(4, 2)
            gaps = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(4)
            closest[method] = min(closest[method], float(gaps.min()))
    assert closest["nsb"] < 0.05
    assert closest["strict"] >= 0.06 - 1e-3


def test_points_clearance_rows_are_obstacle_clearance_rows_of_each_near_point():
    team = TeamState.holonomic([[0.0, 0.0], [1.0, 0.0]])
    q0 = np.array([[0.1, 0.05], [0.5, 0.5]])  # robot 0: one point near, one beyond `within`
    task = PointsClearance(points=[q0, np.zeros((0, 2))], safe_distances=[0.08, 0.08], within=0.3, gain=2.0)
    rows = task.rows(team)
    one = ObstacleClearance(center=q0[0], safe_distance=0.08, gain=2.0).rows(team.robot(0))
    np.testing.assert_allclose(rows.G, one.G)
    np.testing.assert_allclose(rows.h, one.h)
    scan = np.array([[1.0, 0.0], [1.02, 0.0], [1.04, 0.01], [2.0, 0.0], [2.05, 0.0]])
    kept = PointsClearance.nearest_per_cluster(scan, origin=(0.0, 0.0), gap=0.1)
    np.testing.assert_allclose(kept, [[1.0, 0.0], [2.0, 0.0]])  # the nearest of each run of beams


def test_more_activation_passes_take_the_pairs_a_neighbour_s_avoidance_pushes_together():
    """A, B, C, D on a line, B-C and C-D already inside the safe distance, only A's goal moving it (onto B).

    One pass (the paper's rule): only A-B closes under the goals, and Eq. (6) pushes B on to C. Each
    further pass takes the pair the solved motion closes next: B-C, then C-D; then nothing comes in.
    Every pass against Eq. (6) by hand with numpy's pseudo-inverse.
    """
    d, lam = 0.06, 1.0
    p = np.array([[0.0, 0.0], [0.07, 0.0], [0.12, 0.0], [0.17, 0.0]])  # AB 7 cm (in the band), BC, CD 5 cm
    goal = np.array([0.5, 0.0])
    v_goal = np.zeros(8)
    v_goal[0:2] = goal - p[0]  # MoveToGoal's own velocity for A; the others have no goal

    def pair_row(i: int) -> tuple[np.ndarray, float]:  # robots i and i + 1
        r = p[i] - p[i + 1]
        dist = float(np.linalg.norm(r))
        row = np.zeros(8)
        row[2 * i : 2 * i + 2], row[2 * i + 2 : 2 * i + 4] = r / dist, -r / dist
        return row, lam * (d - dist)

    def eq6(pairs: int) -> np.ndarray:  # the first `pairs` pair rows over the goal
        rows = np.array([pair_row(i)[0] for i in range(pairs)])
        b = np.array([pair_row(i)[1] for i in range(pairs)])
        J_pinv = np.linalg.pinv(rows)
        return J_pinv @ b + (np.eye(8) - J_pinv @ rows) @ v_goal

    for passes, pairs, settled in ((1, 1, True), (2, 2, False), (3, 3, True), (8, 3, True)):
        avoid = RobotAvoidance(safe_distance=d, detection_distance=0.10, gain=lam)
        ctrl = hqp.Controller(
            [avoid, EachRobot(task=MoveToGoal(goal=goal), robots=[0])], method="nsb", activation_passes=passes
        )
        sol = ctrl.solve(TeamState.holonomic(p))
        np.testing.assert_allclose(sol.u, eq6(pairs), atol=1e-12)
        # one pass is the paper's rule, nothing to say; a cap reached while rows still come in is said
        assert sol.activation_unsettled is not settled
        rates = [float(pair_row(i)[0] @ sol.u) for i in range(3)]
        if pairs < 3:
            assert rates[pairs] < 0.0  # the next pair pushed together, already inside the safe distance
        for i in range(pairs):
            assert rates[i] == pytest.approx(pair_row(i)[1], abs=1e-12)  # each row in holds
    with pytest.raises(hqp.InputError, match="activation_passes must be an integer >= 1"):
        hqp.Controller([avoid], activation_passes=0)


@settings(max_examples=40, deadline=None)
@given(positions, arrays(np.float64, 4, elements=st.floats(0.0, 0.3)))
def test_with_radii_a_pair_s_distance_is_its_bodies_gap(p, radii):
    """σ_ij = |p_i - p_j| - r_i - r_j for every pair within reach, by brute force over the pairs."""
    task = RobotAvoidance(safe_distance=0.05, detection_distance=0.6, radii=radii, approaching=False)
    pairs, sig, _ = task.pairs(TeamState.holonomic(p))
    expected = {}
    for i in range(4):
        for j in range(i + 1, 4):
            gap = math.hypot(*(p[i] - p[j])) - radii[i] - radii[j]
            if gap < 0.6:
                expected[(i, j)] = gap
    assert dict(zip(pairs, sig.tolist())) == pytest.approx(expected, abs=1e-12)


def test_beyond_splits_the_pairs_between_two_tasks_by_distance():
    p = np.array([[0.0, 0.0], [0.1, 0.0], [1.0, 0.0], [1.3, 0.0]])
    near = RobotAvoidance(safe_distance=0.05, detection_distance=0.2, approaching=False)
    far = RobotAvoidance(safe_distance=0.05, detection_distance=0.5, beyond=0.2, approaching=False)
    team = TeamState.holonomic(p)
    assert near.pairs(team)[0] == [(0, 1)]
    assert far.pairs(team)[0] == [(2, 3)]  # 0.3 apart: the far task's, not the near one's


def test_passing_rows_turn_each_robot_to_its_right_while_the_pair_closes():
    """Head-on along x: robot 0 (going +x) is asked to veer to -y, robot 1 (going -x) to +y, at the speed."""
    from hqp.tasks import RobotPassing

    p = np.array([[0.0, 0.0], [0.4, 0.0]])
    passing = RobotPassing(safe_distance=0.05, detection_distance=1.0, speed=0.3)
    team = TeamState.holonomic(p)
    closing_in = np.array([1.0, 0.0, -1.0, 0.0])
    rows = passing.rows_below(team, closing_in)
    # r_01 = (p0 - p1)/|.| = (-1, 0); t = r turned by +90 deg = (0, -1): t^T (u0 - u1) = 0.3
    np.testing.assert_allclose(rows.A, [[0.0, -1.0, 0.0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(rows.b, [0.3])
    u = np.linalg.pinv(rows.A) @ rows.b  # what the row alone asks, least norm
    assert u[1] == pytest.approx(-0.15)  # robot 0, heading +x toward robot 1: its right is -y
    assert u[3] == pytest.approx(0.15)  # robot 1, heading -x: its right is +y
    assert passing.rows_below(team, -closing_in).A.shape[0] == 0  # moving apart: no row


def test_passing_is_for_pairs_that_meet_head_on_not_for_neighbours_side_by_side():
    from hqp.tasks import RobotPassing

    team = TeamState.holonomic(np.array([[0.0, 0.0], [0.4, 0.0]]))
    passing = RobotPassing(safe_distance=0.05, detection_distance=1.0, speed=0.3)
    head_on = np.array([1.0, 0.1, -1.0, 0.0])  # closing along r, a little across: within 45 deg
    alongside = np.array([0.2, 1.0, 0.0, 1.0])  # both +y at 1 m/s, one 0.2 toward the other: relative (0.2, 0)
    grazing = np.array([0.3, 1.0, 0.0, 0.0])  # closing at 0.3 m/s but passing across at 1 m/s: over 45 deg
    assert passing.rows_below(team, head_on).A.shape[0] == 1
    assert passing.rows_below(team, alongside).A.shape[0] == 1  # what counts is the relative motion
    assert passing.rows_below(team, grazing).A.shape[0] == 0


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 40), st.integers(0, 200), st.integers(0, 2**31 - 1))
def test_pair_rows_are_each_pairs_own_product_bit_for_bit(N, k, seed):
    """The rows made in chunks of stacked products, against d_k (J_i - J_j) one pair at a time."""
    from hqp.tasks.team import _pair_rows

    rng = np.random.default_rng(seed)
    team = TeamState(rng.uniform(size=(N, 2)), rng.normal(size=(2 * N, 2 * N)))
    pairs = [tuple(int(x) for x in sorted(rng.choice(N, 2, replace=False))) for _ in range(k)]
    d = rng.normal(size=(k, 2))
    one_by_one = [
        d[q] @ (team.jacobian[2 * i : 2 * i + 2] - team.jacobian[2 * j : 2 * j + 2]) for q, (i, j) in enumerate(pairs)
    ]
    np.testing.assert_array_equal(_pair_rows(team, pairs, d), np.array(one_by_one).reshape(k, 2 * N))


@settings(max_examples=40, deadline=None)
@given(st.integers(50, 90), st.integers(1, 3), st.integers(0, 150), st.integers(0, 2**31 - 1))
def test_a_large_teams_sparse_pair_rows_are_the_dense_ones(N, w, k, seed):
    """From SPARSE_PAIRS_FROM inputs the clearance rows are CSR: entry for entry the dense rows, each robot's
    block of J_p on its own inputs; a J_p that is not block-diagonal keeps the dense rows."""
    from hqp.tasks.team import SPARSE_PAIRS_FROM, _pair_rows, _sparse_pair_rows, robot_blocks

    rng = np.random.default_rng(seed)
    points = [PointState(rng.uniform(size=2), rng.normal(size=(2, w)) * (rng.random((2, w)) < 0.8)) for _ in range(N)]
    team = TeamState.from_points(points)
    a = rng.integers(0, N, k)
    b = (a + rng.integers(1, N, k)) % N  # a != b, either order
    d = rng.normal(size=(k, 2))
    rows = _sparse_pair_rows(team, a, b, d)
    assert rows is not None
    assert rows.has_canonical_format
    pairs = list(zip(a.tolist(), b.tolist()))
    dense = _pair_rows(team, pairs, d)
    # entry for entry, to the rounding of a two-term product: numpy's matmul may fuse the multiply and the add
    # (OpenBLAS's FMA kernels) where the sparse product does not, an ulp apart (1.4e-15 relative, seen here)
    J = team.jacobian
    bound = np.array(
        [np.abs(d[q]) @ np.abs(J[2 * i : 2 * i + 2] - J[2 * j : 2 * j + 2]) for q, (i, j) in enumerate(pairs)]
    )
    assert np.all(np.abs(rows.toarray() - dense) <= 2 * np.finfo(float).eps * bound.reshape(dense.shape))  # k = 0
    assert robot_blocks(team) is not None
    J = team.jacobian.copy()
    J[0, w] = 1.0  # robot 0's point moved by robot 1's first input: not block-diagonal
    coupled = TeamState(team.positions, J)
    assert robot_blocks(coupled) is None
    assert _sparse_pair_rows(coupled, a, b, d) is None
    # the task: CSR rows on the team, dense below SPARSE_PAIRS_FROM inputs and for NSB's pair rows
    task = RobotClearance(safe_distance=0.02, detection_distance=0.2)
    G = task.rows(team).G
    assert (team.n >= SPARSE_PAIRS_FROM) == (type(G).__module__.startswith("scipy.sparse"))
    assert isinstance(RobotAvoidance(safe_distance=0.02, detection_distance=0.2).rows(team).A, np.ndarray)


def test_a_large_flock_with_sparse_pair_rows_flies_as_with_dense_ones(monkeypatch):
    """The central 60-robot flock, 1 s, pair rows CSR (the sparse cascade reads them as they are) or dense."""
    import hqp.tasks.team as team_module
    from hqp.bench.mission_scaling import flock_overrides
    from hqp.mission import load_mission
    from hqp.sim import simulation_for

    spec = load_mission(Path(__file__).parent.parent / "missions" / "flock.yaml", flock_overrides(60, "central", 1.0))
    poses = []
    for sparse_from in (100, 10**9):
        monkeypatch.setattr(team_module, "SPARSE_PAIRS_FROM", sparse_from)
        poses.append(np.array(simulation_for(spec).run().pose))
    np.testing.assert_allclose(poses[0], poses[1], atol=1e-9)
    # and the same hierarchy under a dense method (weighted takes inequality rows): its levels made dense
    monkeypatch.setattr(team_module, "SPARSE_PAIRS_FROM", 100)
    weighted = load_mission(
        Path(__file__).parent.parent / "missions" / "flock.yaml",
        [*flock_overrides(60, "central", 0.2), "coordination.method=weighted"],
    )
    assert len(simulation_for(weighted).run().pose) == 5


@settings(max_examples=30, deadline=None)
@given(st.integers(2, 30), st.integers(1, 3), st.integers(0, 2**31 - 1), st.booleans())
def test_each_inputs_robot_is_the_robot_whose_point_it_moves(N, w, seed, coupled):
    """hqp.controller.input_groups, by blocks or by the whole J_p, against a loop over the inputs by hand."""
    from hqp.controller import input_groups

    rng = np.random.default_rng(seed)
    points = [PointState(rng.uniform(size=2), rng.normal(size=(2, w)) * (rng.random((2, w)) < 0.7)) for _ in range(N)]
    team = TeamState.from_points(points)
    if coupled:
        J = team.jacobian.copy()
        J[2 * (N - 1), 0] = 1.0  # the last robot's point also moves with robot 0's first input
        team = TeamState(team.positions, J)
    expected, spare = [], N
    for c in range(team.n):
        movers = [i for i in range(N) if np.any(team.jacobian[2 * i : 2 * i + 2, c] != 0)]
        if movers:
            expected.append(movers[0])
        else:  # an input that moves no point: a group of its own
            expected.append(spare)
            spare += 1
    np.testing.assert_array_equal(input_groups(team), expected)


@settings(max_examples=30, deadline=None)
@given(st.integers(50, 90), st.integers(1, 3), st.integers(1, 40), st.integers(0, 2**31 - 1))
def test_a_large_teams_task_jacobian_through_the_points_by_blocks_is_the_product(N, w, m, seed):
    """J J_p robot by robot (each robot's block of J_p on its own inputs) against the whole product."""
    from hqp.tasks.team import through_points

    rng = np.random.default_rng(seed)
    points = [PointState(rng.uniform(size=2), rng.normal(size=(2, w))) for _ in range(N)]
    team = TeamState.from_points(points)
    J = rng.normal(size=(m, 2 * N))
    np.testing.assert_allclose(through_points(J, team), J @ team.jacobian, rtol=1e-13, atol=1e-13)
    coupled = team.jacobian.copy()
    coupled[1, -1] = 2.0  # robot 0's y moves with the last input: the whole product
    other = TeamState(team.positions, coupled)
    np.testing.assert_array_equal(through_points(J, other), J @ coupled)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 40), st.integers(1, 3), st.integers(0, 2**31 - 1), st.booleans(), st.booleans())
def test_a_teams_jacobians_are_its_robots_blocks_side_by_side(N, w, seed, mixed, no_heading):
    """TeamState.from_points against the blocks placed one robot after the other by hand."""
    rng = np.random.default_rng(seed)
    sizes = rng.integers(1, 4, N) if mixed else np.full(N, w)
    points = [
        PointState(
            rng.uniform(size=2),
            rng.normal(size=(2, int(k))),
            float(rng.uniform(-3, 3)),
            None if (no_heading and i == N - 1) else rng.normal(size=int(k)),
        )
        for i, k in enumerate(sizes)
    ]
    team = TeamState.from_points(points)
    n = int(sizes.sum())
    J, Jt = np.zeros((2 * N, n)), np.zeros((N, n))
    col = 0
    for i, (p, k) in enumerate(zip(points, sizes)):
        J[2 * i : 2 * i + 2, col : col + k] = p.jacobian
        Jt[i, col : col + k] = 0.0 if p.heading_jacobian is None else p.heading_jacobian
        col += k
    np.testing.assert_array_equal(team.jacobian, J)
    np.testing.assert_array_equal(team.heading_jacobian, Jt)
    np.testing.assert_array_equal(team.positions, np.array([p.position for p in points]))


def test_a_team_from_arrays_is_the_team_from_its_points():
    """TeamState.from_arrays (a team of one robot kind, at once) against from_points' loop over mixed kinds' path."""
    rng = np.random.default_rng(4)
    poses = np.column_stack([rng.uniform(-1, 1, (7, 2)), rng.uniform(-3, 3, 7)])
    cp = robots.OffsetPoint(offset=0.05)
    at_once = TeamState.from_arrays(*cp.team(poses)[:2], poses[:, 2].copy(), cp.team(poses)[2])
    by_hand = np.zeros((14, 14))
    for i, pose in enumerate(poses):  # the block-diagonal J_p written block by block
        by_hand[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = cp.jacobian(pose)
    np.testing.assert_array_equal(at_once.jacobian, by_hand)
    from_points = TeamState.from_points([PointState.of(cp, pose) for pose in poses])
    for field in ("positions", "jacobian", "headings", "heading_jacobian"):
        np.testing.assert_array_equal(getattr(at_once, field), getattr(from_points, field))


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 60), st.integers(1, 3), st.integers(0, 2**31 - 1))
def test_a_teams_blocks_given_by_its_constructor_are_the_ones_a_scan_of_its_jacobian_finds(N, w, seed):
    """from_arrays and holonomic hand robot_blocks the blocks they built J_p from: the scan's, bit for bit."""
    from hqp.tasks.team import robot_blocks

    rng = np.random.default_rng(seed)
    jacobians = rng.normal(size=(N, 2, w)) * (rng.random((N, 2, w)) < 0.8)
    built = TeamState.from_arrays(rng.uniform(size=(N, 2)), jacobians, rng.uniform(size=N), rng.normal(size=(N, w)))
    for team in (built, TeamState.holonomic(rng.uniform(size=(N, 2)))):
        scanned = robot_blocks(TeamState(team.positions, team.jacobian))  # no blocks given: found by the scan
        assert scanned is not None
        np.testing.assert_array_equal(robot_blocks(team), scanned)
    np.testing.assert_array_equal(built.blocks, jacobians)
