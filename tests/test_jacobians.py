"""Control-point and task Jacobians against finite differences at random states (seeded)."""

import numpy as np
import pytest

from hqp import robots
from hqp.tasks import (
    ExecuteKick,
    HeadingAlignment,
    MoveToGoal,
    ObstacleAvoidance,
    ObstacleClearance,
    PointState,
    SetTask,
    StayInField,
    Task,
)

RNG = np.random.default_rng(2026)
# finite differences of the exact flow over eps seconds: the error is O(eps) in the second
# derivative of p along the flow; 1e-6 s gives agreement to ~1e-6 relative
EPS, TOL = 1e-6, 1e-5


def random_state():
    return np.array([*RNG.uniform(-1, 1, 2), RNG.uniform(-np.pi, np.pi)])


def flow(cp, state, u, dt):
    """Advance the robot under control point ``cp`` with input ``u`` for ``dt`` (no saturation)."""
    if isinstance(cp, robots.WheelSpeeds):
        return cp.drive.step(state, u, dt)
    if isinstance(cp, robots.OffsetPoint):
        return robots.Unicycle().step(state, u, dt)
    if isinstance(cp, robots.BodyVelocityPoint):  # the unicycle under the command (v, omega) it gives
        return robots.Unicycle().step(state, cp.command(state, u), dt)
    return np.array([*(state[:2] + dt * np.asarray(u)), state[2]])  # holonomic: p' = u


CONTROL_POINTS = [
    robots.HolonomicPoint(controller=robots.HeadingController()),
    robots.OffsetPoint(offset=0.03),
    robots.OffsetPoint(offset=-0.05),
    robots.BodyVelocityPoint(offset=0.05),
    robots.WheelSpeeds(drive=robots.DifferentialDrive(wheel_radius=0.01, wheelbase=0.05), offset=0.04),
]


@pytest.mark.parametrize("cp", CONTROL_POINTS, ids=lambda c: type(c).__name__)
def test_control_point_jacobians_match_the_flow(cp):
    for _ in range(50):
        state, u = random_state(), RNG.uniform(-1, 1, 2)
        later = flow(cp, state, u, EPS)
        fd = (cp.position(later) - cp.position(state)) / EPS
        np.testing.assert_allclose(fd, cp.jacobian(state) @ u, atol=TOL * (1 + np.abs(u).max()))
        fd_heading = (later[2] - state[2]) / EPS
        assert fd_heading == pytest.approx(cp.heading_jacobian(state) @ u, abs=TOL)


def test_body_velocity_point_is_the_offset_point_with_its_turn_scaled_by_the_offset():
    """u = (v, l w): the same point, a rotation for Jacobian, the bounds and the command in (v, w)."""
    body, offset = robots.BodyVelocityPoint(offset=0.2, v_max=0.5, omega_max=2.0), robots.OffsetPoint(offset=0.2)
    for _ in range(20):
        state, (v, w) = random_state(), RNG.uniform(-1, 1, 2)
        np.testing.assert_allclose(body.position(state), offset.position(state), atol=1e-15)
        J = body.jacobian(state)
        np.testing.assert_allclose(J.T @ J, np.eye(2), atol=1e-15)
        np.testing.assert_allclose(J @ [v, 0.2 * w], offset.jacobian(state) @ [v, w], atol=1e-15)
        np.testing.assert_allclose(body.command(state, [v, 0.2 * w]), [v, w], atol=1e-15)
    lb, ub = body.bounds()
    np.testing.assert_allclose(ub, [0.5, 0.2 * 2.0])
    np.testing.assert_allclose(lb, -ub)
    with pytest.raises(ValueError, match="offset must be > 0"):
        robots.BodyVelocityPoint(offset=0.0)


def test_offset_point_jacobian_has_determinant_offset_and_zero_offset_is_singular_not_nan():
    for ell in (0.03, -0.2):
        assert np.linalg.det(robots.OffsetPoint(offset=ell).jacobian(random_state())) == pytest.approx(ell)
    J = robots.OffsetPoint(offset=0.0).jacobian(random_state())
    assert np.all(np.isfinite(J))
    assert np.linalg.matrix_rank(J) == 1


def task_sigma(task, p, theta):
    point = PointState(position=p, jacobian=np.eye(2), heading=theta, heading_jacobian=np.zeros(2))
    sigma, J, _, _ = task.evaluate(point).arrays()
    return sigma, J


TASKS = [
    MoveToGoal(goal=(0.4, -0.03)),
    ObstacleAvoidance(center=(0.2, -0.05)),
    ObstacleClearance(center=(-0.3, 0.1)),
    StayInField(x_min=-1, x_max=1, y_min=-1, y_max=1),
    HeadingAlignment(heading=0.7),
]


@pytest.mark.parametrize("task", TASKS, ids=lambda t: type(t).__name__)
def test_task_jacobians_match_central_differences(task):
    for _ in range(50):
        p, theta = RNG.uniform(-1, 1, 2), RNG.uniform(-3, 3)
        _, J = task_sigma(task, p, theta)
        s = np.array([*p, theta])
        for k in range(J.shape[1]):
            d = np.zeros(3)
            d[k] = 1e-6
            plus, _ = task_sigma(task, (s + d)[:2], (s + d)[2])
            minus, _ = task_sigma(task, (s - d)[:2], (s - d)[2])
            np.testing.assert_allclose((plus - minus) / 2e-6, J[:, k], atol=1e-7)


def test_obstacle_task_on_the_obstacle_is_finite_and_pushes_out():
    task = ObstacleAvoidance(center=(0.2, -0.05), gain=10.0)
    point = PointState(position=np.array([0.2, -0.05]), jacobian=np.eye(2))
    A, b, _, _ = task.rows(point)
    assert np.all(np.isfinite(A)) and np.all(np.isfinite(b))  # noqa: PT018
    np.testing.assert_allclose(task.velocity(point), [0.8, 0.0])  # along +x at lambda * d


def test_kick_velocity_formula_by_hand():
    # ball at origin, target along +x: r_g = (1, 0), r_g_perp = (0, 1)
    task = ExecuteKick(ball=(0.0, 0.0), target=(1.0, 0.0), gain_line=3.0, gain_along=30.0, alpha=0.8)
    on_line = PointState(position=np.array([-0.1, 0.0]), jacobian=np.eye(2))
    np.testing.assert_allclose(task.velocity(on_line), [30.0, 0.0], atol=1e-12)  # aligned: full speed along
    left = PointState(position=np.array([-0.1, 0.05]), jacobian=np.eye(2))
    dtheta = np.arctan2(-0.05, 0.1)  # angle from r_g to the vehicle-to-ball direction
    expected = 3.0 * 0.05 * np.sign(dtheta) * np.array([0.0, 1.0]) + 30.0 * np.exp(-(dtheta**2) / 0.8) * np.array(
        [1.0, 0.0]
    )
    np.testing.assert_allclose(task.velocity(left), expected, atol=1e-12)
    assert task.velocity(left)[1] < 0  # left of the line: pushed back toward it


@pytest.mark.parametrize(
    "task",
    [
        ObstacleAvoidance(center=(0.2, -0.05), safe_distance=0.08, gain=7.0),
        ObstacleClearance(center=(0.1, 0.3), safe_distance=0.05, gain=3.0),
        MoveToGoal(goal=(0.4, -0.03), gain=[1.0, 2.0]),
        MoveToGoal(goal=(0.4, -0.03), goal_velocity=(0.01, -0.02), gain=0.5),
    ],
    ids=lambda t: type(t).__name__,
)
def test_a_tasks_own_rows_are_the_rows_of_its_task_value(task):
    """The built-in tasks write their rows directly; they must be Eq. (5) of their evaluate()."""
    generic = SetTask.rows if task.kind == "set" else Task.rows
    for _ in range(20):
        J = RNG.standard_normal((2, 2))
        point = PointState(position=RNG.uniform(-1, 1, 2), jacobian=J, heading=0.3, heading_jacobian=np.zeros(2))
        fast, ref = task.rows(point), generic(task, point)
        for a, r in zip(fast, ref):
            np.testing.assert_allclose(a, r, atol=1e-14)


def test_the_kick_tasks_gain_scales_its_velocity():
    point = PointState(position=np.array([-0.1, 0.05]), jacobian=np.eye(2))
    one = ExecuteKick(ball=(0.0, 0.0), target=(1.0, 0.0)).velocity(point)
    half = ExecuteKick(ball=(0.0, 0.0), target=(1.0, 0.0), gain=0.5).velocity(point)
    np.testing.assert_allclose(half, 0.5 * one, atol=1e-14)
