r"""A run as a Rerun recording: ``hqp run MISSION --log rerun`` writes ``run.rrd`` (open it with ``rerun run.rrd``).

Everything on the timeline ``sim_time`` (the simulated time, :math:`t = 0` at the
start), in metres and the world's frame, one row per control step:

* ``world/robot`` — the controlled point (``Points2D``) and ``world/robot/heading``
  (``Arrows2D``, 5 cm along the heading); for a team ``world/robots``, every robot's
  point labelled by name, and ``world/barycenter``;
* ``world/ball`` — when the mission has one;
* ``command/v`` [m/s] and ``command/omega`` [rad/s] — ``Scalars`` (for a team, the
  fastest robot's ``|v|`` and ``|omega|``);
* ``supervisor`` — a ``TextLog`` line whenever the state or the active tasks change;
* static: ``world/path`` (the whole path, ``LineStrips2D``; a team's a strip per
  robot), ``world/obstacles`` (each task's safety and detection circles, the polygon obstacles) and
  ``world/goals`` (the fixed goals).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..mission.schema import MissionSpec

TIMELINE = "sim_time"


def _circle(center, radius: float, points: int = 72) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * np.pi, points + 1)
    return np.column_stack((center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)))


def write_rerun(mission: MissionSpec, trace, path: Path) -> None:
    """``run.rrd`` of the module docstring, from a run's trace (one robot's or a team's)."""
    import rerun as rr

    app = "hqp-" + re.sub(r"[^A-Za-z0-9_-]", "_", mission.name)  # Rerun's entry names: no slashes or spaces
    rec = rr.RecordingStream(app, send_properties=False)
    rec.save(str(path))
    times = [rr.TimeColumn(TIMELINE, duration=np.asarray(trace.t, dtype=np.float64))]
    _scene(rr, rec, mission)
    if getattr(mission, "robot", None) is None:  # a team (or an IR-SIM world's robots)
        v, omega = _team(rr, rec, trace, times)
    else:
        v, omega = _robot(rr, rec, trace, times)
    rec.send_columns("command/v", indexes=times, columns=rr.Scalars.columns(scalars=v))
    rec.send_columns("command/omega", indexes=times, columns=rr.Scalars.columns(scalars=omega))
    last = None
    for t, state, active in zip(trace.t, trace.state, trace.active):
        if (state, active) != last:
            rec.set_time(TIMELINE, duration=t)
            rec.log("supervisor", rr.TextLog(f"{state}: {active or '(no task)'}"))
            last = (state, active)
    rec.flush()
    rec.disconnect()


def _scene(rr, rec, mission) -> None:
    """The obstacles' circles and shapes, and the fixed goals, once."""
    circles, styles = [], []
    for spec in mission.tasks.values():
        for center, radius, style in spec.circles(mission):
            circles.append(_circle(center, radius))
            styles.append((220, 50, 50) if style == "k-" else (230, 150, 50))
    for o in mission.world.obstacles:  # polygons and polylines as themselves
        if o.is_shape:
            v = np.asarray(o.vertices, dtype=np.float64)
            circles.append(np.vstack((v, v[:1])) if o.is_closed else v)
            styles.append((90, 90, 90))
    if circles:
        rec.log("world/obstacles", rr.LineStrips2D(circles, colors=styles), static=True)
    goals = [g for g in (spec.fixed_goal(mission) for spec in mission.tasks.values()) if g is not None]
    if goals:
        rec.log("world/goals", rr.Points2D(goals, radii=0.01, colors=(30, 170, 30)), static=True)


def _team(rr, rec, trace, times) -> tuple[np.ndarray, np.ndarray]:
    """Every robot's point and path, the barycenter; the fastest robot's ``|v|``, ``|ω|`` per step."""
    points = np.array(trace.point, dtype=np.float64)  # (T, N, 2)
    T, N, _ = points.shape
    rec.log("world/path", rr.LineStrips2D([points[:, i] for i in range(N)], radii=0.001), static=True)
    rec.send_columns(
        "world/robots",
        indexes=times,
        columns=rr.Points2D.columns(positions=points.reshape(-1, 2), radii=np.full(T * N, 0.01)).partition([N] * T),
    )
    rec.log("world/robots", rr.Points2D.from_fields(labels=trace.names), static=True)
    rec.send_columns("world/barycenter", indexes=times, columns=rr.Points2D.columns(positions=points.mean(axis=1)))
    commands = np.abs(np.array(trace.command, dtype=np.float64))
    return commands[:, :, 0].max(axis=1), commands[:, :, 1].max(axis=1)


def _robot(rr, rec, trace, times) -> tuple[np.ndarray, np.ndarray]:
    """The robot's point, path and heading, the ball; its ``v``, ``ω`` per step."""
    robot = trace.robot(0)
    points = robot.point
    rec.log("world/path", rr.LineStrips2D([points], radii=0.001), static=True)
    rec.send_columns("world/robot", indexes=times, columns=rr.Points2D.columns(positions=points))
    theta = robot.pose[:, 2]
    arrows = 0.05 * np.column_stack((np.cos(theta), np.sin(theta)))
    rec.send_columns("world/robot/heading", indexes=times, columns=rr.Arrows2D.columns(origins=points, vectors=arrows))
    if trace.ball:
        rec.send_columns("world/ball", indexes=times, columns=rr.Points2D.columns(positions=robot.ball))
    return robot.command[:, 0], robot.command[:, 1]
