"""The simulation scene as pure data: a table box and rigid objects at their world poses.

World frame: the table top is the plane z = 0, z up, metres (``docs/format.md``, "Frames").
Meshes are in metres in the object's own frame (for a dataset model: BOP's model frame, origin
at the AABB centre).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lvs6d.dataset import files as F
from lvs6d.dataset import layout as L
from lvs6d.dataset.records import CameraEntry
from lvs6d.untrusted import check_name


@dataclass(frozen=True)
class SimTable:
    """The table: a box whose top face is z = 0.

    size_xy_m : (2,) float, metres, extents along the table's own x and y.
    thickness_m : float, metres.
    yaw_deg : float, degrees, rotation of the table about world z.
    color_rgb : (3,) float in [0, 1].
    """

    size_xy_m: tuple[float, float] = (1.0, 1.0)
    thickness_m: float = 0.03
    yaw_deg: float = 0.0
    color_rgb: tuple[float, float, float] = (0.55, 0.4, 0.3)


@dataclass(frozen=True)
class SimObject:
    """One rigid object.

    name : body name (unique in the scene).
    category : category name (density lookup).
    mesh : trimesh.Trimesh, metres, object frame; vertex colours kept when present.
    T_world_from_obj : (4, 4) float64, metres, world frame.
    obj_id : BOP obj_id, or -1 for a predicted mesh.
    """

    name: str
    category: str
    mesh: object
    T_world_from_obj: np.ndarray
    obj_id: int = -1


@dataclass(frozen=True)
class SimScene:
    """A table and its objects; ``source`` says where they came from (for the manifest)."""

    table: SimTable
    objects: tuple[SimObject, ...]
    source: dict = field(default_factory=dict)


def parse_scene_ref(ref: str) -> tuple[Path, str, int, int | None]:
    """Split ``DATASET/SPLIT/SCENE[:IMID]`` into (dataset root, split, scene_id, im_id or None)."""
    path, _, im = str(ref).partition(":")
    p = Path(path.rstrip("/"))
    if not p.name.isdigit():
        raise ValueError(f"{ref}: expected DATASET/SPLIT/SCENE[:IMID] with a numeric SCENE")
    return p.parent.parent, p.parent.name, int(p.name), (int(im) if im else None)


def table_from_info(info: dict) -> SimTable:
    """The table of a ``scene_info.json`` (its ``table`` entry)."""
    t = info.get("table", {})
    return SimTable(size_xy_m=tuple(float(v) for v in t.get("size_xy_m", (1.0, 1.0))),
                    thickness_m=float(t.get("thickness_m", 0.03)), yaw_deg=float(t.get("yaw_deg", 0.0)),
                    color_rgb=tuple(float(v) for v in t.get("color_rgb", (0.55, 0.4, 0.3))))


def T_world_from_cam(cam) -> np.ndarray:
    """(4, 4) float64, metres: the camera-to-world pose of one ``scene_camera.json`` entry
    (a :class:`lvs6d.dataset.records.CameraEntry`, or its JSON dict)."""
    if isinstance(cam, dict):
        cam = CameraEntry.from_json(cam, "scene_camera entry")
    return cam.T_world_from_cam()


def load_gt_scene(root: str | Path, split: str, scene_id: int, im_id: int | None = None) -> SimScene:
    """The ground-truth objects of one frame of a dataset scene.

    Poses come from ``scene_gt.json`` and ``scene_camera.json`` of ``im_id`` (default: the
    first image), composed into the world frame; the table from ``scene_info.json``.
    """

    root = Path(root)
    sdir = L.scene_dir(root, split, scene_id)
    gt = F.load_scene_gt(sdir, "left")
    cams = F.load_scene_camera(sdir, "left")
    info = F.load_scene_info(sdir)
    objects = F.load_objects(root)
    key = int(im_id) if im_id is not None else sorted(gt)[0]
    if key not in gt:
        raise ValueError(f"{sdir}: no image {key} in scene_gt.json")
    T_wc = T_world_from_cam(cams[key])
    objs, meshes = [], {}
    for gt_id, g in enumerate(gt[key]):
        oid = g.obj_id
        if oid not in meshes:
            meshes[oid] = F.load_model_m(root, oid).to_trimesh(colors=True)
        T_co = np.eye(4)
        T_co[:3, :3] = g.R_m2c
        T_co[:3, 3] = g.t_m2c_mm / 1000.0
        cat = check_name(objects[oid].category if oid in objects else "unknown",
                         f"{F.dataset_file(root, 'objects')}: object {oid} category")  # file and XML names
        objs.append(SimObject(name=f"obj{gt_id:02d}_{cat}_{oid:06d}", category=cat, mesh=meshes[oid],
                              T_world_from_obj=T_wc @ T_co, obj_id=oid))
    return SimScene(table=table_from_info(info.to_json()), objects=tuple(objs),
                    source={"kind": "gt", "dataset": str(root), "split": split, "scene_id": scene_id,
                            "im_id": int(key)})


def lift_objects(scene: SimScene, clearance_m: float) -> SimScene:
    """A copy whose every object's lowest world vertex sits at z = clearance_m (metres).

    Ground truth already has the lowest point at z = 0 up to rounding; the clearance keeps the
    first contact from starting in penetration.
    """
    objs = []
    for o in scene.objects:
        v = np.asarray(o.mesh.vertices) @ o.T_world_from_obj[:3, :3].T + o.T_world_from_obj[:3, 3]
        T = o.T_world_from_obj.copy()
        T[2, 3] += clearance_m - float(v[:, 2].min())
        objs.append(SimObject(o.name, o.category, o.mesh, T, o.obj_id))
    return SimScene(scene.table, tuple(objs), dict(scene.source, clearance_m=clearance_m))
