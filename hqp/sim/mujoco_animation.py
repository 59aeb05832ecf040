"""A MuJoCo mission's GIF: its recorded run posed in the mission's model, rendered offscreen.

The trace holds every robot's pose and the ball's position at each control step; each
frame of the GIF puts them into the model (:mod:`hqp.worlds.mujoco_model`) — robots on
their wheels, the ball on the floor — and renders the scene from a camera above the
field at an angle. Offscreen rendering goes through EGL where no display is set (Mesa's
software renderer on a machine without a GPU), ``MUJOCO_GL`` chooses otherwise.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..worlds.mujoco_model import import_mujoco, options_of, robot_name, scene_xml

#: the frames' size [px]
WIDTH, HEIGHT = 480, 360


def camera_view(mission: Any, trace: Any) -> tuple[np.ndarray, float]:
    """Where the camera looks and from how far [m]: the field, or the robots' whole run with a margin."""
    f = mission.world.field
    if f is not None:
        lo, hi = np.array([f.x_min, f.y_min]), np.array([f.x_max, f.y_max])
    else:
        xy = np.concatenate([p[:, :2] for p in trace.pose])
        lo, hi = xy.min(axis=0) - 0.1, xy.max(axis=0) + 0.1
    center = (lo + hi) / 2
    return np.array([center[0], center[1], 0.0]), 1.3 * float(max(hi - lo))


def frames(mission: Any, trace: Any, steps: list[int]) -> list[np.ndarray]:
    """The rendered images ``(HEIGHT, WIDTH, 3)`` of the trace's rows ``steps``."""
    mujoco = import_mujoco()
    from ..mission.robots import assemble

    spec, members = mission.robot_members()
    drive = assemble(spec)[1].drive
    first = [tuple(float(v) for v in pose) for pose in trace.pose[0]]
    model = mujoco.MjModel.from_xml_string(scene_xml(mission, drive, first, options_of(mission)))
    data = mujoco.MjData(model)
    joint = [
        model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, robot_name(k))]
        for k in range(len(members))
    ]
    ball = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "ball")
    camera = mujoco.MjvCamera()
    camera.lookat[:], camera.distance = camera_view(mission, trace)
    camera.elevation, camera.azimuth = -60.0, 90.0
    out = []
    with _renderer(mujoco, model) as renderer:
        for k in steps:
            for adr, (x, y, theta) in zip(joint, trace.pose[k]):
                data.qpos[adr : adr + 7] = (
                    x,
                    y,
                    drive.wheel_radius,
                    math.cos(theta / 2),
                    0.0,
                    0.0,
                    math.sin(theta / 2),
                )
            if ball >= 0 and trace.ball:
                adr = model.jnt_qposadr[ball]
                data.qpos[adr : adr + 3] = (*trace.ball[k], mission.world.ball.radius)
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera)
            out.append(renderer.render().copy())
    return out


def _renderer(mujoco: Any, model: Any) -> Any:
    """MuJoCo's offscreen renderer, or an ``OSError`` saying why there is none (the run's GIF is then not written)."""
    try:
        return mujoco.Renderer(model, HEIGHT, WIDTH)
    except Exception as exc:  # a missing GL library shows as whatever PyOpenGL or MuJoCo raises
        first = (str(exc).splitlines() or [""])[0][:200]
        gl = os.environ.get("MUJOCO_GL", "unset")
        raise OSError(
            f"MuJoCo cannot render offscreen with MUJOCO_GL={gl} ({type(exc).__name__}: {first}); "
            "EGL needs Mesa's libEGL (Debian: libegl1), osmesa libOSMesa"
        ) from exc


def animation(mission: Any, trace: Any, path: Path, fps: int = 5) -> None:
    """``path``: a GIF of the run rendered by MuJoCo, ``fps`` frames per simulated second, titled with ``t``."""
    from PIL import Image, ImageDraw

    from .drawing import frame_steps

    steps = list(frame_steps(len(trace.t), mission.simulation.dt, fps))
    images = []
    for k, pixels in zip(steps, frames(mission, trace, steps)):
        image = Image.fromarray(pixels)
        ImageDraw.Draw(image).text((8, 6), f"t = {trace.t[k]:.1f} s   {trace.state[k]}", fill=(20, 20, 20))
        images.append(image.convert("P", palette=Image.Palette.ADAPTIVE, colors=128))
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
