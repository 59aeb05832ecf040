r"""Obstacle tasks over any geometry (:mod:`hqp.geometry`): the paper's avoidance, and clearance as a set.

With :math:`\sigma` the obstacle's signed distance at the controlled point and
:math:`\hat n` its normal (:meth:`hqp.geometry.Geometry.signed_distance`),
:math:`J_\sigma = \hat n^T`, and an obstacle moving at :math:`v_o` changes
:math:`\sigma` by :math:`\dot\sigma = \hat n^T(J_p u - v_o)`:

* :class:`Avoidance` (NSB, paper Sect. 5.1 a) — the equality row
  :math:`\hat n^T J_p u = \lambda(d - \sigma) + \hat n^T v_o`, in its stack only closer
  than ``detection_distance`` while the level below drives toward the obstacle. Its null
  space, :math:`I - \hat n\hat n^T`, is the tangent: a lower-priority velocity projected
  on it slides the robot around the obstacle;
* :class:`Clearance` (set-based, :math:`\sigma \ge d`) — the inequality row
  :math:`-\hat n^T J_p u \le \lambda(\sigma - d) - \hat n^T v_o`, slack away from the
  obstacle and binding near it.

:class:`ObstacleAvoidance` and :class:`ObstacleClearance` are the two on a point
(:class:`hqp.geometry.Circle` of radius 0, the paper's obstacle, a ``center`` that may
move); :class:`ShapeAvoidance` and :class:`ShapeClearance` on a polygon or a polyline
(``vertices``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from ..geometry import Circle, Geometry, edges
from .activation import Activation
from .base import _NO_RHS, PointState, Rows, SetTask, Task, TaskValue, _no_rows, _per_row, checked_number

Array = NDArray[np.float64]

#: the paper's detection distance [m], taken when neither it nor an activation is given
PAPER_DETECTION = 0.10


def _row(n: Sequence[float], J: Array) -> Array:
    r""":math:`\hat n^T J_p`: in Python floats for a circle's normal on a point's usual 2 x 2 Jacobian."""
    if type(n) is tuple and J.shape == (2, 2):  # the fast path: a Circle's normal, two Python floats
        ux, uy = n
        (j00, j01), (j10, j11) = J.tolist()
        return np.array([ux * j00 + uy * j10, ux * j01 + uy * j11])
    return np.asarray(n, dtype=np.float64) @ J


def _feed_forward(geometry: Geometry, n: Sequence[float]) -> float:
    r""":math:`\hat n^T v_o` [m/s] of a moving obstacle (0 for a static one)."""
    v = geometry.velocity
    return 0.0 if v is None else float(n[0] * v[0] + n[1] * v[1])


@dataclass
class _Obstacle(Task[PointState]):
    """What both obstacle tasks share: the geometry, the safe distance, σ and its row at a point."""

    geometry: Geometry | None = None
    safe_distance: float = 0.08

    def _check_geometry(self) -> None:
        if not isinstance(self.geometry, Geometry):
            raise InputError(
                f"task {self.label!r}: geometry: expected an hqp.geometry.Geometry (Circle, Polygon, ...), "
                f"found {type(self.geometry).__name__}"
            )

    def signal(self, point: PointState) -> tuple[float, Array]:
        sigma, n = self.geometry.signed_distance(point.position)
        return sigma, _row(n, point.jacobian)

    def signal_value(self, point: PointState) -> float:
        r""":math:`\sigma` alone: most steps of a mission are out of the detection distance."""
        return self.geometry.distance(point.position)

    def _moving(self, point: PointState) -> float:
        r""":math:`\hat n^T v_o` at ``point`` (0 without a velocity: no second distance query)."""
        if self.geometry.velocity is None:
            return 0.0
        return _feed_forward(self.geometry, self.geometry.signed_distance(point.position)[1])

    def drift(self, point: PointState) -> float:
        r""":math:`-\hat n^T v_o` [m/s]: how fast a moving obstacle closes on a still point."""
        return -self._moving(point)

    def evaluate(self, point: PointState) -> TaskValue:
        sigma, n = self.geometry.signed_distance(point.position)
        return TaskValue(
            sigma=[sigma],
            jacobian=np.asarray(n, dtype=np.float64)[None, :],
            sigma_d=[self.safe_distance],
            sigma_d_dot=[_feed_forward(self.geometry, n)],
        )

    def fulfilled(self, point: PointState, tolerance: float) -> bool:
        """Outside the safe distance less ``tolerance`` [m] (the layered scheme's rule)."""
        return self.signal_value(point) >= self.safe_distance - tolerance


@dataclass
class Avoidance(_Obstacle):
    """Keep ``safe_distance`` [m] from ``geometry``: the paper's task, with its activation rule.

    Args:
        geometry: the obstacle (:mod:`hqp.geometry`).
        safe_distance: d [m], of the signed distance.
        detection_distance: the task is active only closer than this [m] (>= ``safe_distance``),
            and only while the level below drives toward the obstacle: the paper's rule, the
            default ``activation`` (10 cm when neither is given). Or give ``activation``
            (``Activation()`` keeps it always on): ``detection_distance`` then reads its
            ``within``; both given and different is an error.
        gain: λ [1/s] (the paper: 10 in case 5.1, 1 in case 5.2).

    """

    detection_distance: float | None = None

    positive_fields = ("safe_distance",)

    def __post_init__(self) -> None:
        super().__post_init__()
        self._check_geometry()
        self.detection_distance, self.activation = detection(self, self.detection_distance, self.activation)

    def rows(self, point: PointState) -> Rows:
        r"""One row: :math:`\hat n^T J_p u = \lambda (d - \sigma) + \hat n^T v_o`."""
        sigma, row = self.signal(point)
        return self.rows_given(point, sigma, row)

    def rows_given(self, point: PointState, sigma: float, row: Array) -> Rows:
        """The row is the signal's, at its σ."""
        b = _scalar_gain(self) * (self.safe_distance - sigma)
        if self.geometry.velocity is not None:
            b += self._moving(point)
        return Rows(row.reshape(1, -1), np.array([b]), _no_rows(point.n), _NO_RHS)


@dataclass
class Clearance(_Obstacle, SetTask):
    r"""``geometry`` as a set-based task, :math:`\sigma \ge d` [m]: always present, binding near the obstacle."""

    positive_fields = ("safe_distance",)

    def __post_init__(self) -> None:
        super().__post_init__()
        self._check_geometry()

    @property
    def lower(self) -> float:
        return self.safe_distance

    @property
    def upper(self) -> None:
        return None

    def rows(self, point: PointState) -> Rows:
        r"""One row: :math:`-\hat n^T J_p u \le \lambda(\sigma - d) - \hat n^T v_o`."""
        sigma, row = self.signal(point)
        h = _scalar_gain(self) * (sigma - self.safe_distance)
        if self.geometry.velocity is not None:
            h -= self._moving(point)
        return Rows(_no_rows(point.n), _NO_RHS, -row.reshape(1, -1), np.array([h]))


@dataclass
class VelocityClearance(Clearance):
    r""":class:`Clearance` of a moving circle, with a second row that keeps the point out of its velocity obstacle.

    The obstacle (a :class:`~hqp.geometry.Circle` of radius :math:`r` at :math:`c`, moving at
    :math:`v_o`) and the point at :math:`p` collide within ``horizon`` :math:`\tau` [s] when the
    relative velocity :math:`\dot p - v_o` lies in the truncated cone
    :math:`\{v : \exists t \in (0, \tau],\ \|v t - (c - p)\| < d + r\}`. The second row is ORCA's
    half-plane for a point that takes the whole avoidance on itself, from the point at rest: the
    velocities on the side of the cone's nearest boundary, :math:`\hat m^T \dot p \ge \hat m^T q`
    (:math:`q` that boundary's point nearest to rest, in absolute velocity; :math:`\hat m` its
    outward normal). Where the obstacle comes down on the point along its course, the nearest
    boundary is a leg of the cone: the row asks the point to get out of the way sideways, which
    the distance row alone (its normal along the course) does not. Within the safe distance the
    distance row is the only one.
    """

    horizon: float = 1.0

    positive_fields = ("safe_distance", "horizon")

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.geometry, Circle):
            raise InputError(
                f"task {self.label!r}: geometry: a velocity obstacle is a moving circle's, found "
                f"{type(self.geometry).__name__} (use Clearance)"
            )

    def rows(self, point: PointState) -> Rows:
        rows = super().rows(point)
        v = self.geometry.velocity
        if v is None:
            return rows
        # the centres kept d apart from the circle's boundary: d + its radius from its centre
        reach = self.safe_distance + self.geometry.radius
        half = _orca_half_plane(self.geometry.center - point.position, v, reach, self.horizon)
        if half is None:
            return rows
        m, offset = half
        G = np.vstack([rows.G, -(m @ point.jacobian)[None, :]])
        return Rows(rows.A, rows.b, G, np.append(rows.h, -offset))


def _orca_half_plane(x: Array, v_o: Array, R: float, tau: float) -> tuple[Array, float] | None:
    r"""``(m, offset)``: the velocities :math:`\dot p` with :math:`m^T \dot p \ge` ``offset`` (the point at rest).

    ``x`` is the obstacle's position relative to the point [m], ``v_o`` its velocity [m/s], ``R``
    the distance to keep [m]; ``None`` within ``R`` (the cone is the whole plane) or when the
    obstacle is still. RVO2's construction for one agent against another that does not react.
    """
    dist2 = float(x @ x)
    if dist2 <= R * R or not (v_o[0] or v_o[1]):
        return None
    rel = -np.asarray(v_o, dtype=np.float64)  # the point at rest: its velocity relative to the obstacle
    w = rel - x / tau
    w2 = float(w @ w)
    along = float(w @ x)
    if along < 0.0 and along * along > R * R * w2:  # nearest to the cone's cut-off circle
        unit = w / math.sqrt(w2)
        u = (R / tau - math.sqrt(w2)) * unit
        direction = np.array([unit[1], -unit[0]])
    else:  # nearest to a leg
        leg = math.sqrt(dist2 - R * R)
        if x[0] * w[1] - x[1] * w[0] > 0.0:  # the left leg
            direction = np.array([x[0] * leg - x[1] * R, x[0] * R + x[1] * leg]) / dist2
        else:
            direction = -np.array([x[0] * leg + x[1] * R, -x[0] * R + x[1] * leg]) / dist2
        u = float(rel @ direction) * direction - rel
    m = np.array([-direction[1], direction[0]])  # the permitted side: left of the line's direction
    return m, float(m @ u)  # the line passes through the point's velocity (0) plus u


class _OnPoint(_Obstacle):
    """A point obstacle's ``center`` [m], read and moved through its :class:`~hqp.geometry.Circle`."""

    @property
    def center(self) -> Array:
        return self.geometry.center

    @center.setter
    def center(self, value: ArrayLike) -> None:
        try:
            self.geometry.center = value
        except InputError:
            raise InputError(f"task {self.label!r}: center must be 2 numbers [m], found {value!r}") from None


class _OnEdges(_Obstacle):
    """A polygon's or a polyline's ``vertices`` [m] and ``closed``, read from its geometry."""

    @property
    def vertices(self) -> Array:
        return self.geometry.vertices

    @property
    def closed(self) -> bool:
        return self.geometry.closed


def _circle(center: ArrayLike, label: str) -> Circle:
    try:
        return Circle(center)
    except InputError:
        raise InputError(f"task {label!r}: center must be 2 numbers [m], found {center!r}") from None


def _edges(vertices: ArrayLike, closed: bool | None, label: str) -> Geometry:
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 2:
        raise InputError(f"task {label!r}: vertices must be (k, 2) finite numbers with k >= 2, got shape {v.shape}")
    if closed and v.shape[0] < 3:
        raise InputError(f"task {label!r}: a closed polygon needs 3 vertices or more, got {v.shape[0]}")
    try:
        return edges(v, closed)
    except InputError as exc:
        raise InputError(f"task {label!r}: {exc}") from None


class ObstacleAvoidance(_OnPoint, Avoidance):
    """:class:`Avoidance` of a point obstacle at ``center`` [m] (the paper's), its centre movable."""

    def __init__(self, center: ArrayLike = (0.0, 0.0), safe_distance: float = 0.08, **options: Any) -> None:
        super().__init__(
            geometry=_circle(center, options.get("name") or "ObstacleAvoidance"), safe_distance=safe_distance, **options
        )


class ObstacleClearance(_OnPoint, Clearance):
    """:class:`Clearance` of a point obstacle at ``center`` [m], its centre movable."""

    def __init__(self, center: ArrayLike = (0.0, 0.0), safe_distance: float = 0.08, **options: Any) -> None:
        super().__init__(
            geometry=_circle(center, options.get("name") or "ObstacleClearance"), safe_distance=safe_distance, **options
        )


class ShapeAvoidance(_OnEdges, Avoidance):
    """:class:`Avoidance` of a polygon (``closed``, the default for 3 vertices or more) or a polyline."""

    def __init__(
        self, vertices: ArrayLike = ((0.0, 0.0), (1.0, 0.0)), closed: bool | None = None, **options: Any
    ) -> None:
        super().__init__(geometry=_edges(vertices, closed, options.get("name") or "ShapeAvoidance"), **options)


class ShapeClearance(_OnEdges, Clearance):
    """:class:`Clearance` of a polygon (``closed``, the default for 3 vertices or more) or a polyline."""

    def __init__(
        self, vertices: ArrayLike = ((0.0, 0.0), (1.0, 0.0)), closed: bool | None = None, **options: Any
    ) -> None:
        super().__init__(geometry=_edges(vertices, closed, options.get("name") or "ShapeClearance"), **options)


def detection(task: Task, distance: float | None, activation: Activation | None) -> tuple[float | None, Activation]:
    """An avoidance task's ``(detection_distance, activation)``: one given, the other made to match.

    Neither: the paper's rule at :data:`PAPER_DETECTION`. A distance only: the paper's rule
    at it. An activation only: its ``within`` (``None`` for an always-on task). Both, and
    the activation's ``within`` not the distance: refused, since one of them would not act.
    """
    if distance is not None:
        distance = checked_number(task, "detection_distance", distance, positive=True)
    if activation is not None and distance is not None and activation.within != distance:
        raise InputError(
            f"task {task.label!r}: detection_distance ({distance}) and activation.within ({activation.within}) "
            "disagree: give one of them (the activation acts, the distance would only be shown)"
        )
    default = activation is None and distance is None
    if activation is None:
        activation = Activation(within=PAPER_DETECTION if distance is None else distance, approaching=True)
    within = activation.within
    safe = task.safe_distance  # type: ignore[attr-defined]
    if within is not None and within < safe:  # it would be out of its stack wherever it could act
        raise InputError(
            f"task {task.label!r}: detection_distance: expected >= safe_distance ({safe}), found {within}"
            + (" (the paper's, taken when none is given)" if default else "")
        )
    return within, activation


def _scalar_gain(task: Task) -> float:
    """The gain of a one-row task as a number (a one-element sequence is accepted)."""
    g = task.gain
    return g if isinstance(g, (int, float)) else float(_per_row(g, 1, "gain", task.label)[0])
