"""MJCF (MuJoCo) writer: the table as a static box, every object a free body.

The table top is z = 0; each object body's frame is its object frame at ``T_world_from_obj``.
Collision geoms are the convex pieces (group 3, MuJoCo collides meshes as convex hulls, which
the pieces are); the visual mesh is a non-colliding geom (group 1). Mass and inertia are
explicit (``<inertial>``), so neither kind of geom contributes its own.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from lvs6d.sim.materials import Friction

TIMESTEP_S = 0.002   # 500 Hz; contacts stay stable with the implicitfast integrator
SCENE_FILE = "scene.xml"


def _f(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.ravel(values))


def quat_wxyz(R: np.ndarray) -> np.ndarray:
    """(4,) float64 unit quaternion (w, x, y, z) of a (3, 3) rotation matrix."""
    from scipy.spatial.transform import Rotation
    x, y, z, w = Rotation.from_matrix(np.asarray(R, np.float64)).as_quat()
    return np.array([w, x, y, z])


def mjcf_text(scene, assets, friction: Friction) -> str:
    """The MJCF document of ``scene`` (SimScene) with one BodyAssets per object, in order."""
    fr = _f([friction.sliding, friction.torsional, friction.rolling])
    t = scene.table
    yaw = np.deg2rad(t.yaw_deg)
    lines = [
        '<mujoco model="lvs6d_scene">',
        '  <compiler angle="radian" meshdir="." autolimits="true"/>',
        f'  <option timestep="{TIMESTEP_S}" integrator="implicitfast" cone="elliptic" gravity="0 0 -9.81"/>',
        f'  <default><geom friction="{fr}" condim="6" solref="0.01 1"/></default>',
        '  <visual><headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/></visual>',
        "  <asset>",
    ]
    for o, a in zip(scene.objects, assets):
        lines.append(f'    <mesh name="{o.name}_visual" file={quoteattr(a.visual_file)}/>')
        for k, c in enumerate(a.collision_files):
            lines.append(f'    <mesh name="{o.name}_col_{k:02d}" file={quoteattr(c)}/>')
    lines += ["  </asset>", "  <worldbody>",
              '    <light name="sun" pos="0 0 2" dir="0 0 -1" directional="true"/>',
              f'    <body name="table" pos="0 0 {-t.thickness_m / 2:.9g}" quat="{_f([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])}">',
              f'      <geom name="table" type="box" size="{_f([t.size_xy_m[0] / 2, t.size_xy_m[1] / 2, t.thickness_m / 2])}" '
              f'rgba="{_f(list(t.color_rgb) + [1.0])}"/>',
              "    </body>"]
    for o, a in zip(scene.objects, assets):
        T = o.T_world_from_obj
        inertia = a.inertia_kg_m2
        full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
        lines += [f'    <body name="{o.name}" pos="{_f(T[:3, 3])}" quat="{_f(quat_wxyz(T[:3, :3]))}">',
                  f'      <freejoint name="{o.name}_joint"/>',
                  f'      <inertial pos="{_f(a.com_m)}" mass="{a.mass_kg:.9g}" fullinertia="'
                  f'{_f(full)}"/>',
                  f'      <geom name="{o.name}_visual" type="mesh" mesh="{o.name}_visual" contype="0" conaffinity="0" '
                  f'group="1" rgba="{_f(a.rgba)}"/>']
        for k in range(len(a.collision_files)):
            lines.append(f'      <geom name="{o.name}_col_{k:02d}" type="mesh" mesh="{o.name}_col_{k:02d}" group="3" '
                         f'rgba="{_f(a.rgba[:3])} 0.5"/>')
        lines.append("    </body>")
    lines += ["  </worldbody>", "</mujoco>", ""]
    return "\n".join(lines)


def write_mjcf(out_dir: str | Path, scene, assets, friction: Friction) -> Path:
    """Write ``out_dir/scene.xml``; mesh files must already be in ``out_dir``."""
    path = Path(out_dir) / SCENE_FILE
    path.write_text(mjcf_text(scene, assets, friction))
    return path
