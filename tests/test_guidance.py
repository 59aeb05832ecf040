"""The navigation grid: blocked where the closed form says, the grid's shortest paths, no local minima."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hqp.errors import InputError
from hqp.geometry import Circle, Polygon, Polyline, rectangle
from hqp.guidance import NavigationGrid


def octile(a, b, cell):
    """The shortest 8-connected path between two cells of an empty grid, in m (closed form)."""
    dx, dy = abs(a[0] - b[0]), abs(a[1] - b[1])
    return cell * (max(dx, dy) + (math.sqrt(2) - 1) * min(dx, dy))


def test_in_the_open_the_path_length_is_the_octile_distance():
    grid = NavigationGrid([0, 0], [4, 3], 0.1)
    field = grid.field([0.05, 0.05])  # the centre of cell (0, 0)
    for i, j in [(0, 0), (39, 29), (10, 3), (3, 25), (17, 17)]:
        p = grid.origin + (np.array([i, j]) + 0.5) * 0.1
        assert field.to_goal(p) == pytest.approx(octile((i, j), (0, 0), 0.1), rel=1e-12)


def test_a_cell_is_blocked_exactly_where_an_obstacle_comes_within_the_inflation():
    circle, square = Circle([1.0, 1.0], 0.3), Polygon(rectangle([2.5, 1.0], 0.6, 0.6))
    grid = NavigationGrid([0, 0], [4, 2], 0.05, [circle, square], inflation=0.2)
    c = grid.centers
    near_circle = np.hypot(c[:, 0] - 1.0, c[:, 1] - 1.0) - 0.3 < 0.2
    # the square's distance in closed form: outside an axis-aligned box, the norm of the clipped offset
    dx = np.maximum(np.abs(c[:, 0] - 2.5) - 0.3, 0.0)
    dy = np.maximum(np.abs(c[:, 1] - 1.0) - 0.3, 0.0)
    near_square = np.hypot(dx, dy) < 0.2
    assert np.array_equal(grid.blocked, near_circle | near_square)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_following_the_field_reaches_the_goal_from_every_cell_that_can(seed):
    """No local minima: from every cell with a finite cost the next cells' costs fall, strictly, to the goal."""
    rng = np.random.default_rng(seed)
    obstacles = [Circle(rng.uniform(0, 5, 2), rng.uniform(0.1, 0.6)) for _ in range(8)]
    obstacles.append(Polyline(rng.uniform(0, 5, (3, 2))))
    grid = NavigationGrid([0, 0], [5, 5], 0.1, obstacles, inflation=0.15)
    goal = rng.uniform(0, 5, 2)
    field = grid.field(goal)
    goal_cell = grid.cell_of(goal)
    for cell in rng.choice(grid.centers.shape[0], 60, replace=False):
        cost, steps = field.cost[cell], 0
        assert math.isfinite(cost)  # blocked cells stay in the graph: every cell has a way out
        while cell != goal_cell:
            nxt = int(field.next_cell[cell])
            assert field.cost[nxt] < field.cost[cell]
            cell, steps = nxt, steps + 1
            assert steps <= grid.centers.shape[0]


def test_out_of_a_pocket_the_lookahead_leads_round_its_walls_not_into_them():
    """A U open away from the goal: straight at the goal stalls in it; the field's path leaves by the opening."""
    u_shape = [Polyline([[2.0, 1.0], [3.0, 1.0], [3.0, 3.0], [2.0, 3.0]])]
    grid = NavigationGrid([0, 0], [6, 4], 0.05, u_shape, inflation=0.2)
    field = grid.field([5.0, 2.0])
    p = np.array([2.6, 2.0])  # inside the U, the goal straight ahead behind its wall
    walked, path = 0.0, [p]
    for _ in range(400):
        ahead = field.lookahead(p, 0.3)
        step = ahead - p
        p = p + step / max(np.hypot(*step), 1e-12) * min(0.05, np.hypot(*step))
        path.append(p)
        walked += 0.05
        if np.hypot(*(p - [5.0, 2.0])) < 0.05:
            break
    path = np.array(path)
    assert np.hypot(*(path[-1] - [5.0, 2.0])) < 0.05
    assert path[:, 0].min() < 2.0 - 0.15  # it left by the opening, on the far side from the goal
    clearance = u_shape[0].distances(path)
    assert clearance.min() > 0.15  # and kept off the walls


def test_the_lookahead_is_the_goal_once_the_goal_is_nearer():
    field = NavigationGrid([0, 0], [2, 2], 0.1).field([1.0, 1.0])
    assert np.array_equal(field.lookahead([0.8, 1.0], 0.5), [1.0, 1.0])


def test_a_grid_map_s_points_block_like_the_geometry_they_sample():
    points = np.column_stack([np.full(21, 1.0), np.linspace(0.0, 2.0, 21)])  # a wall at x = 1 as points
    by_points = NavigationGrid([0, 0], [2, 2], 0.1, occupied=points, inflation=0.12)
    by_line = NavigationGrid([0, 0], [2, 2], 0.1, [Polyline([[1.0, 0.0], [1.0, 2.0]])], inflation=0.12)
    assert np.array_equal(by_points.blocked, by_line.blocked)


def test_bad_grids_are_refused_with_the_reason():
    with pytest.raises(InputError, match="resolution"):
        NavigationGrid([0, 0], [1, 1], 0.0)
    with pytest.raises(InputError, match="coarser"):
        NavigationGrid([0, 0], [1000, 1000], 0.01)


@given(seed=st.integers(0, 2**31 - 1))
def test_edges_distances_at_once_are_the_pointwise_signed_distances(seed):
    rng = np.random.default_rng(seed)
    shape = Polygon(rectangle(rng.uniform(-1, 1, 2), rng.uniform(0.2, 2), rng.uniform(0.2, 2), rng.uniform(0, 3)))
    line = Polyline(rng.uniform(-2, 2, (4, 2)))
    points = rng.uniform(-3, 3, (50, 2))
    for g in (shape, line):
        assert np.allclose(g.distances(points), [g.signed_distance(p)[0] for p in points], atol=1e-12)
