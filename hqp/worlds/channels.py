"""What stands between a world's truth and its controller: vision frames and a radio link.

Shared by the worlds that step robots themselves (:mod:`hqp.worlds.kinematic`,
:mod:`hqp.worlds.mujoco`), so a mission's ``simulation.sensors`` and ``simulation.link``
mean the same in each:

* :class:`Vision` — a frame every control step, or every ``sensors.period`` with the
  latest one held; each pose (and the ball) with bounded uniform errors;
* :class:`Link` — a command arrives after the usual ``delay``, a ``late_fraction`` of the
  packets later by up to ``late_delay``; the robot holds the newest command that has
  arrived (older ones still in flight are dropped);
* :func:`advance` — a control step cut at every command arrival and vision frame, the
  world moved over each piece by its own ``move``;
* :class:`OverChannels` — a world's side of the protocol that both give it (what it senses,
  the truth, the commands sent).

Both draw from the world's one generator in a fixed order (a frame's errors as an
``(N, 3)`` array, then the ball's two; each robot's link draws in turn), so a file and a
seed give the same run, byte for byte.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .base import Sensed

Array = NDArray[np.float64]

#: two instants closer than this [s] are one
EPS = 1e-12


class Vision:
    """Vision frames of ``truth()`` (true poses ``(N, 3)``, the ball or ``None``) per ``sensors``, a SensorSpec."""

    def __init__(self, sensors, rng: np.random.Generator, truth: Callable[[], tuple[Array, Array | None]]) -> None:
        self.period = sensors.period  # None: a frame at every control step
        a = sensors.position_noise
        self._pose_error = np.array([a, a, sensors.heading_noise])
        self._ball_error = np.array([a, a])
        self._exact = not self._pose_error.any()
        self.rng, self.truth = rng, truth
        self.next_frame = 0.0
        poses, ball = truth()
        self.measured = (poses.copy(), None if ball is None else ball.copy())

    def frame(self) -> tuple[Array, Array | None]:
        """A vision frame: the true poses (and ball) with bounded uniform errors, drawn in the module's order."""
        poses, ball = self.truth()
        if self._exact:  # no noise: no draw (the link's late packets then see the seed's first numbers)
            return poses.copy(), None if ball is None else ball.copy()
        poses = poses + self.rng.uniform(-self._pose_error, self._pose_error, size=poses.shape)
        return poses, None if ball is None else ball + self.rng.uniform(-self._ball_error, self._ball_error)

    def sense(self, t: float) -> tuple[Array, Array | None]:
        """The poses and ball the controller sees at ``t``: a new frame, or the latest one held."""
        if self.period is None:
            self.measured = self.frame()
        while self.period is not None and self.next_frame <= t + EPS:
            self.measured = self.frame()
            self.next_frame += self.period
        return self.measured

    def due(self, tau: float, end: float) -> bool:
        """Whether a frame falls strictly inside ``(tau, end)`` (a world then moves to it and takes it)."""
        return self.period is not None and tau + EPS < self.next_frame < end - EPS

    def take(self) -> None:
        """The frame due now."""
        self.measured = self.frame()
        self.next_frame += self.period


class Link:
    """The radio link of ``link`` (a LinkSpec) to robots holding ``initial`` commands."""

    def __init__(self, link, rng: np.random.Generator, initial: list[Array]) -> None:
        self.spec, self.rng = link, rng
        self.queues: list[list[tuple[float, Array]]] = [[] for _ in initial]
        self.applied = list(initial)  #: what each robot executes now

    def send(self, t: float, commands: list[Array], *, last: bool) -> None:
        """The commands of the step at ``t`` into the link; those with no delay applied at once (unless ``last``)."""
        link = self.spec
        if not (last or link.delay or link.late_fraction or any(self.queues)):
            self.applied = list(commands)  # no delay: each arrives as it is sent (a queue would hold it for no time)
            return
        for queue, command in zip(self.queues, commands):
            delay = link.delay
            if link.late_fraction and self.rng.random() < link.late_fraction:
                delay += link.late_delay * (1.0 - self.rng.random())  # uniform in (0, late_delay]
            queue.append((t + delay, command))
        if not last:
            self.update(t)

    def update(self, tau: float) -> None:
        """Each robot's newest command arrived by ``tau`` (zero-order hold)."""
        if any(self.queues):  # else nothing is in flight (the usual link, without delays)
            self.applied = [_arrived(q, tau, a) for q, a in zip(self.queues, self.applied)]

    def next_arrival(self, tau: float, end: float) -> float:
        """The first arrival of a command in flight after ``tau`` [s], ``end`` when none comes before it."""
        if not any(self.queues):
            return end
        return min([end, *(a for q in self.queues for a, _ in q if a > tau + EPS)])


class OverChannels:
    """A world whose robots are seen through :class:`Vision` and commanded over a :class:`Link`.

    Mixed in before :class:`~hqp.worlds.World`: the world sets ``poses`` ``(N, 3)``, ``ball``
    (its state, with a ``position``, or ``None``), ``vision`` and ``link``.
    """

    poses: Array
    ball: Any
    vision: Vision
    link: Link

    def _robots(self, mission: Any, seed: int) -> list[tuple[str, tuple[float, float, float]]]:
        """The mission's robots made (names, radii, control points, models), the step and the generator.

        Returns each robot's ``(name, pose)``.
        """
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
        return members

    def _channels(self, mission: Any) -> None:
        """The vision frames and the radio link of ``mission.simulation`` (after the true state is set)."""
        sim = mission.simulation
        self.vision = Vision(sim.sensors, self.rng, self._true)
        self.link = Link(sim.link, self.rng, [np.zeros(cp.bounds()[0].size) for cp in self.control_points])

    def _true(self) -> tuple[Array, Array | None]:
        """The true poses and ball position, what a vision frame measures."""
        return self.poses, None if self.ball is None else self.ball.position

    def sense(self, t: float) -> Sensed:
        poses, ball = self.vision.sense(t)
        return Sensed(t, poses, ball)

    def truth(self) -> Any:
        return self.ball

    def send(self, t: float, commands: list[Array], *, last: bool) -> None:
        self.link.send(t, commands, last=last)


def advance(t: float, dt: float, vision: Vision, link: Link, move: Callable[[float, float], None]) -> None:
    """From ``t`` to ``t + dt``: ``move(tau, h)`` between command arrivals and vision frames, each applied on time."""
    end = t + dt
    if vision.period is None and not any(link.queues):  # no frame and no arrival inside the step: one piece
        if t < end - EPS:  # the loop's one pass, to the bit (its h is end - t, not dt)
            move(t, end - t)
        return
    tau = t
    while tau < end - EPS:
        link.update(tau)
        frame = vision.due(tau, end)
        nxt = link.next_arrival(tau, end)
        if frame and vision.next_frame < nxt:
            nxt = vision.next_frame
        move(tau, nxt - tau)
        tau = nxt
        if frame and abs(tau - vision.next_frame) <= EPS:
            vision.take()


def _arrived(queue: list[tuple[float, Array]], tau: float, current: Array) -> Array:
    """The newest command that has arrived by ``tau``; older ones in flight are dropped."""
    newest = -1
    for i, (arrival, _) in enumerate(queue):
        if arrival <= tau + EPS:
            newest = i
    if newest < 0:
        return current
    command = queue[newest][1]
    del queue[: newest + 1]
    return command
