"""IR-SIM's obstacles as hqp geometry, placed where IR-SIM places them and moved as IR-SIM moves them.

Read through IR-SIM's public objects only (an obstacle's ``shape``, ``centroid``,
``radius``, ``vertices``, ``static``, ``unobstructed``, ``velocity_xy``; the
environment's ``get_map``):

* a **circle** is its centroid — the centre IR-SIM draws and collides, which a shape's
  ``center:`` offset moves away from ``state`` — and its radius, kept apart from the
  geometry (the safe distance is from the centre, as for the paper's point obstacles);
* a **polygon**, **rectangle** or **linestring** is its edges in the world frame;
* a **grid map** (IR-SIM's ``obstacle_map``, shape ``map``) is the centres of its
  occupied cells that border a free one (an inner cell is never the nearest);
* an obstacle marked ``unobstructed`` is not in the way (IR-SIM never counts a
  collision with it) and is left out;
* an obstacle that is not ``static`` is read again every step (:meth:`Obstacles.refresh`):
  its place, and its velocity for the rows' feed-forward (:mod:`hqp.tasks.obstacle`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..geometry import Circle, Geometry, Polygon, Polyline

Array = NDArray[np.float64]

#: IR-SIM's occupancy above which a grid cell is an obstacle (its own collision threshold)
OCCUPIED = 50.0


def _xy(array: Any) -> Array:
    return np.asarray(array, dtype=np.float64).reshape(-1)[:2]


def vertices_of(obstacle: Any) -> Array:
    """An IR-SIM shape's vertices [m], ``(k, 2)``, in the world frame."""
    v = np.asarray(obstacle.vertices, dtype=np.float64)  # IR-SIM: (2, k)
    return v.T if v.shape[0] == 2 else v


@dataclass
class Seen:
    """One IR-SIM obstacle as the rows see it."""

    source: Any  #: the IR-SIM object
    name: str
    geometry: Geometry
    radius: float  #: [m] a circle's, added to the safe distance (0 for edges: σ is to the boundary)
    moves: bool  #: read again every step (not ``static``)
    speed: float = 0.0  #: [m/s] the most it moves at (its velocity range; 0 when static)
    still_for: int = 0  #: a moving obstacle's refreshes in a row at which it stood still

    def refresh(self) -> None:
        """Its place and velocity now (a moving obstacle's)."""
        o, g = self.source, self.geometry
        if isinstance(g, Circle):
            g.center = _xy(o.centroid)
        else:
            g.vertices = vertices_of(o)
        v = _xy(o.velocity_xy)
        g.moving(v)
        self.still_for = self.still_for + 1 if not (v[0] or v[1]) else 0


class Obstacles:
    """The obstacles of an IR-SIM world that are in the way, and its grid maps' occupied cells (module docstring)."""

    def __init__(self, obstacles: Sequence[Any], grid: Any = None) -> None:
        self.seen: list[Seen] = []
        self.maps = [o for o in obstacles if str(getattr(o, "shape", "")) == "map"]
        for k, o in enumerate(obstacles):
            if getattr(o, "unobstructed", False) or any(o is m for m in self.maps):
                continue
            name = str(getattr(o, "name", k))
            moves = not bool(getattr(o, "static", True))
            shape = str(getattr(o, "shape", "circle"))
            if shape == "circle":
                geometry: Geometry = Circle(_xy(o.centroid))
                radius = float(o.radius)
            else:
                geometry = (Polyline if shape == "linestring" else Polygon)(vertices_of(o))
                radius = 0.0
            self.seen.append(Seen(o, name, geometry, radius, moves, _top_speed(o) if moves else 0.0))
            if moves:
                self.seen[-1].refresh()
        #: the grid maps' occupied cells that border a free one [m], ``(k, 2)`` (none without a map)
        self.map_points = occupied_border(grid) if self.maps and grid is not None else np.zeros((0, 2))

    @property
    def static(self) -> list[Geometry]:
        """The geometries that never move (what guidance may plan around)."""
        return [_planned(s) for s in self.seen if not s.moves]

    def settled(self, steps: int) -> list[Seen]:
        """The moving obstacles that have stood still for ``steps`` refreshes or more (a dash that reached its goal)."""
        return [s for s in self.seen if s.moves and s.still_for >= steps]

    def planned(self, seen: Sequence[Seen]) -> list[Geometry]:
        """The static geometries and those of ``seen``, each with its radius (what a guidance grid is made of)."""
        return self.static + [_planned(s) for s in seen]

    @property
    def moving(self) -> list[Seen]:
        return [s for s in self.seen if s.moves]

    def refresh(self) -> None:
        """Every moving obstacle read again (its place and velocity)."""
        for s in self.seen:
            if s.moves:
                s.refresh()


def _planned(seen: Seen) -> Geometry:
    """Its shape where it is now, a circle with its radius (a moving one: a still copy)."""
    g = seen.geometry
    if isinstance(g, Circle):
        return Circle(g.center, seen.radius)
    return type(g)(g.vertices.copy())


def _top_speed(obstacle: Any) -> float:
    """The most a moving obstacle moves at [m/s]: the norm of its velocity range's larger end (x, y)."""
    low, high = (np.asarray(v, dtype=np.float64).reshape(-1)[:2] for v in obstacle.get_vel_range())
    return float(np.hypot(*np.maximum(np.abs(low), np.abs(high))))


def occupied_border(grid: Any) -> Array:
    """The centres [m] of an IR-SIM map's occupied cells that have a free 4-neighbour, ``(k, 2)``.

    ``grid`` is :meth:`irsim.env.EnvBase.get_map`'s: ``grid[i, j]`` (0-100) is the cell
    whose lower-left corner is ``world_offset + (i rx, j ry)``.
    """
    from scipy.ndimage import binary_erosion

    occupancy = np.asarray(grid.grid, dtype=np.float64) > OCCUPIED
    if not occupancy.any():
        return np.zeros((0, 2))
    inner = binary_erosion(occupancy, border_value=1)
    i, j = np.nonzero(occupancy & ~inner)
    rx, ry = grid.grid_resolution
    ox, oy = (float(c) for c in grid.world_offset)
    return np.column_stack([ox + (i + 0.5) * rx, oy + (j + 0.5) * ry])


def nearest_per_sector(points: Array, origin: Array, within: float, sectors: int = 16) -> Array:
    """Of ``points`` closer than ``within`` [m] to ``origin``, the nearest in each of ``sectors`` bearings."""
    if not points.shape[0]:
        return points
    diff = points - origin
    dist = np.hypot(diff[:, 0], diff[:, 1])
    near = dist < within
    if not near.any():
        return points[:0]
    diff, dist, q = diff[near], dist[near], points[near]
    sector = ((np.arctan2(diff[:, 1], diff[:, 0]) + np.pi) / (2 * np.pi) * sectors).astype(int) % sectors
    order = np.lexsort((dist, sector))
    first = np.ones(order.size, dtype=bool)
    first[1:] = sector[order][1:] != sector[order][:-1]
    return q[order[first]]
