"""Obstacle geometry: the signed distance against shapely, its Jacobian, a robot round a square."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hqp
from hqp.geometry import Circle, PointSet, edges
from hqp.tasks import MoveToGoal, PointState, ShapeAvoidance, ShapeClearance, rectangle


def signed_distance(p, vertices, closed):
    return edges(vertices, closed).signed_distance(np.asarray(p, dtype=float))


# the independent distance: shapely, which the irsim extra brings (in dev)
shapely = pytest.importorskip("shapely", reason="needs shapely, from the irsim extra: pip install 'hqp-control[irsim]'")

L_SHAPE = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float)  # not convex
SQUARE = rectangle((0.5, 0.0), 0.2, 0.2)
points = st.tuples(st.floats(-1.0, 3.0), st.floats(-1.0, 3.0))


@settings(max_examples=200, deadline=None)
@given(p=points)
def test_the_signed_distance_is_shapelys(p):
    for vertices, closed in ((L_SHAPE, True), (L_SHAPE[::-1], True), (L_SHAPE[:3], False)):
        sigma, n = signed_distance(p, vertices, closed)
        shape = shapely.Polygon(vertices) if closed else shapely.LineString(vertices)
        boundary = shape.exterior if closed else shape
        assert abs(sigma) == pytest.approx(shapely.distance(shapely.Point(p), boundary), abs=1e-12)
        if closed and abs(sigma) > 1e-9:
            assert (sigma < 0) == shape.contains(shapely.Point(p))
        assert np.linalg.norm(n) == pytest.approx(1.0)


@settings(max_examples=200, deadline=None)
@given(p=points)
def test_the_normal_is_the_central_difference_of_the_distance(p):
    p = np.array(p)
    h = 1e-6
    sigma, n = signed_distance(p, L_SHAPE, True)
    if abs(sigma) < 1e-3:
        return  # on the boundary the signed distance is smooth, but the test's step would cross it
    fd = np.array(
        [
            (signed_distance(p + h * e, L_SHAPE, True)[0] - signed_distance(p - h * e, L_SHAPE, True)[0]) / (2 * h)
            for e in np.eye(2)
        ]
    )
    if np.linalg.norm(fd) < 1 - 1e-3:
        return  # on the medial axis (two edges equally near) the gradient jumps: no derivative to compare
    # where the nearest feature switches (an edge to a vertex) the curvature jumps by 1/|sigma|: the
    # central difference is then off by up to about h / |sigma|
    np.testing.assert_allclose(n, fd, atol=max(1e-6, 10 * h / abs(sigma)))


@pytest.mark.parametrize("method", ["hqp", "nsb"])
def test_a_point_gets_round_a_square_keeping_its_distance(method):
    goal = np.array([1.0, 0.15])  # not straight through the face: head-on, a flat face leaves no tangent to slide on
    d = 0.08
    if method == "hqp":
        top = ShapeClearance(vertices=SQUARE, safe_distance=d, gain=2.0)
    else:
        top = ShapeAvoidance(vertices=SQUARE, safe_distance=d, detection_distance=0.12, gain=5.0)
    controller = hqp.Controller([top, MoveToGoal(goal=goal, gain=1.0)], method=method, lb=[-0.1, -0.1], ub=[0.1, 0.1])
    p = np.zeros(2)
    least = np.inf
    square = shapely.Polygon(SQUARE)
    for _ in range(800):
        u = controller.solve(PointState(p, np.eye(2))).u
        p = p + 0.05 * u
        least = min(least, shapely.distance(shapely.Point(p), square))
    assert least >= d - 2e-3  # the discrete step's overshoot aside
    assert np.linalg.norm(p - goal) < 1e-3


def test_bad_vertices_are_named():
    with pytest.raises(hqp.InputError, match="vertices must be"):
        ShapeClearance(vertices=[[0, 0]], name="wall")
    with pytest.raises(hqp.InputError, match="3 vertices or more"):
        ShapeClearance(vertices=[[0, 0], [1, 0]], closed=True, name="wall")


@settings(max_examples=100, deadline=None)
@given(p=points, c=points, r=st.floats(0.0, 0.5))
def test_a_circle_and_a_point_set_are_shapelys_too(p, c, r):
    sigma, n = Circle(c, r).signed_distance(np.array(p))
    assert sigma == pytest.approx(shapely.distance(shapely.Point(p), shapely.Point(c)) - r, abs=1e-12)
    assert np.hypot(*n) == pytest.approx(1.0)
    cloud = np.array([c, (c[0] + 1.0, c[1]), (c[0], c[1] - 0.5)])
    nearest = min(shapely.distance(shapely.Point(p), shapely.Point(q)) for q in cloud)
    assert PointSet(cloud).signed_distance(np.array(p))[0] == pytest.approx(nearest, abs=1e-12)


def _min_gap_over_horizon(rel: np.ndarray, x: np.ndarray, tau: float) -> float:
    """min over t in (0, tau] of |rel t - x|: the closest the point comes to the obstacle, by brute force."""
    t = np.linspace(0.0, tau, 4001)[1:]
    return float(np.min(np.linalg.norm(rel[None, :] * t[:, None] - x[None, :], axis=1)))


@settings(max_examples=200, deadline=None)
@given(
    st.tuples(st.floats(-3, 3), st.floats(-3, 3)),
    st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)),
    st.floats(0.2, 1.0),
    st.floats(0.3, 3.0),
    st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
)
def test_every_velocity_of_the_orca_half_plane_avoids_the_obstacle_over_the_horizon(x, v_o, R, tau, probe):
    """The half-plane lies outside the velocity obstacle: any velocity in it keeps distance R for tau (brute force)."""
    from hqp.tasks.obstacle import _orca_half_plane

    x, v_o = np.array(x), np.array(v_o)
    half = _orca_half_plane(x, v_o, R, tau)
    if float(x @ x) <= R * R or not v_o.any():
        assert half is None
        return
    m, offset = half
    assert abs(np.linalg.norm(m) - 1.0) < 1e-12
    # a velocity in the half-plane: the line's point plus any step along it and any step into the permitted side
    along = np.array([m[1], -m[0]])
    p_dot = offset * m + 2.0 * probe[0] * along + abs(probe[1]) * m
    assert m @ p_dot >= offset - 1e-12
    assert _min_gap_over_horizon(p_dot - v_o, x, tau) >= R * (1 - 1e-6) - 1e-9
    # at rest the point would collide exactly when the half-plane leaves rest out
    collides_at_rest = _min_gap_over_horizon(-v_o, x, tau) < R * (1 - 1e-6)
    if collides_at_rest:
        assert offset > -1e-12


def test_a_velocity_clearance_row_asks_a_point_the_obstacle_comes_down_on_to_step_aside():
    """The crossing that collided (seed 101): an obstacle above and to the right comes down at 0.86 m/s.

    The distance row's normal points away from it, mostly down its course (the robot would have
    to outrun it); the velocity-obstacle row's points out of its column, mostly sideways.
    """
    from hqp.tasks import VelocityClearance

    obstacle = Circle([0.5, 0.67], velocity=[0.0, -0.86])
    task = VelocityClearance(geometry=obstacle, safe_distance=0.65, horizon=1.0)
    rows = task.rows(PointState(position=np.zeros(2), jacobian=np.eye(2)))
    assert rows.G.shape == (2, 2)
    distance_normal, orca_normal = -rows.G[0], -rows.G[1]
    assert abs(distance_normal[1]) > abs(distance_normal[0])  # along the course
    assert abs(orca_normal[0]) > 3 * abs(orca_normal[1])  # across it
    assert orca_normal[0] < 0  # to the side away from the obstacle
    still = VelocityClearance(geometry=Circle([0.5, 0.67]), safe_distance=0.65)
    assert still.rows(PointState(position=np.zeros(2), jacobian=np.eye(2))).G.shape == (1, 2)
    # the same disc given its radius: the same rows (the distance is to its boundary)
    wide = VelocityClearance(geometry=Circle([0.5, 0.67], 0.25, [0.0, -0.86]), safe_distance=0.4, horizon=1.0)
    wide_rows = wide.rows(PointState(position=np.zeros(2), jacobian=np.eye(2)))
    np.testing.assert_allclose(wide_rows.G, rows.G)
    np.testing.assert_allclose(wide_rows.h, rows.h)
    with pytest.raises(hqp.InputError, match="a velocity obstacle is a moving circle's"):
        VelocityClearance(geometry=hqp.geometry.Polygon([[0, 0], [1, 0], [0, 1]]), safe_distance=0.1)
