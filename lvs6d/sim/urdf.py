"""URDF writer: one URDF ``<robot>`` holding the table and every object.

URDF has no free joints, so each object is its own root link in a separate ``<robot>`` file
(``objects/NAME.urdf``) placed by the loader, and ``scene.urdf`` holds the table alone; the
poses are listed in ``scene_urdf.json`` (``{name: {file, xyz, quat_xyzw}}``, metres, world
frame) for loaders such as PyBullet's ``loadURDF(file, xyz, quat_xyzw)``.
"""

from __future__ import annotations

import json
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from lvs6d.optional import optional_import
from lvs6d.sim.materials import Friction

SCENE_FILE = "scene.urdf"
POSES_FILE = "scene_urdf.json"


def _f(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.ravel(values))


def _contact(friction: Friction) -> str:
    return (f'    <contact><lateral_friction value="{friction.sliding:.6g}"/>'
            f'<rolling_friction value="{friction.rolling:.6g}"/>'
            f'<spinning_friction value="{friction.torsional:.6g}"/></contact>')


def table_urdf(table, friction: Friction) -> str:
    """A static (mass 0) box link whose top face is z = 0 once loaded at the origin."""
    sx, sy, th = table.size_xy_m[0], table.size_xy_m[1], table.thickness_m
    box = f'<geometry><box size="{_f([sx, sy, th])}"/></geometry>'
    origin = f'<origin xyz="0 0 {-th / 2:.9g}" rpy="0 0 {np.deg2rad(table.yaw_deg):.9g}"/>'
    return "\n".join([
        '<robot name="table">', '  <link name="table">', _contact(friction),
        '    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>',
        f'    <visual>{origin}{box}<material name="table"><color rgba="{_f(list(table.color_rgb) + [1])}"/>'
        "</material></visual>",
        f"    <collision>{origin}{box}</collision>", "  </link>", "</robot>", ""])


def object_urdf(name: str, assets, friction: Friction, mesh_prefix: str = "../") -> str:
    """One object link in its object frame; mesh paths are relative to ``objects/``."""
    inertia = assets.inertia_kg_m2
    lines = [f'<robot name="{name}">', f'  <link name="{name}">', _contact(friction),
             f'    <inertial><origin xyz="{_f(assets.com_m)}" rpy="0 0 0"/><mass value="{assets.mass_kg:.9g}"/>'
             f'<inertia ixx="{inertia[0, 0]:.9g}" ixy="{inertia[0, 1]:.9g}" ixz="{inertia[0, 2]:.9g}" iyy="{inertia[1, 1]:.9g}" '
             f'iyz="{inertia[1, 2]:.9g}" izz="{inertia[2, 2]:.9g}"/></inertial>',
             f'    <visual><geometry><mesh filename={quoteattr(mesh_prefix + assets.visual_file)}/></geometry>'
             f'<material name="{name}"><color rgba="{_f(assets.rgba)}"/></material></visual>']
    for c in assets.collision_files:
        lines.append(f'    <collision><geometry><mesh filename={quoteattr(mesh_prefix + c)}/></geometry></collision>')
    lines += ["  </link>", "</robot>", ""]
    return "\n".join(lines)


def write_urdf(out_dir: str | Path, scene, assets, friction: Friction) -> Path:
    """Write ``scene.urdf`` (table), ``objects/*.urdf`` and ``scene_urdf.json`` (poses)."""
    from scipy.spatial.transform import Rotation

    out = Path(out_dir)
    (out / "objects").mkdir(parents=True, exist_ok=True)
    path = out / SCENE_FILE
    path.write_text(table_urdf(scene.table, friction))
    poses = {}
    for o, a in zip(scene.objects, assets):
        rel = f"objects/{o.name}.urdf"
        (out / rel).write_text(object_urdf(o.name, a, friction))
        T = o.T_world_from_obj
        poses[o.name] = {"file": rel, "xyz": [float(v) for v in T[:3, 3]],
                         "quat_xyzw": [float(v) for v in Rotation.from_matrix(T[:3, :3]).as_quat()]}
    (out / POSES_FILE).write_text(json.dumps(poses, indent=1))
    return path


def load_in_pybullet(out_dir: str | Path, client=None) -> dict[str, int]:
    """Load an exported URDF scene into PyBullet (DIRECT mode when ``client`` is None).

    Returns {name: body unique id}; "table" for the table.
    """
    pb = optional_import("pybullet", purpose="loading URDF scenes", package="PyBullet", extra="sim",
                         pip="pybullet")
    out = Path(out_dir)
    cid = pb.connect(pb.DIRECT) if client is None else client
    ids = {"table": pb.loadURDF(str(out / SCENE_FILE), useFixedBase=True, physicsClientId=cid)}
    for name, p in json.loads((out / POSES_FILE).read_text()).items():
        ids[name] = pb.loadURDF(str(out / p["file"]), p["xyz"], p["quat_xyzw"], physicsClientId=cid)
    return ids
