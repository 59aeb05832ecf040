r"""Guidance without local minima: a navigation function on an occupancy grid, followed through a lookahead point.

A reactive hierarchy keeps a robot safe, but its goal task only pulls straight at the
goal: in a concave pocket, or behind a wall of obstacles, the pull and the obstacle rows
cancel and the robot stalls. :class:`NavigationGrid` removes those minima from what the
robot knows of the map. The plane is cut into square cells of ``resolution`` [m]; a cell
is **blocked** where an obstacle comes closer than the robot's ``inflation`` [m]
(σ < inflation, :mod:`hqp.geometry`). From a goal, Dijkstra's algorithm on the
8-connected grid (scipy's :func:`scipy.sparse.csgraph.dijkstra`) gives every cell its
path length to the goal,

.. math::

    \phi(c) = \min_{\text{paths } c \to g} \sum_{\text{steps}} w(c_k, c_{k+1})\,\|c_{k+1} - c_k\|,

a navigation function on the grid: every cell that reaches the goal has a neighbour of
smaller :math:`\phi` (its predecessor on the shortest path), so following the
predecessors never stops short of the goal. The step weight :math:`w` is 1 in the open,
grows to ``near_cost`` over a band of ``band`` [m] outside a blocked cell (paths keep
off the walls rather than graze the inflated boundary) and is ``blocked_cost`` into a
blocked cell: blocked cells stay in the graph, so a robot that starts (or is pushed)
inside the inflation still has a way out, the shortest one.

:meth:`Field.lookahead` is the point the goal task steers to: down the predecessors from
the robot's cell until ``distance`` [m] of path, or the goal itself when it is nearer.

Why a grid and Dijkstra: the inputs (circles, polygons, lines, a grid map) all rasterise
the same way, scipy is already a dependency, and a 200 x 200 grid of a 20 m world
solves in milliseconds, once per goal. The fast-marching distance (``scikit-fmm``) is
smoother but is a source build on this platform; a visibility graph needs polygons, not
grid maps.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from .errors import InputError
from .geometry import Geometry

Array = NDArray[np.float64]

#: the 8 neighbours of a cell, (di, dj)
_STEPS = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)]
#: the most cells a grid may have (a 1000 x 1000 grid solves in about a second)
MAX_CELLS = 1_000_000
#: the most navigation functions kept (each is two arrays of the grid's size)
MAX_FIELDS = 64


@dataclass(frozen=True)
class Field:
    """The navigation function of one goal (:meth:`NavigationGrid.field`)."""

    grid: NavigationGrid
    goal: Array  #: [m]
    cost: Array  #: φ per cell, flat (inf: no path)
    next_cell: Array  #: per cell, the next cell toward the goal (-9999: none)

    def to_goal(self, p: ArrayLike) -> float:
        """φ at ``p`` [m]: the path length to the goal from the cell of ``p`` (weighted, in m)."""
        return float(self.cost[self.grid.cell_of(p)])

    def lookahead(self, p: ArrayLike, distance: float) -> Array:
        """The point ``distance`` [m] down the shortest path from ``p`` [m]; the goal when it is nearer."""
        p = np.asarray(p, dtype=np.float64)
        cell = self.grid.cell_of(p)
        goal_cell = self.grid.cell_of(self.goal)
        if cell == goal_cell or not math.isfinite(float(self.cost[cell])):
            return self.goal.copy()
        here = self.grid.center(cell)
        walked = 0.0
        while cell != goal_cell and walked < distance:
            nxt = int(self.next_cell[cell])
            if nxt < 0:
                break
            there = self.grid.center(nxt)
            walked += math.hypot(*(there - here))
            cell, here = nxt, there
        if cell == goal_cell or float(np.hypot(*(self.goal - p))) <= distance:
            return self.goal.copy()
        return here


class NavigationGrid:
    """Blocked cells of a rectangle of the plane, and the navigation function to any goal (module docstring).

    Args:
        origin: the lower-left corner [m]; size: ``(width, height)`` [m].
        resolution: the cell's side [m].
        obstacles: the static obstacles' geometries.
        inflation: a cell is blocked where an obstacle's σ is below this [m] (the robot's radius and margin).
        occupied: further occupied points [m], ``(k, 2)`` (a grid map's cells), each inflated the same way.
        band: [m] outside the blocked cells over which a step's weight falls from ``near_cost`` to 1.
        near_cost, blocked_cost: the step weights next to and into a blocked cell.

    """

    def __init__(
        self,
        origin: ArrayLike,
        size: ArrayLike,
        resolution: float,
        obstacles: Sequence[Geometry] = (),
        *,
        inflation: float = 0.0,
        occupied: ArrayLike | None = None,
        band: float | None = None,
        near_cost: float = 3.0,
        blocked_cost: float = 1000.0,
    ) -> None:
        self.origin = np.asarray(origin, dtype=np.float64).reshape(2)
        width, height = (float(s) for s in np.asarray(size, dtype=np.float64).reshape(2))
        if not (resolution > 0 and width > 0 and height > 0 and math.isfinite(width * height)):
            raise InputError(
                f"NavigationGrid: needs resolution, width, height > 0; got {resolution}, {width}, {height}"
            )
        self.resolution = float(resolution)
        self.shape = (max(1, math.ceil(width / resolution)), max(1, math.ceil(height / resolution)))
        if self.shape[0] * self.shape[1] > MAX_CELLS:
            raise InputError(
                f"NavigationGrid: {self.shape[0]} x {self.shape[1]} cells of {resolution} m is over {MAX_CELLS}; "
                "take a coarser resolution"
            )
        ii, jj = np.meshgrid(np.arange(self.shape[0]), np.arange(self.shape[1]), indexing="ij")
        self.centers = self.origin + (np.stack([ii, jj], axis=-1).reshape(-1, 2) + 0.5) * self.resolution
        clearance = np.full(self.centers.shape[0], np.inf)
        for geometry in obstacles:
            clearance = np.minimum(clearance, geometry.distances(self.centers))
        if occupied is not None:
            clearance = np.minimum(clearance, _distance_to_points(self.centers, occupied))
        self.clearance = clearance  #: per cell, the distance to the nearest obstacle [m]
        self.blocked = clearance < inflation  #: per cell
        band = 2.0 * self.resolution if band is None else float(band)
        near = np.clip(1.0 - (clearance - inflation) / max(band, 1e-12), 0.0, 1.0)
        self.weight = np.where(self.blocked, blocked_cost, 1.0 + (near_cost - 1.0) * near)
        self._graph = self._build_graph()
        self._fields: dict[int, Field] = {}

    def cell_of(self, p: ArrayLike) -> int:
        """The flat index of the cell holding ``p`` [m] (a point outside: the nearest edge cell)."""
        q = (np.asarray(p, dtype=np.float64).reshape(2) - self.origin) / self.resolution
        i = min(max(math.floor(q[0]), 0), self.shape[0] - 1)
        j = min(max(math.floor(q[1]), 0), self.shape[1] - 1)
        return i * self.shape[1] + j

    def center(self, cell: int) -> Array:
        """The centre [m] of the flat cell ``cell``."""
        return self.centers[cell].copy()

    def field(self, goal: ArrayLike) -> Field:
        """The navigation function to ``goal`` [m] (kept per goal cell: a goal met again costs nothing)."""
        goal = np.asarray(goal, dtype=np.float64).reshape(2)
        cell = self.cell_of(goal)
        if cell not in self._fields:
            # from the goal over the reversed graph: the predecessor of a cell is its next step toward the goal
            cost, previous = dijkstra(self._graph.T, directed=True, indices=cell, return_predecessors=True)
            if len(self._fields) >= MAX_FIELDS:  # goals met long ago (a goal list): the oldest goes
                self._fields.pop(next(iter(self._fields)))
            self._fields[cell] = Field(self, goal, cost, previous)
        field = self._fields[cell]
        return field if np.array_equal(field.goal, goal) else Field(self, goal, field.cost, field.next_cell)

    def _build_graph(self):
        """The 8-connected grid, a step's weight the mean of its two cells' times its length."""
        nx, ny = self.shape
        index = np.arange(nx * ny).reshape(nx, ny)
        rows, cols, weights = [], [], []
        for di, dj in _STEPS:
            a = index[max(0, -di) : nx - max(0, di), max(0, -dj) : ny - max(0, dj)].ravel()
            b = index[max(0, di) : nx + min(0, di) or None, max(0, dj) : ny + min(0, dj) or None].ravel()
            length = self.resolution * math.hypot(di, dj)
            rows.append(a)
            cols.append(b)
            weights.append(0.5 * (self.weight[a] + self.weight[b]) * length)
        r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
        return coo_matrix((w, (r, c)), shape=(nx * ny, nx * ny)).tocsr()


def _distance_to_points(centers: Array, points: ArrayLike) -> Array:
    """Each cell centre's distance [m] to the nearest of ``points`` (scipy's k-d tree)."""
    from scipy.spatial import cKDTree

    q = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if not q.shape[0]:
        return np.full(centers.shape[0], np.inf)
    return cKDTree(q).query(centers)[0]
