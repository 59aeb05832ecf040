"""Closed loop on the robot models: move-to-goal converges; NSB slides on the safety circle (Fig. 12)."""

import numpy as np
import pytest

import hqp
from hqp import robots
from hqp.tasks import MoveToGoal, ObstacleAvoidance, PointState

KHEPERA = robots.SATURATION["move_to_goal"]
DT = 0.05
GOAL = np.array([0.40, -0.03])
OBSTACLE = np.array([0.20, -0.05])


def advance(cp, state, u):
    """Apply the hierarchy's u through the control point to the robot for one step."""
    if isinstance(cp, robots.WheelSpeeds):
        return cp.drive.step(state, u, DT)
    uni = robots.Unicycle(v_max=KHEPERA.v_max, omega_max=KHEPERA.omega_max)
    return uni.step(state, cp.command(state, u), DT)


def run(cp, method, start, tasks, steps=600, solver=None):
    """``tasks()`` gives the stack; a Controller applies its activations every step."""
    lb, ub = cp.bounds()
    # input limits: constraints of the QP for hqp; for nsb the paper's saturation, a scaling of
    # u that keeps the direction of the point's velocity (J u is linear in u)
    options = {"solver": solver} if method in ("hqp", "weighted") else {}
    ctrl = hqp.Controller(tasks(), method=method, lb=lb, ub=ub, **options)
    state = np.array(start, dtype=float)
    points = [cp.position(state)]
    for _ in range(steps):
        u = ctrl.solve(PointState.of(cp, state)).u
        state = advance(cp, state, u)
        points.append(cp.position(state))
    return np.array(points)


def goal_only():
    return [MoveToGoal(goal=GOAL)]


CASES = [
    (
        "holonomic+heading",
        robots.HolonomicPoint(controller=robots.HeadingController(v_max=KHEPERA.v_max, omega_max=KHEPERA.omega_max)),
        "nsb",
    ),
    ("offset", robots.OffsetPoint(offset=0.02, v_max=KHEPERA.v_max, omega_max=KHEPERA.omega_max), "hqp"),
    (
        "wheels",
        robots.WheelSpeeds(
            drive=robots.DifferentialDrive(wheel_radius=0.008, wheelbase=0.053, wheel_speed_max=KHEPERA.v_max / 0.008),
            offset=0.02,
        ),
        "hqp",
    ),
]


@pytest.mark.parametrize(("label", "cp", "method"), CASES, ids=[c[0] for c in CASES])
def test_move_to_goal_converges_monotonically_below_a_millimetre(label, cp, method):
    path = run(cp, method, start=[0.0, 0.0, 2.5], tasks=goal_only, steps=800)
    err = np.linalg.norm(path - GOAL, axis=1)
    assert err[-1] < 1e-3, f"{label}: final error {err[-1]:.2e} m"
    # non-increasing up to round-off: the error never grows (it may stay while the robot turns)
    assert np.all(np.diff(err) <= 1e-9), f"{label}: error grew by {np.diff(err).max():.2e} m"


def nsb_stack():
    """The paper's stack: obstacle avoidance over move-to-goal; the obstacle task carries its activation."""
    goal = MoveToGoal(goal=GOAL, gain=1.0)
    obstacle = ObstacleAvoidance(center=OBSTACLE, safe_distance=0.08, detection_distance=0.10, gain=10.0)
    return [obstacle, goal]


def run_point_velocity(method, steps=600, offset=0.02):
    """Tasks on the offset point's velocity u = p_dot (J = I, as in the paper), then (v, w) = J_p^-1 u.

    The limits are the paper's saturation: (v, w) scaled together so both fit.
    """
    cp = robots.OffsetPoint(offset=offset)
    ctrl = hqp.Controller(nsb_stack(), method=method)
    state = np.zeros(3)
    limit = np.array([KHEPERA.v_max, KHEPERA.omega_max])
    points = [cp.position(state)]
    for _ in range(steps):
        p = cp.position(state)
        u = ctrl.solve(PointState(position=p, jacobian=np.eye(2))).u
        vw = np.linalg.solve(cp.jacobian(state), u)
        vw *= min(1.0, float(np.min(limit / np.maximum(np.abs(vw), 1e-300))))
        state = robots.Unicycle().step(state, vw, DT)
        points.append(cp.position(state))
    return np.array(points)


def assert_slides_on_the_circle(path, tol):
    dist = np.linalg.norm(path - OBSTACLE, axis=1)
    on_circle = np.abs(dist - 0.08) < tol
    assert on_circle.sum() * DT > 1.0  # a long stretch on the circle...
    angles = np.arctan2(path[on_circle, 1] - OBSTACLE[1], path[on_circle, 0] - OBSTACLE[0])
    assert np.ptp(angles) > 0.5  # ...covering half a radian of arc or more: it slides
    assert dist.min() > 0.08 - tol  # never inside the safety circle beyond tol
    assert np.linalg.norm(path[-1] - GOAL) < 1e-3


def test_nsb_keeps_the_offset_point_on_the_safety_circle_while_it_slides():
    # exact tracking of the point velocity: the distance is held to 0.5 mm (first-order
    # convergence at lambda = 10 with 50 ms steps), as in the paper's Fig. 12
    assert_slides_on_the_circle(run_point_velocity("nsb"), tol=5e-4)


def test_nsb_in_input_coordinates_stalls_where_strict_slides():
    """Eq. (6) projects in the metric of u. With u = (v, w) of an offset point, N1 v2 mapped back to
    the plane is not the tangent projection of the goal velocity, and the robot stops on the circle;
    the strict recursion solves the lower level in the plane's least squares and slides on."""
    cp = robots.OffsetPoint(offset=0.02, v_max=KHEPERA.v_max, omega_max=KHEPERA.omega_max)
    stalled = run(cp, "nsb", start=[0.0, 0.0, 0.0], tasks=nsb_stack, steps=600)
    assert np.linalg.norm(stalled[-1] - GOAL) > 0.1
    assert np.linalg.norm(stalled[-1] - stalled[-100]) < 1e-4  # at rest, on the circle
    assert abs(np.linalg.norm(stalled[-1] - OBSTACLE) - 0.08) < 1e-3
    sliding = run(cp, "strict", start=[0.0, 0.0, 0.0], tasks=nsb_stack, steps=600)
    assert_slides_on_the_circle(sliding, tol=1e-3)


def test_nsb_on_the_holonomic_point_with_a_heading_controller_stays_near_the_circle():
    cp = robots.HolonomicPoint(
        controller=robots.HeadingController(gain=5.0, v_max=KHEPERA.v_max, omega_max=KHEPERA.omega_max)
    )
    path = run(cp, "nsb", start=[0.0, 0.0, 0.0], tasks=nsb_stack, steps=600)
    dist = np.linalg.norm(path - OBSTACLE, axis=1)
    # the unicycle follows v_d only along its heading: the circle is kept to within 5 mm
    assert dist.min() > 0.08 - 5e-3
    assert np.linalg.norm(path[-1] - GOAL) < 1e-3
