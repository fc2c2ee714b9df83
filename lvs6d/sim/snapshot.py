"""A picture of an exported MJCF scene from MuJoCo's offscreen renderer.

Headless machines need an OpenGL backend: set ``MUJOCO_GL=egl`` (GPU) or ``MUJOCO_GL=osmesa``
(software) before MuJoCo is imported; this module picks osmesa when nothing is set and there is
no display.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from lvs6d.optional import optional_import


def choose_gl_backend() -> str:
    """Set ``MUJOCO_GL=osmesa`` when unset and there is no display; return the backend in use.

    Must run before ``mujoco`` is first imported in the process.
    """
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "osmesa"
    return os.environ.get("MUJOCO_GL", "glfw")


def render_snapshot(xml_path: str | Path, width: int = 640, height: int = 480, settle_s: float = 0.0,
                    distance_m: float = 0.9, elevation_deg: float = -35.0, azimuth_deg: float = 135.0) -> np.ndarray:
    """(H, W, 3) uint8 RGB of the scene after ``settle_s`` seconds, free camera on the world origin."""
    choose_gl_backend()
    mujoco = optional_import("mujoco", purpose="a snapshot", package="MuJoCo", extra="sim", pip="mujoco")
    model = mujoco.MjModel.from_xml_path(str(xml_path))
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for _ in range(int(round(settle_s / model.opt.timestep))):
        mujoco.mj_step(model, data)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = (0.0, 0.0, 0.03)
    cam.distance, cam.elevation, cam.azimuth = distance_m, elevation_deg, azimuth_deg
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as e:  # no GL context: say which backends exist
        raise RuntimeError(f"MuJoCo offscreen rendering failed ({e}); set MUJOCO_GL=egl or osmesa "
                           "(needs libEGL or libOSMesa)") from e
    try:
        renderer.update_scene(data, camera=cam)
        return np.asarray(renderer.render(), np.uint8).copy()
    finally:
        renderer.close()
