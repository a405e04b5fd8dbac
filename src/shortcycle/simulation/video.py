"""Offscreen video of a simulated run, replayed from its log (so that rendering does
not slow down or disturb the simulation)."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from shortcycle.simulation.environment import MUJOCO_GL_OFF, accepted_mujoco_gl, keep_log_off_disk

Array = NDArray[np.float64]


def renderer_available() -> tuple[bool, str]:
    """Whether offscreen rendering works here, and why not if it does not."""
    backend = os.environ.get("MUJOCO_GL", "").lower().strip()
    if backend in MUJOCO_GL_OFF or backend not in accepted_mujoco_gl():
        hint = "set MUJOCO_GL=egl or MUJOCO_GL=osmesa before starting"
        return False, f"{hint} (MUJOCO_GL={backend!r} draws nothing)"
    try:
        import mujoco

        keep_log_off_disk()
        model = mujoco.MjModel.from_xml_string(
            "<mujoco><worldbody><geom size='1 1 1' type='plane'/></worldbody></mujoco>"
        )
        renderer = mujoco.Renderer(model, 32, 32)
        renderer.close()
    except Exception as exc:  # any failure of PyOpenGL, EGL, OSMesa or GLFW means no renderer here
        return False, f"offscreen rendering failed ({type(exc).__name__}: {exc})"
    return True, ""


def render_video(
    model: object,
    qpos: Array,
    times: Array,
    path: Path,
    fps: float = 30.0,
    size: tuple[int, int] = (640, 480),
    overlay: Callable[[float], list[Any]] | None = None,
) -> int:
    """Render ``qpos`` rows (MuJoCo order) at ``times`` [s] into an MP4, following the pelvis,
    with the markers ``overlay`` gives for each frame's time drawn over the robot
    (:mod:`shortcycle.simulation.overlays`).

    Returns:
        The number of frames written.
    """
    import imageio.v2 as imageio
    import mujoco

    m = model
    assert isinstance(m, mujoco.MjModel)
    data = mujoco.MjData(m)
    m.vis.headlight.ambient[:] = 0.45
    m.vis.headlight.diffuse[:] = 0.6
    # A 1024-texel shadow map looks the same at 640 x 480 as MuJoCo's 4096 and renders in
    # two thirds of the time on a software renderer (98 against 158 ms a frame, measured).
    m.vis.quality.shadowsize = 1024
    renderer = mujoco.Renderer(m, size[1], size[0])
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.distance, camera.azimuth, camera.elevation = 3.2, 140.0, -15.0
    frames = 0
    writer = imageio.get_writer(str(path), fps=fps, codec="libx264", quality=7, macro_block_size=8)
    try:
        t_frame = times[0]
        for k in range(times.shape[0]):
            if times[k] + 1e-9 < t_frame:
                continue
            data.qpos[:] = qpos[k]
            mujoco.mj_kinematics(m, data)
            camera.lookat[:] = [data.qpos[0], data.qpos[1], 0.6]
            renderer.update_scene(data, camera)
            if overlay is not None:
                from shortcycle.simulation.overlays import draw_markers

                draw_markers(renderer.scene, overlay(float(times[k])))
            writer.append_data(renderer.render())
            frames += 1
            t_frame += 1.0 / fps
    finally:
        writer.close()
        renderer.close()
    return frames
