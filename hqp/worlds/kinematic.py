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

from ..robots.control_points import HolonomicPoint, shared_point
from ..robots.models import plain_unicycles
from ..robots.unicycle import arc_steps
from .ball import Ball
from .base import Row, World, register
from .channels import OverChannels, advance

Array = NDArray[np.float64]

#: an impact faster than this [m/s] counts as a kick
KICK_SPEED = 0.02


@register("hqp")
class KinematicWorld(OverChannels, World):
    """The module docstring's world for a mission (``robot:`` or ``team:``), seeded."""

    def __init__(self, mission, seed: int) -> None:
        members = self._robots(mission, seed)
        poses = [np.array(pose, dtype=np.float64) for _, pose in members]
        self.states = [model.initial(pose) for model, pose in zip(self.models, poses)]
        self.poses = np.array([model.pose(s) for model, s in zip(self.models, self.states)])
        #: a team of plain unicycles of one set of limits is stepped at once (robots.models.plain_unicycles)
        self._fleet = plain_unicycles(self.models) if len(self.models) > 1 else None
        self._shared_point = shared_point(self.control_points)  # a team of one kind: its points at once
        #: one robot on the holonomic point: its row's point is the pose's first two (the same bits, 4k fewer
        #: instructions a step than position() of a pose's view, reshaped)
        self._axle = len(self.models) == 1 and type(self._shared_point) is HolonomicPoint
        wb, w = mission.world.ball, mission.world
        self.ball = None
        if wb is not None:
            self.ball = Ball(np.array(wb.position, float), wb.radius, wb.rolling_deceleration, wb.restitution)
        self.bounce = wb.walls if wb else False
        self.field = w.field
        self.mouth = (w.goal.center[1] - w.goal.width / 2, w.goal.center[1] + w.goal.width / 2) if w.goal else None
        self._kicks: list[float] = []
        self._last_kick = -np.inf
        self._channels(mission)

    # -- what the world shows (what the controller senses and the commands: hqp.worlds.channels) --------
    def kicks(self) -> list[float]:
        return self._kicks

    def row(self, t: float) -> Row:
        models, states, applied = self.models, self.states, self.link.applied
        shared = self._shared_point
        if len(models) == 1:  # one robot: its point and command straight (a team's arrays cost more)
            if self._axle:  # the axle midpoint (the paper's holonomic point): the pose's first two, at once
                point = shared.positions(self.poses)
            else:
                point = self.control_points[0].position(self.poses[0]).reshape(1, 2)
            command = models[0].executed(states[0], applied[0]).reshape(1, 2)
        else:
            if shared is not None:
                point = shared.positions(self.poses)
            else:
                point = np.array([cp.position(p) for cp, p in zip(self.control_points, self.poses)])
            if self._fleet is not None:
                command = self._executed()
            else:
                command = np.array([m.executed(s, a) for m, s, a in zip(models, states, applied)])
        return Row(t, self.poses.copy(), point, command, None if self.ball is None else self.ball.position.copy())

    def _executed(self) -> Array:
        """The fleet's ``(v, ω)`` (N, 2): the commands held, each clipped to the limits (``UnicycleModel``'s)."""
        v_max, w_max = self._fleet
        applied = np.array(self.link.applied, dtype=np.float64)
        out = np.empty_like(applied)
        out[:, 0] = np.clip(applied[:, 0], -v_max, v_max)
        out[:, 1] = np.clip(applied[:, 1], -w_max, w_max)
        return out

    # -- moving on ------------------------------------------------------------------------------
    def advance(self, t: float) -> None:
        """To ``t + dt``: every robot between command arrivals and vision frames (and the ball with them)."""
        advance(t, self.dt, self.vision, self.link, self._move)

    def _move(self, tau: float, h: float) -> None:
        """Every robot over ``h`` [s] with its command held, and the ball."""
        before = self.poses
        if self._fleet is not None:  # every robot at once (a model's step a robot was 10 us here)
            vw = self._executed()
            self.poses = arc_steps(self.poses, vw[:, 0], vw[:, 1], h)
            self.states = list(self.poses)  # a unicycle's state is its pose
        elif len(self.models) == 1:
            model = self.models[0]
            self.states = [model.step(self.states[0], self.link.applied[0], h)]
            self.poses = model.pose(self.states[0]).reshape(1, 3)
        else:
            self.states = [m.step(s, a, h) for m, s, a in zip(self.models, self.states, self.link.applied)]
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
