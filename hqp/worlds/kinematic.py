r"""The kinematic world (``simulation.engine: hqp``): robot models, a ball, vision frames, a radio link.

Every robot integrates its own model exactly (arcs), piecewise between the arrivals
of its commands; the ball rolls, bounces off the walls and is hit by the robots'
discs between the same instants. The controller sees vision frames: every control
step, or every ``sensors.period`` with the latest frame held, each pose (and the
ball) with bounded uniform errors. A command travels over the link: the usual
``delay``, a ``late_fraction`` of the packets later by up to ``late_delay``; the
robot holds the newest command that has arrived (older ones still in flight are
dropped).

Everything random draws from one ``numpy.random.Generator`` seeded by the run, in a
fixed order: a frame's errors as an ``(N, 3)`` array (then the ball's two), and each
robot's link draws in turn — so a file and a seed give the same run, byte for byte.
The robots do not touch each other: the world has no contacts but the ball's.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .ball import Ball
from .base import Row, Sensed, World, register

Array = NDArray[np.float64]

#: an impact faster than this [m/s] counts as a kick
KICK_SPEED = 0.02
#: two instants closer than this [s] are one
EPS = 1e-12


@register("hqp")
class KinematicWorld(World):
    """The module docstring's world for a mission (``robot:`` or ``team:``), seeded."""

    def __init__(self, mission, seed: int) -> None:
        from ..mission.robots import assemble

        sim = mission.simulation
        spec, members = mission.robot_members()
        self.names = [name for name, _ in members]
        self.radii = [spec.radius] * len(members)
        self.dt, self.steps = sim.dt, sim.steps
        self.rng = np.random.default_rng(seed)
        parts = [assemble(spec) for _ in members]
        self.control_points = [cp for cp, _ in parts]
        self.models = [model for _, model in parts]
        poses = [np.array(pose, dtype=np.float64) for _, pose in members]
        self.states = [model.initial(pose) for model, pose in zip(self.models, poses)]
        self.poses = np.array([model.pose(s) for model, s in zip(self.models, self.states)])
        wb, w = mission.world.ball, mission.world
        self.ball = None
        if wb is not None:
            self.ball = Ball(np.array(wb.position, float), wb.radius, wb.rolling_deceleration, wb.restitution)
        self.bounce = wb.walls if wb else False
        self.field = w.field
        self.mouth = (w.goal.center[1] - w.goal.width / 2, w.goal.center[1] + w.goal.width / 2) if w.goal else None
        self._kicks: list[float] = []
        self._last_kick = -np.inf
        noise = sim.sensors
        self.period = noise.period  # None: a frame at every control step
        a = noise.position_noise
        self._pose_error = np.array([a, a, noise.heading_noise])
        self._ball_error = np.array([a, a])
        self._exact = not self._pose_error.any()
        self.link = sim.link
        self._next_frame = 0.0
        self._measured = (self.poses.copy(), None if self.ball is None else self.ball.position.copy())
        N = len(members)
        self._queues: list[list[tuple[float, Array]]] = [[] for _ in range(N)]
        self._applied = [np.zeros(cp.bounds()[0].size) for cp in self.control_points]

    # -- what the controller sees ---------------------------------------------------------------
    def _frame(self) -> tuple[Array, Array | None]:
        """A vision frame: the true poses (and ball) with bounded uniform errors, drawn in the module's order."""
        ball = None if self.ball is None else self.ball.position
        if self._exact:  # no noise: no draw (the link's late packets then see the seed's first numbers)
            return self.poses.copy(), None if ball is None else ball.copy()
        poses = self.poses + self.rng.uniform(-self._pose_error, self._pose_error, size=self.poses.shape)
        return poses, None if ball is None else ball + self.rng.uniform(-self._ball_error, self._ball_error)

    def sense(self, t: float) -> Sensed:
        if self.period is None:
            self._measured = self._frame()
        while self.period is not None and self._next_frame <= t + EPS:
            self._measured = self._frame()
            self._next_frame += self.period
        poses, ball = self._measured
        return Sensed(t, poses, ball)

    def truth(self) -> Ball | None:
        return self.ball

    def kicks(self) -> list[float]:
        return self._kicks

    # -- the commands ---------------------------------------------------------------------------
    def send(self, t: float, commands: list[Array], *, last: bool) -> None:
        link = self.link
        for queue, command in zip(self._queues, commands):
            delay = link.delay
            if link.late_fraction and self.rng.random() < link.late_fraction:
                delay += link.late_delay * (1.0 - self.rng.random())  # uniform in (0, late_delay]
            queue.append((t + delay, command))
        if not last:
            self._applied = [_arrived(q, t, a) for q, a in zip(self._queues, self._applied)]

    def row(self, t: float) -> Row:
        point = np.array([cp.position(p) for cp, p in zip(self.control_points, self.poses)])
        command = np.array([m.executed(s, a) for m, s, a in zip(self.models, self.states, self._applied)])
        return Row(t, self.poses.copy(), point, command, None if self.ball is None else self.ball.position.copy())

    # -- moving on ------------------------------------------------------------------------------
    def advance(self, t: float) -> None:
        """To ``t + dt``: every robot between command arrivals and vision frames (and the ball with them)."""
        end = t + self.dt
        tau = t
        while tau < end - EPS:
            self._applied = [_arrived(q, tau, a) for q, a in zip(self._queues, self._applied)]
            frame = self.period is not None and tau + EPS < self._next_frame < end - EPS
            stops = [a for q in self._queues for a, _ in q if a > tau + EPS]
            nxt = min([*stops, *([self._next_frame] if frame else []), end])
            self._move(tau, nxt - tau)
            tau = nxt
            if frame and abs(tau - self._next_frame) <= EPS:
                self._measured = self._frame()
                self._next_frame += self.period

    def _move(self, tau: float, h: float) -> None:
        """Every robot over ``h`` [s] with its command held, and the ball."""
        before = self.poses
        self.states = [m.step(s, a, h) for m, s, a in zip(self.models, self.states, self._applied)]
        self.poses = np.array([m.pose(s) for m, s in zip(self.models, self.states)])
        ball = self.ball
        if ball is None:
            return
        ball.roll(h)
        for pose, old, radius in zip(self.poses, before, self.radii):
            w = ball.hit_by(pose[:2], (pose[:2] - old[:2]) / h, radius)
            if w > KICK_SPEED and tau - self._last_kick > 0.3:
                self._kicks.append(tau)
            if w > 0:
                self._last_kick = tau
        f = self.field
        if f is not None:
            ball.walls(f.x_min, f.x_max, f.y_min, f.y_max, self.mouth, bounce=self.bounce)


def _arrived(queue: list[tuple[float, Array]], tau: float, current: Array) -> Array:
    """The newest command that has arrived by ``tau`` (zero-order hold); older ones in flight are dropped."""
    newest = -1
    for i, (arrival, _) in enumerate(queue):
        if arrival <= tau + EPS:
            newest = i
    if newest < 0:
        return current
    command = queue[newest][1]
    del queue[: newest + 1]
    return command
