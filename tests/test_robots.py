"""Robot models: exact arcs, wheel kinematics, limits, quantisation, motor lag."""

import numpy as np
import pytest
from hqp.robots.presets import SPEED_UNIT, WHEEL_RADIUS, WHEELBASE
from hypothesis import given
from hypothesis import strategies as st

from hqp import robots

finite = st.floats(-3.0, 3.0, allow_nan=False)


@given(x=finite, y=finite, theta=st.floats(-10, 10), v=finite, omega=st.floats(0.05, 5.0), dt=st.floats(0.01, 2.0))
def test_unicycle_step_is_the_closed_form_arc(x, y, theta, v, omega, dt):
    # independent closed form: rotation about the centre of curvature at distance v/omega
    radius = v / omega
    cx, cy = x - radius * np.sin(theta), y + radius * np.cos(theta)
    th = theta + omega * dt
    expected = [cx + radius * np.sin(th), cy - radius * np.cos(th), th]
    np.testing.assert_allclose(robots.Unicycle().step([x, y, theta], [v, omega], dt), expected, atol=1e-12, rtol=0)
    # and clockwise
    np.testing.assert_allclose(
        robots.Unicycle().step([x, y, theta], [v, -omega], dt),
        [
            x - (-radius) * np.sin(theta) + (-radius) * np.sin(theta - omega * dt),
            y + (-radius) * np.cos(theta) - (-radius) * np.cos(theta - omega * dt),
            theta - omega * dt,
        ],
        atol=1e-12,
        rtol=0,
    )


def test_unicycle_straight_line_and_the_limit_omega_to_zero():
    s = robots.Unicycle().step([1.0, 2.0, 0.3], [0.5, 0.0], 2.0)
    np.testing.assert_allclose(s, [1.0 + np.cos(0.3), 2.0 + np.sin(0.3), 0.3], atol=1e-15)
    for omega in (1e-6, 1e-9, 1e-14, -1e-12):
        near = robots.Unicycle().step([1.0, 2.0, 0.3], [0.5, omega], 2.0)
        assert np.all(np.isfinite(near))
        np.testing.assert_allclose(near[:2], s[:2], atol=2 * abs(omega))


def test_unicycle_saturates_each_input():
    uni = robots.Unicycle(v_max=0.05, omega_max=1.0)
    np.testing.assert_allclose(uni.saturate([0.2, -3.0]), [0.05, -1.0])
    np.testing.assert_allclose(uni.step([0, 0, 0], [0.2, 0.0], 1.0), [0.05, 0.0, 0.0], atol=1e-15)
    with pytest.raises(ValueError, match="v_max must be a positive number"):
        robots.Unicycle(v_max=-1.0)


@given(v=finite, omega=finite)
def test_wheel_kinematics_round_trip(v, omega):
    drive = robots.DifferentialDrive(wheel_radius=0.02, wheelbase=0.1)
    np.testing.assert_allclose(drive.to_unicycle(drive.to_wheels([v, omega])), [v, omega], atol=1e-12)
    wr, wl = drive.to_wheels([v, omega])
    assert wr * 0.02 == pytest.approx(v + 0.05 * omega, abs=1e-12)  # rim speeds by hand
    assert wl * 0.02 == pytest.approx(v - 0.05 * omega, abs=1e-12)


def test_differential_drive_matches_the_unicycle_it_stands_for():
    drive = robots.DifferentialDrive(wheel_radius=0.02, wheelbase=0.1)
    wheels = [3.0, 1.0]
    np.testing.assert_allclose(
        drive.step([0.1, 0.2, 0.3], wheels, 0.7),
        robots.Unicycle().step([0.1, 0.2, 0.3], drive.to_unicycle(wheels), 0.7),
        atol=1e-15,
    )


def test_wheel_limits_and_quantisation_are_honoured():
    drive = robots.DifferentialDrive(wheel_radius=0.01, wheelbase=0.05, wheel_speed_max=10.0, quantization=0.5)
    np.testing.assert_allclose(drive.applied([1.26, -0.74]), [1.5, -0.5])
    np.testing.assert_allclose(drive.applied([25.0, -31.0]), [10.0, -10.0])
    applied = drive.applied(np.random.default_rng(0).uniform(-12, 12, (100, 2)).T)
    assert np.all(np.abs(applied) <= 10.0)
    np.testing.assert_allclose(applied / 0.5, np.round(applied / 0.5), atol=1e-12)


def test_khepera_quantisation_is_the_papers():
    k = robots.khepera_ii()
    assert k.quantization * WHEEL_RADIUS == pytest.approx(SPEED_UNIT)
    assert pytest.approx(0.00833, abs=1e-5) == SPEED_UNIT  # ~0.8 cm/s
    one_unit_turn = np.degrees(k.to_unicycle([k.quantization, 0.0])[1])
    assert one_unit_turn == pytest.approx(9.0, abs=0.1)  # ~9 deg/s
    assert k.wheelbase == WHEELBASE
    assert robots.SATURATION["move_to_goal"].v_max == 0.05
    assert np.degrees(robots.SATURATION["kick_to_goal"].omega_max) == pytest.approx(100.0)


def test_motor_lag_against_a_fine_reference_integration():
    drive = robots.DifferentialDrive(wheel_radius=0.01, wheelbase=0.05, motor_time_constant=0.1, substeps=20)
    state = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    cmd = np.array([8.0, 4.0])
    out = drive.step(state, cmd, 0.5)

    # reference: explicit RK4 of the full ODE with 20000 steps
    def f(s):
        v, om = drive.to_unicycle(s[3:])
        return np.array([v * np.cos(s[2]), v * np.sin(s[2]), om, *((cmd - s[3:]) / 0.1)])

    s, h = state.copy(), 0.5 / 20000
    for _ in range(20000):
        k1 = f(s)
        k2 = f(s + h / 2 * k1)
        k3 = f(s + h / 2 * k2)
        k4 = f(s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(out[3:], s[3:], atol=1e-9)  # wheel speeds: exact exponential
    np.testing.assert_allclose(out[:3], s[:3], atol=2e-5)  # pose: mean-speed arcs per substep
    assert out[3] == pytest.approx(8.0 + (0 - 8.0) * np.exp(-5.0))
    with pytest.raises(ValueError, match="needs state"):
        drive.step([0, 0, 0], cmd, 0.1)


@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-20, 20)), min_size=1, max_size=12))
def test_a_teams_points_at_once_are_each_robots_own(states):
    """``team(states)`` (a team of one kind's) gives what ``position`` and the Jacobians give robot by robot."""
    poses = np.array(states, dtype=np.float64)
    for cp in (robots.OffsetPoint(offset=0.02), robots.HolonomicPoint(controller=robots.HeadingController(gain=10.0))):
        P, J, Jt = cp.team(poses)
        np.testing.assert_array_equal(cp.positions(poses), P)  # the points alone: team's first part, to the bit
        assert P.shape == (len(states), 2)
        assert J.shape == (len(states), 2, cp.n)
        assert Jt.shape == (len(states), cp.n)
        for i, pose in enumerate(poses):
            np.testing.assert_allclose(P[i], cp.position(pose), rtol=0, atol=1e-15)
            np.testing.assert_allclose(J[i], cp.jacobian(pose), rtol=0, atol=1e-15)
            np.testing.assert_array_equal(Jt[i], cp.heading_jacobian(pose))


KHEPERA = robots.khepera_ii()
V_MAX, OMEGA_MAX = 0.05, np.radians(130.0)


@given(v=st.floats(-0.3, 0.3), omega=st.floats(-8.0, 8.0))
def test_a_quantised_unicycle_executes_whole_wheel_units_within_its_limits(v, omega):
    from hqp.robots.models import UnicycleModel

    point = robots.HolonomicPoint(controller=robots.HeadingController())
    model = UnicycleModel(point, KHEPERA, v_max=V_MAX, omega_max=OMEGA_MAX, quantized=True)
    vw = model.executed(np.zeros(3), np.array([v, omega]))
    assert abs(vw[0]) <= V_MAX * (1 + 1e-12)
    assert abs(vw[1]) <= OMEGA_MAX * (1 + 1e-12)
    units = np.asarray(KHEPERA.to_wheels(vw)) / KHEPERA.quantization  # each wheel a whole number of speed units
    np.testing.assert_allclose(units, np.round(units), atol=1e-9)
    # the nearest units to the saturated command's wheel speeds, or a unit back toward zero (past a limit)
    saturated = [np.clip(v, -V_MAX, V_MAX), np.clip(omega, -OMEGA_MAX, OMEGA_MAX)]
    nearest = np.round(np.asarray(KHEPERA.to_wheels(saturated)) / KHEPERA.quantization)
    assert np.all(np.abs(units - nearest) <= 1 + 1e-9)
    assert np.all(np.abs(units) <= np.abs(nearest) + 1e-9)


@given(x=st.floats(-0.5, 0.5), y=st.floats(-0.5, 0.5), theta=st.floats(-10.0, 10.0), gain=st.floats(0.1, 20.0))
def test_the_heading_controller_is_its_docstrings_law(x, y, theta, gain):
    ctrl = robots.HeadingController(gain=gain, v_max=0.05, omega_max=2.0)
    v, omega = ctrl.command(theta, np.array([x, y]))
    speed = np.hypot(x, y)
    if speed < ctrl.v_dead:
        assert (v, omega) == (0.0, 0.0)
        return
    e = np.angle(np.exp(1j * (np.arctan2(y, x) - theta)))  # the heading error wrapped to (-pi, pi]
    assert v == pytest.approx(min(speed * max(np.cos(e), 0.0), 0.05), abs=1e-12)
    expected = np.clip(gain * e, -2.0, 2.0)
    if abs(abs(e) - np.pi) > 1e-9:  # at e = +-pi the wrap may land on either side
        assert omega == pytest.approx(expected, abs=1e-9)
    else:
        assert abs(omega) == pytest.approx(abs(expected), abs=1e-9)
