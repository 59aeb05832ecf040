r"""Obstacle geometry: what is in the way, apart from what a task does about it.

A geometry answers one question, its **signed distance** at a point :math:`p` of the
plane,

.. math::

    \sigma(p) = \pm\|p - q(p)\|, \qquad \hat n(p) = \nabla\sigma = \pm\frac{p - q}{\|p - q\|},

with :math:`q(p)` its nearest point, :math:`+` outside and :math:`-` inside; :math:`\hat n`
points away from the obstacle. A moving geometry also gives its ``velocity``
:math:`v_o` [m/s], so that a task can feed :math:`\hat n^T v_o` forward (the distance
changes by :math:`\dot\sigma = \hat n^T(\dot p - v_o)`).

The obstacle tasks (:class:`hqp.tasks.Avoidance`, NSB; :class:`hqp.tasks.Clearance`,
set-based) take any geometry, so a new kind of obstacle is one class here (or in your
own code) with :meth:`Geometry.signed_distance`:

* :class:`Circle` — a disc about ``center`` (radius 0: the paper's point obstacle,
  whose safe distance is from the centre);
* :class:`Polygon` — a closed polygon, its edges; :class:`Polyline` — an open one (two
  vertices: a segment, a wall). Away from the medial axis :math:`\sigma` is
  differentiable; on it the first nearest edge is taken (a one-sided derivative);
* :class:`PointSet` — points (a LiDAR's returns): the nearest one, and
  :meth:`PointSet.signed_distances` for a row per point.

Where the direction is undefined (:math:`p` on a point obstacle, or on an edge) the
normal is a documented choice that never yields NaN: :math:`(1, 0)` at a point, the
edge's outward normal on an edge.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InputError

Array = NDArray[np.float64]

#: below this distance [m] the direction to a point counts as undefined
COINCIDENT = 1e-12


def _plane_point(value: ArrayLike, what: str) -> Array:
    """``value`` as a read-only float ``(2,)`` array, or an :class:`~hqp.InputError` naming ``what``."""
    p = np.array(value, dtype=np.float64)
    if p.shape != (2,) or not np.isfinite(p).all():
        raise InputError(f"{what}: expected 2 finite numbers [m], found {np.asarray(value).tolist()!r}")
    p.setflags(write=False)
    return p


class Geometry(ABC):
    """An obstacle's shape (module docstring). Subclasses give :meth:`signed_distance`."""

    #: [m/s] how the obstacle moves (``None``: it does not); a task feeds ``n̂ᵀ v`` forward
    velocity: Array | None = None

    @abstractmethod
    def signed_distance(self, p: Array) -> tuple[float, Sequence[float]]:
        """``(σ, n̂)`` at ``p`` [m], ``(2,)``: the signed distance [m] and the unit normal away from the obstacle."""

    def distance(self, p: Array) -> float:
        """σ alone (a geometry may make it cheaper: most steps only ask how far)."""
        return self.signed_distance(p)[0]

    def distances(self, points: ArrayLike) -> Array:
        """σ at each of ``points`` ``(..., 2)`` [m]."""
        p = np.asarray(points, dtype=np.float64)
        flat = [self.distance(q) for q in p.reshape(-1, 2)]
        return np.array(flat, dtype=np.float64).reshape(p.shape[:-1])

    def moving(self, velocity: ArrayLike | None) -> None:
        """Set the obstacle's velocity [m/s] (``None``: static)."""
        self.velocity = None if velocity is None else _plane_point(velocity, f"{type(self).__name__}: velocity")


class Circle(Geometry):
    """A disc of ``radius`` [m] about ``center`` [m]; ``center`` may be moved (a ball, a moving obstacle)."""

    def __init__(self, center: ArrayLike, radius: float = 0.0, velocity: ArrayLike | None = None) -> None:
        if isinstance(radius, bool) or not (isinstance(radius, (int, float)) and math.isfinite(radius) and radius >= 0):
            raise InputError(f"Circle: radius: expected a finite number >= 0 [m], found {radius!r}")
        self.radius = float(radius)
        self.center = center
        self.moving(velocity)

    @property
    def center(self) -> Array:
        """The centre (read-only: move the circle by assigning a new centre)."""
        return self._center

    @center.setter
    def center(self, value: ArrayLike) -> None:
        self._center = _plane_point(value, "Circle: center")
        self._cx, self._cy = self._center.tolist()  # the distance's arithmetic in Python floats (cheaper here)

    def signed_distance(self, p: Array) -> tuple[float, tuple[float, float]]:
        dx, dy = self._offset(p)
        dist = math.hypot(dx, dy)
        if dist < COINCIDENT:
            return dist - self.radius, (1.0, 0.0)
        return dist - self.radius, (dx / dist, dy / dist)

    def distance(self, p: Array) -> float:
        dx, dy = self._offset(p)
        return math.hypot(dx, dy) - self.radius

    def distances(self, points: ArrayLike) -> Array:
        return np.linalg.norm(np.asarray(points, dtype=np.float64) - self._center, axis=-1) - self.radius

    def _offset(self, p: Array) -> tuple[float, float]:
        px, py = p.tolist() if type(p) is np.ndarray else (float(p[0]), float(p[1]))
        return px - self._cx, py - self._cy

    def __repr__(self) -> str:
        return f"Circle(center={self._center.tolist()}, radius={self.radius})"


class _Edges(Geometry):
    """A chain of edges through ``vertices`` ``(k, 2)`` [m]; :class:`Polygon` closes it."""

    closed: bool = True

    def __init__(self, vertices: ArrayLike, velocity: ArrayLike | None = None) -> None:
        self.vertices = vertices
        self.moving(velocity)

    @property
    def vertices(self) -> Array:
        """The vertices [m] (read-only: move the shape by assigning new ones, as IR-SIM's moving polygons)."""
        return self._vertices

    @vertices.setter
    def vertices(self, vertices: ArrayLike) -> None:
        v = np.array(vertices, dtype=np.float64)
        least = 3 if self.closed else 2
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < least or not np.isfinite(v).all():
            raise InputError(
                f"{type(self).__name__}: vertices: expected ({least} or more, 2) finite numbers [m], "
                f"found shape {v.shape}"
            )
        v.setflags(write=False)
        self._vertices = v
        self._a = v if self.closed else v[:-1]
        self._e = (np.roll(v, -1, axis=0) if self.closed else v[1:]) - self._a
        self._length2 = np.einsum("ij,ij->i", self._e, self._e)
        self._right_outward = not self.closed or _area(v) > 0  # counter-clockwise: outside is right of an edge

    def signed_distance(self, p: Array) -> tuple[float, Array]:
        p = np.asarray(p, dtype=np.float64)
        a, e, length2 = self._a, self._e, self._length2
        t = np.clip(np.einsum("ij,ij->i", p - a, e) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
        q = a + t[:, None] * e
        d = np.linalg.norm(p - q, axis=1)
        k = int(np.argmin(d))
        dist = float(d[k])
        if dist > COINCIDENT:
            n = (p - q[k]) / dist
        else:  # on the boundary: the edge's outward normal (right of the edge, left for a clockwise polygon)
            ex, ey = e[k] / max(np.sqrt(length2[k]), 1e-300)
            n = np.array([ey, -ex]) if self._right_outward else np.array([-ey, ex])
        return (-dist, -n) if self.closed and _inside(p, self.vertices) else (dist, n)

    def distances(self, points: ArrayLike) -> Array:
        """σ at each of ``points`` ``(..., 2)`` [m], every edge at once (a grid of cells in one pass)."""
        p = np.asarray(points, dtype=np.float64)
        flat = p.reshape(-1, 2)
        best = np.full(flat.shape[0], np.inf)
        for a, e, length2 in zip(self._a, self._e, self._length2):
            t = np.clip(((flat - a) @ e) / (length2 if length2 > 0 else 1.0), 0.0, 1.0)
            best = np.minimum(best, np.hypot(*(flat - a - t[:, None] * e).T))
        if self.closed:
            best = np.where(_inside_many(flat, self.vertices), -best, best)
        return best.reshape(p.shape[:-1])

    def __repr__(self) -> str:
        return f"{type(self).__name__}(vertices={self.vertices.tolist()})"


class Polygon(_Edges):
    """A closed polygon (3 vertices or more, either orientation): σ < 0 inside."""

    closed = True


class Polyline(_Edges):
    """An open chain of edges (2 vertices: a segment, a wall): σ ≥ 0 everywhere."""

    closed = False


def edges(vertices: ArrayLike, closed: bool | None = None) -> Polygon | Polyline:
    """A :class:`Polygon` (``closed``; the default for 3 vertices or more) or a :class:`Polyline`."""
    count = len(vertices)  # type: ignore[arg-type]
    return Polygon(vertices) if (count >= 3 if closed is None else closed) else Polyline(vertices)


class PointSet(Geometry):
    """Points ``(k, 2)`` [m] (a scan's returns): σ to the nearest; :meth:`signed_distances` to each."""

    def __init__(self, points: ArrayLike = ()) -> None:
        self.points = points

    @property
    def points(self) -> Array:
        return self._points

    @points.setter
    def points(self, value: ArrayLike) -> None:
        q = np.asarray(value, dtype=np.float64).reshape(-1, 2)
        if not np.isfinite(q).all():
            raise InputError("PointSet: points: expected finite numbers [m]")
        self._points = q

    def signed_distances(self, p: Array) -> tuple[Array, Array]:
        """σ to every point ``(k,)`` and the unit normals ``(k, 2)`` (a coincident point: ``(1, 0)``)."""
        diff = np.asarray(p, dtype=np.float64) - self._points
        dist = np.hypot(diff[:, 0], diff[:, 1])
        unit = diff / np.maximum(dist, COINCIDENT)[:, None]
        unit[dist < COINCIDENT] = (1.0, 0.0)
        return dist, unit

    def signed_distance(self, p: Array) -> tuple[float, Array]:
        if not self._points.shape[0]:
            return math.inf, np.array([1.0, 0.0])
        dist, unit = self.signed_distances(p)
        k = int(np.argmin(dist))
        return float(dist[k]), unit[k]

    def nearest_per_cluster(self, origin: ArrayLike, gap: float = 0.1) -> PointSet:
        """Of scan-ordered points, the nearest to ``origin`` in each run of neighbours closer than ``gap`` [m]."""
        q = self._points
        if not q.shape[0]:
            return PointSet(q)
        breaks = np.flatnonzero(np.hypot(*np.diff(q, axis=0).T) > gap) + 1
        dist = np.hypot(*(q - np.asarray(origin, dtype=np.float64)).T)
        return PointSet([q[part[np.argmin(dist[part])]] for part in np.split(np.arange(len(q)), breaks)])


def _inside(p: Array, v: Array) -> bool:
    """Ray casting: whether ``p`` is inside the closed polygon ``v``."""
    x, y = p
    inside = False
    for (x1, y1), (x2, y2) in zip(v, np.roll(v, -1, axis=0)):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def _inside_many(points: Array, v: Array) -> Array:
    """Ray casting for each of ``points`` ``(k, 2)``: inside the closed polygon ``v``."""
    x, y = points[:, 0], points[:, 1]
    inside = np.zeros(points.shape[0], dtype=bool)
    for (x1, y1), (x2, y2) in zip(v, np.roll(v, -1, axis=0)):
        if y1 == y2:
            continue  # a horizontal edge: a ray along it crosses nothing (as in _inside)
        crosses = ((y1 > y) != (y2 > y)) & (x < x1 + (y - y1) * (x2 - x1) / (y2 - y1))
        inside ^= crosses
    return inside


def _area(v: Array) -> float:
    """Signed area (positive counter-clockwise) [m²]."""
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def rectangle(center: ArrayLike, width: float, height: float, angle: float = 0.0) -> Array:
    """The four vertices [m] of a ``width`` x ``height`` [m] rectangle about ``center``, turned by ``angle`` [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    corners = 0.5 * np.array([[-width, -height], [width, -height], [width, height], [-width, height]])
    return corners @ np.array([[c, s], [-s, c]]) + np.asarray(center, dtype=np.float64)
