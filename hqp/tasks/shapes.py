r"""Obstacles that are not points: a polygon, a rectangle, a segment or a polyline.

The task variable is the signed distance from the control point to the shape,

.. math::

    \sigma = \pm\|p - q(p)\|, \qquad J_\sigma = \hat n^T, \quad \hat n = \pm\frac{p - q}{\|p - q\|},

with :math:`q(p)` the nearest point of the shape's boundary, :math:`+` outside and
:math:`-` inside a closed polygon; :math:`\hat n` always points away from the shape.
Away from the shape's medial axis (the points equally near two edges) :math:`\sigma`
is differentiable and its gradient is :math:`\hat n` — whether :math:`q` lies on an
edge or at a vertex, the distance grows fastest straight away from :math:`q`. On the
medial axis the gradient jumps; the task takes the first nearest edge (a one-sided
derivative), as the circle takes :math:`(1, 0)` at its centre.

* :class:`ShapeClearance` — set-based, :math:`\sigma \ge d`: the row
  :math:`-\hat n^T J_p u \le \lambda(\sigma - d)`, as :class:`~hqp.tasks.ObstacleClearance`;
* :class:`ShapeAvoidance` — NSB, :math:`\hat n^T J_p u = \lambda(d - \sigma)`, active
  closer than ``detection_distance`` while the level below drives toward it (the
  paper's rule), as :class:`~hqp.tasks.ObstacleAvoidance`.

``vertices`` are ``(k, 2)`` [m]; ``closed=True`` (a polygon, the default for three or
more vertices) joins the last to the first, ``closed=False`` is a polyline (two
vertices: a segment, a wall). :func:`rectangle` makes a rectangle's vertices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from .base import _NO_RHS, PointState, Rows, SetTask, Task, TaskValue, _no_rows, _per_row
from .obstacle import detection

Array = NDArray[np.float64]


def rectangle(center: ArrayLike, width: float, height: float, angle: float = 0.0) -> Array:
    """The four vertices [m] of a ``width`` x ``height`` [m] rectangle about ``center``, turned by ``angle`` [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    corners = 0.5 * np.array([[-width, -height], [width, -height], [width, height], [-width, height]])
    return corners @ np.array([[c, s], [-s, c]]) + np.asarray(center, dtype=np.float64)


def _checked(vertices: ArrayLike, closed: bool | None, label: str) -> tuple[Array, bool]:
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 2 or not np.isfinite(v).all():
        raise InputError(f"task {label!r}: vertices must be (k, 2) finite numbers with k >= 2, got shape {v.shape}")
    closed = v.shape[0] >= 3 if closed is None else closed
    if closed and v.shape[0] < 3:
        raise InputError(f"task {label!r}: a closed polygon needs 3 vertices or more, got {v.shape[0]}")
    return v, closed


def signed_distance(p: ArrayLike, vertices: Array, closed: bool) -> tuple[float, Array]:
    r"""``(σ, n̂)`` of the module docstring at ``p`` [m]: the signed distance and the unit normal away from the shape."""
    p = np.asarray(p, dtype=np.float64)
    a = vertices
    b = np.roll(vertices, -1, axis=0) if closed else vertices[1:]
    a = a if closed else vertices[:-1]
    e = b - a
    length2 = np.einsum("ij,ij->i", e, e)
    t = np.clip(np.einsum("ij,ij->i", p - a, e) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    q = a + t[:, None] * e
    d = np.linalg.norm(p - q, axis=1)
    k = int(np.argmin(d))
    dist = float(d[k])
    inside = closed and _inside(p, vertices)
    if dist > 1e-12:
        n = (p - q[k]) / dist
    else:  # on the boundary: the edge's outward normal (left of the edge for a clockwise polygon)
        ex, ey = e[k] / max(np.sqrt(length2[k]), 1e-300)
        n = np.array([ey, -ex]) if not closed or _area(vertices) > 0 else np.array([-ey, ex])
    return (-dist, -n) if inside else (dist, n)


def _inside(p: Array, v: Array) -> bool:
    """Ray casting: whether ``p`` is inside the closed polygon ``v``."""
    x, y = p
    inside = False
    for (x1, y1), (x2, y2) in zip(v, np.roll(v, -1, axis=0)):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def _area(v: Array) -> float:
    """Signed area (positive counter-clockwise)."""
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


class _Shape:
    """What both shape tasks share: the vertices, checked once, and σ, n̂ at a point."""

    def _init_shape(self) -> None:
        self.vertices, self.closed = _checked(self.vertices, self.closed, self.label)  # type: ignore[attr-defined]

    def signal(self, point: PointState) -> tuple[float, Array]:
        sigma, n = signed_distance(point.position, self.vertices, self.closed)  # type: ignore[attr-defined]
        return sigma, n @ point.jacobian

    def signal_value(self, point: PointState) -> float:
        return signed_distance(point.position, self.vertices, self.closed)[0]  # type: ignore[attr-defined]

    def evaluate(self, point: PointState) -> TaskValue:
        sigma, n = signed_distance(point.position, self.vertices, self.closed)  # type: ignore[attr-defined]
        return TaskValue(sigma=[sigma], jacobian=n[None, :], sigma_d=[self.safe_distance])  # type: ignore[attr-defined]


@dataclass
class ShapeAvoidance(_Shape, Task):
    """Keep ``safe_distance`` [m] from a polygon or polyline; NSB, with the paper's activation by default."""

    vertices: ArrayLike = ((0.0, 0.0), (1.0, 0.0))
    closed: bool | None = None
    safe_distance: float = 0.08
    detection_distance: float | None = None

    positive_fields = ("safe_distance",)

    def __post_init__(self) -> None:
        super().__post_init__()
        self._init_shape()
        self.detection_distance, self.activation = detection(self, self.detection_distance, self.activation)

    def rows(self, point: PointState) -> Rows:
        r"""One row: :math:`\hat n^T J_p u = \lambda(d - \sigma)`."""
        sigma, row = self.signal(point)
        return self.rows_given(point, sigma, row)

    def rows_given(self, point: PointState, sigma: float, row: Array) -> Rows:
        gain = float(_per_row(self.gain, 1, "gain", self.label)[0])
        return Rows(row.reshape(1, -1), np.array([gain * (self.safe_distance - sigma)]), _no_rows(point.n), _NO_RHS)


@dataclass
class ShapeClearance(_Shape, SetTask):
    r"""A polygon or polyline as a set-based task, :math:`\sigma \ge d` [m]: the row binds near the shape only."""

    vertices: ArrayLike = ((0.0, 0.0), (1.0, 0.0))
    closed: bool | None = None
    safe_distance: float = 0.08

    positive_fields = ("safe_distance",)

    def __post_init__(self) -> None:
        super().__post_init__()
        self._init_shape()

    @property
    def lower(self) -> float:
        return self.safe_distance

    @property
    def upper(self) -> None:
        return None

    def rows(self, point: PointState) -> Rows:
        sigma, row = self.signal(point)
        gain = float(_per_row(self.gain, 1, "gain", self.label)[0])
        return Rows(_no_rows(point.n), _NO_RHS, -row.reshape(1, -1), np.array([gain * (sigma - self.safe_distance)]))
