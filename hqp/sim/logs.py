r"""A run as an MCAP file, for Foxglove: ``hqp run MISSION --log mcap`` writes ``run.mcap``.

JSON-encoded channels, one message per control step at its simulated time
(:math:`t = 0` is the epoch of the log), in the world frame ``world`` (z up, SI):

* ``/robot/pose`` — ``foxglove.PoseInFrame``: the true pose, yaw as a quaternion;
* ``/tf`` — ``foxglove.FrameTransform`` ``world`` → ``robot``, for the 3D panel;
* ``/robot/command`` — ``hqp.Command``: the applied ``v`` [m/s] and ``omega`` [rad/s];
* for a team, ``/robots/NAME/pose`` and ``/robots/NAME/command`` per robot, and a
  ``world`` → ``NAME`` transform per robot on ``/tf``;
* ``/supervisor`` — ``hqp.Supervisor``: the state and the active tasks, highest first;
* ``/ball/pose`` — ``foxglove.PoseInFrame``, when the mission has a ball;
* ``/scene`` — ``foxglove.SceneUpdate`` once at :math:`t = 0`: every obstacle's
  safety and detection circles as flat cylinders, the polygon obstacles as lines, the goals as
  spheres.

The Foxglove panels recognise the ``foxglove.*`` schemas by name; the schemas
written here are JSON Schemas of their fields (after Foxglove's documentation).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..mission.schema import MissionSpec
from .trace import Trace

_TIME = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
_VECTOR3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUATERNION = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
_POSE = {"type": "object", "properties": {"position": _VECTOR3, "orientation": _QUATERNION}}
_COLOR = {"type": "object", "properties": {k: {"type": "number"} for k in "rgba"}}


def _object(**properties: dict) -> dict:
    return {"type": "object", "properties": properties}


SCHEMAS = {
    "foxglove.PoseInFrame": _object(timestamp=_TIME, frame_id={"type": "string"}, pose=_POSE),
    "foxglove.FrameTransform": _object(
        timestamp=_TIME,
        parent_frame_id={"type": "string"},
        child_frame_id={"type": "string"},
        translation=_VECTOR3,
        rotation=_QUATERNION,
    ),
    "foxglove.SceneUpdate": _object(
        deletions={"type": "array"},
        entities={
            "type": "array",
            "items": _object(
                timestamp=_TIME,
                frame_id={"type": "string"},
                id={"type": "string"},
                lifetime=_TIME,
                frame_locked={"type": "boolean"},
                cylinders={"type": "array", "items": _object(pose=_POSE, size=_VECTOR3, color=_COLOR)},
                spheres={"type": "array", "items": _object(pose=_POSE, size=_VECTOR3, color=_COLOR)},
                lines={
                    "type": "array",
                    "items": _object(
                        type={"type": "integer"},
                        pose=_POSE,
                        thickness={"type": "number"},
                        scale_invariant={"type": "boolean"},
                        points={"type": "array", "items": _VECTOR3},
                        color=_COLOR,
                        colors={"type": "array"},
                        indices={"type": "array"},
                    ),
                },
            ),
        },
    ),
    "hqp.Command": _object(timestamp=_TIME, v={"type": "number"}, omega={"type": "number"}),
    "hqp.Supervisor": _object(timestamp=_TIME, state={"type": "string"}, active={"type": "array"}),
}


RED, ORANGE = {"r": 0.9, "g": 0.2, "b": 0.2, "a": 0.5}, {"r": 0.9, "g": 0.6, "b": 0.2, "a": 0.2}
GREEN = {"r": 0.1, "g": 0.7, "b": 0.1, "a": 1.0}
GREY = {"r": 0.3, "g": 0.3, "b": 0.3, "a": 1.0}


def _time(t: float) -> dict:
    ns = round(t * 1e9)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _yaw(theta: float) -> dict:
    return {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2), "w": math.cos(theta / 2)}


def _pose(x: float, y: float, theta: float = 0.0) -> dict:
    return {"position": {"x": x, "y": y, "z": 0.0}, "orientation": _yaw(theta)}


def _scene(mission: MissionSpec) -> dict:
    """The obstacles' circles (1 mm high cylinders), the polygon obstacles (lines) and the fixed goals (spheres)."""
    entities = []
    colors = {"k-": RED, "k:": ORANGE}  # safety and detection circles
    for name, spec in mission.tasks.items():
        cylinders = [
            {
                "pose": _pose(*center),
                "size": {"x": 2 * r, "y": 2 * r, "z": 0.001},
                "color": colors.get(style, RED),
            }
            for center, r, style in spec.circles(mission)
        ]
        goal = spec.fixed_goal(mission)
        spheres = (
            [] if goal is None else [{"pose": _pose(*goal), "size": {"x": 0.02, "y": 0.02, "z": 0.02}, "color": GREEN}]
        )
        if cylinders or spheres:
            entities.append(
                {
                    "timestamp": _time(0.0),
                    "frame_id": "world",
                    "id": name,
                    "lifetime": _time(0.0),  # zero: until replaced
                    "frame_locked": False,
                    "cylinders": cylinders,
                    "spheres": spheres,
                }
            )
    for o in mission.world.obstacles:  # polygons and polylines as themselves (LINE_LOOP 1, LINE_STRIP 0)
        if o.is_shape:
            line = {
                "type": 1 if o.is_closed else 0,
                "pose": _pose(0.0, 0.0),
                "thickness": 0.005,
                "scale_invariant": False,
                "points": [{"x": float(x), "y": float(y), "z": 0.0} for x, y in o.vertices],
                "color": GREY,
                "colors": [],
                "indices": [],
            }
            entities.append(
                {
                    "timestamp": _time(0.0),
                    "frame_id": "world",
                    "id": f"obstacle:{o.name}",
                    "lifetime": _time(0.0),
                    "frame_locked": False,
                    "cylinders": [],
                    "spheres": [],
                    "lines": [line],
                }
            )
    return {"deletions": [], "entities": entities}


def write_mcap(mission: MissionSpec, trace: Trace, path: Path) -> None:
    """``run.mcap`` of the module docstring, from a run's trace (a stopped run's steps included)."""
    from mcap.writer import Writer

    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="hqp")
        schema = {
            name: writer.register_schema(name=name, encoding="jsonschema", data=json.dumps(s).encode())
            for name, s in SCHEMAS.items()
        }
        one = getattr(mission, "robot", None) is not None  # one robot's topics, else a team's (or a world's)
        robots = [("/robot", "robot")] if one else [(f"/robots/{n}", n) for n in trace.names]
        topics = {"/tf": "foxglove.FrameTransform", "/supervisor": "hqp.Supervisor", "/scene": "foxglove.SceneUpdate"}
        for prefix, _ in robots:
            topics[f"{prefix}/pose"] = "foxglove.PoseInFrame"
            topics[f"{prefix}/command"] = "hqp.Command"
        if trace.ball:
            topics["/ball/pose"] = "foxglove.PoseInFrame"
        channel = {
            topic: writer.register_channel(topic=topic, message_encoding="json", schema_id=schema[name])
            for topic, name in topics.items()
        }
        sequence = dict.fromkeys(topics, 0)

        def put(topic: str, t: float, message: dict) -> None:
            ns = round(t * 1e9)
            data = json.dumps(message).encode()
            writer.add_message(channel[topic], log_time=ns, data=data, publish_time=ns, sequence=sequence[topic])
            sequence[topic] += 1

        put("/scene", 0.0, _scene(mission))
        for k, t in enumerate(trace.t):
            stamp = _time(t)
            poses = np.asarray(trace.pose[k], dtype=np.float64).reshape(len(robots), -1)
            commands = np.asarray(trace.command[k], dtype=np.float64).reshape(len(robots), -1)
            for (prefix, frame), pose, command in zip(robots, poses.tolist(), commands.tolist()):
                x, y, theta = pose[:3]
                put(f"{prefix}/pose", t, {"timestamp": stamp, "frame_id": "world", "pose": _pose(x, y, theta)})
                transform = {
                    "timestamp": stamp,
                    "parent_frame_id": "world",
                    "child_frame_id": frame,
                    "translation": {"x": x, "y": y, "z": 0.0},
                    "rotation": _yaw(theta),
                }
                put("/tf", t, transform)
                put(f"{prefix}/command", t, {"timestamp": stamp, "v": command[0], "omega": command[1]})
            active = [a for a in trace.active[k].split(">") if a]
            put("/supervisor", t, {"timestamp": stamp, "state": trace.state[k], "active": active})
            if trace.ball:
                bx, by = (float(c) for c in trace.ball[k][:2])
                put("/ball/pose", t, {"timestamp": stamp, "frame_id": "world", "pose": _pose(bx, by)})
        writer.finish()
