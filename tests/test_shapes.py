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
