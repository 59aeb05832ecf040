"""hqp.Controller and solve_tasks: activations, weights, limits, saturation, against closed forms by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hqp
from hqp.tasks import (
    Activation,
    MoveToGoal,
    ObstacleAvoidance,
    ObstacleClearance,
    PointState,
    SpeedPolygon,
    WheelSpeedLimit,
)

CENTER, GOAL, SAFE, DETECT, LAMBDA = np.array([0.20, -0.05]), np.array([0.40, -0.03]), 0.08, 0.10, 10.0


def holonomic(p) -> PointState:
    """A point whose input is its velocity: J = I."""
    return PointState(position=np.asarray(p, dtype=float), jacobian=np.eye(2))


def paper_stack(**activation):
    obstacle = ObstacleAvoidance(
        center=CENTER,
        safe_distance=SAFE,
        gain=LAMBDA,
        activation=Activation(within=DETECT, approaching=True, **activation),
    )
    return [obstacle, MoveToGoal(goal=GOAL)]


def by_hand(p: np.ndarray) -> tuple[np.ndarray, bool]:
    """Case study 5.1 written out: the paper's activation and Eq. (6), ``v1 + (I - r r^T) v2``."""
    v2 = GOAL - p
    r = p - CENTER
    dist = math.hypot(*r)
    rhat = r / dist
    if dist < DETECT and rhat @ v2 < 0:
        return rhat * LAMBDA * (SAFE - dist) + v2 - rhat * (rhat @ v2), True
    return v2, False


@settings(max_examples=60, deadline=None)
@given(
    st.floats(0.0, 2 * math.pi),
    st.floats(0.03, 0.14),
)
@pytest.mark.parametrize("method", ["nsb", "strict", "hqp"])
def test_the_controller_is_case_study_5_1_written_by_hand(method, angle, radius):
    # a rank-1 level over J = I: strict and the cascade agree with Eq. (6) (theory.md)
    p = CENTER + radius * np.array([math.cos(angle), math.sin(angle)])
    expected, active = by_hand(p)
    ctrl = hqp.Controller(paper_stack(), method=method)
    sol = ctrl.solve(holonomic(p))
    np.testing.assert_allclose(sol.u, expected, atol=1e-7)
    assert ctrl.active == ([["ObstacleAvoidance"], ["MoveToGoal"]] if active else [["MoveToGoal"]])
    assert [[t.label for t in level] for level in ctrl.active_tasks] == ctrl.active


def test_hysteresis_keeps_a_task_in_until_its_release_distance():
    obstacle = ObstacleAvoidance(
        center=CENTER, safe_distance=SAFE, gain=LAMBDA, activation=Activation(within=0.10, release=0.12)
    )
    ctrl = hqp.Controller([obstacle, MoveToGoal(goal=GOAL)], method="nsb")
    distances = [0.11, 0.09, 0.11, 0.119, 0.121, 0.11, 0.09]
    expected = [False, True, True, True, False, False, True]
    seen = []
    for d in distances:
        ctrl.solve(holonomic(CENTER + np.array([0.0, d])))
        seen.append(ctrl.active[0] == ["ObstacleAvoidance"])
    assert seen == expected
    ctrl.reset()  # forgets the hysteresis: 0.11 is out again
    ctrl.solve(holonomic(CENTER + np.array([0.0, 0.11])))
    assert ctrl.active == [["MoveToGoal"]]


def test_without_any_task_in_the_controller_stands_still():
    far = holonomic(CENTER + np.array([0.5, 0.0]))
    obstacle = ObstacleAvoidance(center=CENTER, safe_distance=SAFE, activation=Activation(within=DETECT))
    for method in ("nsb", "hqp"):
        sol = hqp.Controller([obstacle], method=method).solve(far)
        assert sol.status == "no task active"
        np.testing.assert_array_equal(sol.u, [0.0, 0.0])


@pytest.mark.parametrize("method", ["nsb", "strict", "hqp"])
def test_tasks_on_one_level_are_traded_by_their_weights(method):
    # one level, two goals: min 1/2 sum_i w_i |u - v_i|^2 is the weighted mean of the v_i
    p = np.array([0.1, 0.2])
    g1, g2, w1, w2 = np.array([1.0, 0.0]), np.array([0.0, -1.0]), 1.0, 3.0
    tasks = [MoveToGoal(goal=g1, weight=w1, name="a"), MoveToGoal(goal=g2, weight=w2, name="b")]
    sol = hqp.Controller([tasks], method=method).solve(holonomic(p))
    np.testing.assert_allclose(sol.u, (w1 * (g1 - p) + w2 * (g2 - p)) / (w1 + w2), atol=1e-7)
    # per-row weights: x follows the first goal, y the second
    tasks = [MoveToGoal(goal=g1, weight=[1.0, 0.0]), MoveToGoal(goal=g2, weight=[0.0, 1.0])]
    sol = hqp.Controller([tasks], method=method).solve(holonomic(p))
    np.testing.assert_allclose(sol.u, [(g1 - p)[0], (g2 - p)[1]], atol=1e-7)


def test_a_speed_polygon_limits_the_cascade_to_its_face():
    # the goal straight along a face normal: the closest admissible velocity is the face's foot
    v_max, sides = 0.05, 16
    sol = hqp.Controller([MoveToGoal(goal=[1.0, 0.0])], method="hqp", limits=[SpeedPolygon(v_max, sides)]).solve(
        holonomic([0.0, 0.0])
    )
    np.testing.assert_allclose(sol.u, [v_max * math.cos(math.pi / sides), 0.0], atol=1e-7)


def test_wheel_speed_limits_bound_v_and_omega_together():
    # u = (v, omega); asking v = 1 m/s straight: both wheels at the limit, v = r * w_max
    r, base, w_max = 0.008, 0.053, 6.25
    limit = WheelSpeedLimit(wheel_radius=r, wheelbase=base, wheel_speed_max=w_max)
    point = holonomic([0.0, 0.0])  # the task reads u as the point's velocity; only the rows matter here
    sol = hqp.solve_tasks(point, [MoveToGoal(goal=[1.0, 0.0])], method="hqp", limits=[limit])
    np.testing.assert_allclose(sol.u, [r * w_max, 0.0], atol=1e-7)
    wheels = np.array([[1.0, base / 2], [1.0, -base / 2]]) @ sol.u / r
    assert np.all(np.abs(wheels) <= w_max + 1e-7)


def test_solve_tasks_is_one_step_of_a_controller():
    p = CENTER + np.array([-0.05, 0.03])
    one = hqp.solve_tasks(holonomic(p), paper_stack(), method="nsb")
    loop = hqp.Controller(paper_stack(), method="nsb").solve(holonomic(p))
    np.testing.assert_array_equal(one.u, loop.u)
    np.testing.assert_allclose(one.u, by_hand(p)[0], atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(0.01, 0.5))
def test_nsb_saturation_scales_u_into_the_bounds_and_says_so(gx, gy, bound):
    p = np.zeros(2)
    free = hqp.Controller([MoveToGoal(goal=[gx, gy])], method="nsb").solve(holonomic(p))
    sol = hqp.Controller([MoveToGoal(goal=[gx, gy])], method="nsb", lb=[-bound] * 2, ub=[bound] * 2).solve(holonomic(p))
    largest = float(np.max(np.abs(free.u)))
    if largest <= bound:
        np.testing.assert_array_equal(sol.u, free.u)
        assert sol.status == "optimal"
        assert sol.saturation_scale == 1.0
    else:  # the largest s with |s u| <= bound, by hand
        assert sol.saturation_scale == pytest.approx(bound / largest, rel=1e-12)
        np.testing.assert_allclose(sol.u, free.u * bound / largest, rtol=1e-12)
        assert sol.status == "optimal (saturated)"


def test_the_controllers_nsb_is_the_solvers_nsb_on_the_same_levels():
    # Controller._solve_nsb works on the rows; HierarchySolver('nsb') on checked levels
    point = holonomic(CENTER + np.array([-0.04, 0.05]))
    ctrl = hqp.Controller(paper_stack(), method="nsb")
    sol = ctrl.solve(point)
    assert len(ctrl.levels(point)) == 2  # the obstacle is in at this point
    ref = hqp.HierarchySolver("nsb").solve(ctrl.levels(point))
    np.testing.assert_array_equal(sol.u, ref.u)
    assert [level.name for level in sol.inputs] == ["ObstacleAvoidance", "MoveToGoal"]


def test_a_nan_in_a_tasks_rows_is_named():
    ctrl = hqp.Controller([MoveToGoal(goal=[np.nan, 0.0], name="goal")], method="nsb")
    with pytest.raises(hqp.InputError, match="goal"):
        ctrl.solve(holonomic([0.0, 0.0]))


def test_a_levels_alpha_survives_its_row_weights():
    level = hqp.Level(A=np.eye(2), b=[1.0, 2.0], alpha=0.25, row_weights=[1.0, 4.0])
    assert level.alpha == 0.25
    np.testing.assert_array_equal(level.row_weights, [1.0, 4.0])


def test_within_reach_the_obstacle_is_in_only_while_the_goal_leads_toward_it():
    ctrl = hqp.Controller(paper_stack(), method="nsb")
    ctrl.solve(holonomic(CENTER + np.array([-0.05, 0.0])))  # in front: the goal leads into it
    assert ctrl.active == [["ObstacleAvoidance"], ["MoveToGoal"]]
    ctrl.solve(holonomic(CENTER + np.array([0.05, 0.0])))  # behind it, 5 cm < 10 cm: the goal leads away
    assert ctrl.active == [["MoveToGoal"]]


@settings(max_examples=50, deadline=None)
@given(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_the_cheap_distance_is_the_signals(x, y):
    # the controller tests reach with signal_value() and takes the row from signal() only when in reach
    obstacle = ObstacleAvoidance(center=CENTER, safe_distance=SAFE)
    point = holonomic([x, y])
    assert obstacle.signal_value(point) == obstacle.signal(point)[0]
    assert obstacle.signal_value(point) == pytest.approx(math.hypot(x - CENTER[0], y - CENTER[1]), abs=1e-15)

    class Height(hqp.tasks.Task):  # a task with no signal_value of its own: the default reads signal()
        def evaluate(self, point):
            return hqp.tasks.TaskValue(sigma=[point.position[1]], jacobian=[[0.0, 1.0]])

    assert Height().signal_value(point) == y


def test_a_solver_assigned_to_the_controller_is_the_one_that_solves():
    # the nsb fast path (Eq. 6 straight on the rows) is the Controller's own solver's; a solver
    # put in its place (a recorder, another method) must be called, not bypassed
    point = PointState(np.zeros(2), np.eye(2))
    stack = [[MoveToGoal(goal=(1.0, 0.0), gain=1.0)]]
    ctrl = hqp.Controller(stack, method="nsb")
    assert ctrl.solve(point).method == "nsb"
    calls = []

    class Counting(hqp.HierarchySolver):
        def solve_hierarchy(self, hierarchy, *, t0=None):
            calls.append(hierarchy.names)
            return super().solve_hierarchy(hierarchy, t0=t0)

    ctrl.solver = Counting("nsb")
    assert np.allclose(ctrl.solve(point).u, [1.0, 0.0])
    assert len(calls) == 1
    ctrl.solver = hqp.HierarchySolver("hqp")
    assert ctrl.solve(point).method == "hqp"


def test_a_goal_or_a_center_moved_as_a_tuple_gives_the_rows_of_one_given_at_construction():
    """Missions and users move goals and obstacles by assignment; any two numbers must do."""
    from hqp.errors import InputError
    from hqp.tasks import ObstacleClearance

    point = holonomic((0.1, 0.02))
    goal, obstacle, clearance = MoveToGoal(goal=(0.0, 0.0), gain=2.0), ObstacleAvoidance(gain=3.0), ObstacleClearance()
    goal.goal, obstacle.center, clearance.center = (0.5, -0.1), [0.3, 0.04], (0.3, 0.04)
    np.testing.assert_allclose(goal.rows(point).b, 2.0 * (np.array([0.5, -0.1]) - point.position), atol=1e-15)
    r = point.position - np.array([0.3, 0.04])
    dist = math.hypot(*r)
    rows = obstacle.rows(point)
    np.testing.assert_allclose(rows.A[0], r / dist, atol=1e-15)
    np.testing.assert_allclose(rows.b, [3.0 * (obstacle.safe_distance - dist)], atol=1e-15)
    np.testing.assert_allclose(clearance.rows(point).h, [clearance.gain * (dist - clearance.safe_distance)])
    with pytest.raises(InputError, match="MoveToGoal: goal must be 2 numbers"):
        goal.goal = (1.0, 2.0, 3.0)
    with pytest.raises(InputError, match="'ObstacleAvoidance': center must be 2 numbers"):
        ObstacleAvoidance(center=[0.1])


def test_a_goal_changed_in_place_is_refused_not_silently_ignored():
    goal = np.array([0.4, -0.03])
    task = MoveToGoal(goal=goal)
    goal[0] = 9.0  # the caller's array: the task keeps its own copy
    np.testing.assert_allclose(task.rows(holonomic((0.0, 0.0))).b, [0.4, -0.03])
    with pytest.raises(ValueError, match="read-only"):
        task.goal[0] = 1.0  # move it by assignment (task.goal = ...), which the rows then follow


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: MoveToGoal(gain=-5.0), "task 'MoveToGoal': gain: expected a finite number > 0, found -5.0"),
        (lambda: MoveToGoal(gain=float("inf")), "gain: expected a finite number > 0, found inf"),
        (lambda: MoveToGoal(gain=[1.0, -1.0]), r"gain: expected finite numbers > 0, found \[1.0, -1.0\]"),
        (lambda: MoveToGoal(gain="fast"), "gain: expected a number > 0 or one per row, found str"),
        (lambda: MoveToGoal(weight=-1.0, name="goal"), "task 'goal': weight: expected a finite number >= 0"),
        (lambda: MoveToGoal(name=3), "name: expected text, found int"),
        (lambda: MoveToGoal(activation=0.1), "activation: expected an hqp.tasks.Activation or None"),
        (lambda: ObstacleAvoidance(safe_distance=0.0), "safe_distance: expected a finite number > 0, found 0.0"),
        (
            lambda: ObstacleAvoidance(detection_distance=0.30, activation=Activation(within=0.10)),
            r"detection_distance \(0.3\) and activation.within \(0.1\) disagree",
        ),
        (
            lambda: ObstacleAvoidance(safe_distance=0.08, detection_distance=0.05),
            r"detection_distance: expected >= safe_distance \(0.08\), found 0.05$",
        ),
        (
            lambda: ObstacleAvoidance(safe_distance=0.2),
            r"found 0.1 \(the paper's, taken when none is given\)",
        ),
        (lambda: ObstacleClearance(safe_distance=-0.1), "safe_distance: expected a finite number > 0"),
        (lambda: Activation(within=-1.0), "activation: within: expected a finite number > 0 or None, found -1.0"),
        (lambda: Activation(approaching="yes"), "activation: approaching: expected true or false"),
    ],
)
def test_the_library_refuses_what_the_schema_refuses_with_the_same_kind_of_message(make, message):
    with pytest.raises(hqp.InputError, match=message):
        make()


def test_an_avoidance_task_says_what_acts():
    assert ObstacleAvoidance().detection_distance == 0.10  # the paper's rule
    assert ObstacleAvoidance().activation == Activation(within=0.10, approaching=True)
    always = ObstacleAvoidance(activation=Activation())
    assert always.detection_distance is None  # no distance condition: the field does not pretend one
    mine = ObstacleAvoidance(activation=Activation(within=0.2, release=0.25))
    assert mine.detection_distance == 0.2
    assert ObstacleAvoidance(detection_distance=0.2).activation == Activation(within=0.2, approaching=True)


def test_a_still_robot_is_closing_on_an_obstacle_that_comes_at_it():
    """The approaching rule reads the obstacle's own motion: rate = row @ v_below + drift (-n^T v_o)."""
    import numpy as np

    from hqp.geometry import Circle
    from hqp.tasks import Avoidance, EachRobot, MoveToGoal, TeamState

    obstacle = Circle([0.6, 0.0], velocity=[-0.5, 0.0])  # comes at the robot at 0.5 m/s
    avoid = EachRobot(task=Avoidance(geometry=obstacle, safe_distance=0.3, detection_distance=0.9), robots=[0])
    still = EachRobot(task=MoveToGoal(goal=[0.0, 0.0]), robots=[0])  # the goal below holds the robot where it is
    team = TeamState.holonomic(np.array([[0.0, 0.0]]))
    ctrl = hqp.Controller([[avoid], [still]], method="nsb")
    sol = ctrl.solve(team)
    assert avoid.label in ctrl.active[0]
    # sigma' = n^T (u - v_o) = lambda (d - sigma): n = (-1, 0), sigma = 0.6 -> -u_x - 0.5 = 1 * (0.3 - 0.6)
    assert sol.u[0] == pytest.approx(-0.2)
    # the same obstacle moving away: not closing, no row
    obstacle.moving([0.5, 0.0])
    ctrl.solve(team)
    assert avoid.label not in [name for level in ctrl.active for name in level]


@pytest.mark.parametrize(
    ("bounds", "message"),
    [
        ({"lb": "fast"}, "controller: lb must be a numeric vector, got str"),
        ({"ub": [0.1, None, object()]}, "controller: ub must be a numeric vector, got list"),
        ({"lb": [0.2, 0.0], "ub": [0.1, 0.1]}, r"bounds: lb\[0\] = 0.2 is above ub\[0\] = 0.1"),
        ({"ub": [np.nan, 1.0]}, "bounds: ub contains NaN"),
    ],
)
def test_a_controller_refuses_bad_bounds_when_it_is_built_and_when_they_are_set(bounds, message):
    with pytest.raises(hqp.InputError, match=message):
        hqp.Controller([MoveToGoal(goal=GOAL)], **bounds)
    controller = hqp.Controller([MoveToGoal(goal=GOAL)])
    with pytest.raises(hqp.InputError, match=message):
        controller.set_bounds(bounds.get("lb"), bounds.get("ub"))


@given(st.floats(0.01, 1.0), st.tuples(st.floats(-1, 1), st.floats(-1, 1)))
@settings(max_examples=30, deadline=None)
def test_a_scalar_bound_is_the_same_bound_on_every_input(bound, p):
    """lb = -s, ub = s as scalars: the goal's velocity clipped componentwise, as by hand (one level, J = I)."""
    u = hqp.Controller([MoveToGoal(goal=GOAL)], method="hqp", solver="daqp", lb=-bound, ub=bound).solve(holonomic(p)).u
    expected = np.clip(GOAL - np.asarray(p), -bound, bound)  # one level, J = I: each component apart
    np.testing.assert_allclose(u, expected, atol=1e-6)
