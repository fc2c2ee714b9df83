"""Annotation records of one frame, built from the scene and its ground truth (pure data).

All poses follow BOP: ``cam_R_m2c`` (9 floats, row-major) and ``cam_t_m2c`` (mm) take model
points to the camera frame; ``cam_R_w2c`` / ``cam_t_w2c`` take world points to the camera.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from lvs6d.catalogue.base import ObjectAsset
from lvs6d.scene.data import Scene
from lvs6d.scene.materials import asset_material
from lvs6d.scene.sampler import scene_entropy
from lvs6d.scene.transforms import invert


def _r9(R: np.ndarray) -> list[float]:
    return [float(x) for x in np.asarray(R).reshape(9)]


def _v(t: np.ndarray, scale: float = 1.0) -> list[float]:
    return [float(x) * scale for x in np.asarray(t).reshape(-1)]


def camera_record(scene: Scene, frame_index: int, view: str, depth_scale: float) -> dict:
    """One ``scene_camera.json`` entry: cam_K, depth_scale, cam_R_w2c, cam_t_w2c (mm)."""
    T_cam_from_world = invert(scene.frames[frame_index].T_world_from_cam(scene.rig, view))
    return {"cam_K": _r9(scene.rig.intrinsics.K), "depth_scale": float(depth_scale),
            "cam_R_w2c": _r9(T_cam_from_world[:3, :3]), "cam_t_w2c": _v(T_cam_from_world[:3, 3], 1000.0)}


def T_cam_from_objs(scene: Scene, frame_index: int, view: str) -> list[np.ndarray]:
    """(4, 4) float64 model -> camera (metres) of every object, in ``scene.objects`` order."""
    T_cam_from_world = invert(scene.frames[frame_index].T_world_from_cam(scene.rig, view))
    return [T_cam_from_world @ o.T_world_from_obj for o in scene.objects]


def gt_records(scene: Scene, frame_index: int, view: str) -> list[dict]:
    """``scene_gt.json`` entries of one image: obj_id, cam_R_m2c, cam_t_m2c (mm)."""
    return [{"obj_id": int(o.obj_id), "cam_R_m2c": _r9(T[:3, :3]), "cam_t_m2c": _v(T[:3, 3], 1000.0)}
            for o, T in zip(scene.objects, T_cam_from_objs(scene, frame_index, view))]


def gt_info_records(view_gt) -> list[dict]:
    """``scene_gt_info.json`` entries from a :class:`~lvs6d.render.groundtruth.ViewGroundTruth`."""
    return [g.to_bop() for g in view_gt.gt_info]


def lvs6d_records(scene: Scene, frame_index: int, assets: Mapping[int, ObjectAsset],
                  visib_left, visib_right) -> list[dict]:
    """``scene_gt_lvs6d.json`` entries (left camera frame), aligned with ``scene_gt.json``.

    center_m is the model origin (AABB centre) in the left camera, scale_m the bounding-sphere
    radius about it: UniPR's position and scale. material is how the object was shaded
    (:class:`lvs6d.scene.materials.MaterialSpec`; kind "asset": its asset's own roughness and
    metalness).
    """
    out = []
    for i, (o, T) in enumerate(zip(scene.objects, T_cam_from_objs(scene, frame_index, "left"))):
        a = assets[o.obj_id]
        material = o.material or asset_material(a.material.roughness, a.material.metallic)
        out.append({"obj_id": int(o.obj_id), "category": o.key.category, "instance": o.key.instance,
                    "center_m": _v(T[:3, 3]), "scale_m": a.sphere_radius_m,
                    "R_cam_from_obj": _r9(T[:3, :3]), "size_m": _v(a.size_m),
                    "visib_fract": float(visib_left[i]), "visib_fract_right": float(visib_right[i]),
                    "material": material.to_dict()})
    return out


def scene_info_record(scene: Scene, timings: Mapping[str, float], split: str) -> dict:
    """``scene_info.json``: the scene's seed, table, environment, lights, objects, timings.

    ``seed_sequence`` is the entropy the scene's random streams came from (split included).
    """
    d = scene.to_dict()
    return {"scene_index": scene.scene_index, "run_seed": scene.seed,
            "seed_sequence": scene_entropy(scene.seed, scene.scene_index, split),
            "table": d["table"], "environment": d["environment"], "lighting": d["lights"],
            "objects": d["objects"], "objects_dropped": scene.dropped, "frames": d["frames"],
            "rig": d["rig"], "timings_s": {k: round(float(v), 6) for k, v in timings.items()}}


def model_info_record(asset: ObjectAsset) -> dict:
    """``models_info.json`` entry (mm): diameter, min_x/y/z, size_x/y/z."""
    v_mm = np.asarray(asset.mesh.vertices) * 1000.0
    lo, hi = v_mm.min(0), v_mm.max(0)
    return {"diameter": model_diameter_mm(v_mm), "min_x": float(lo[0]), "min_y": float(lo[1]),
            "min_z": float(lo[2]), "size_x": float(hi[0] - lo[0]), "size_y": float(hi[1] - lo[1]),
            "size_z": float(hi[2] - lo[2])}


def model_diameter_mm(vertices_mm: np.ndarray) -> float:
    """Largest distance between two vertices (BOP's diameter), exact: it is attained on the hull."""
    from scipy.spatial import ConvexHull
    v = np.asarray(vertices_mm, np.float64)
    try:
        v = v[ConvexHull(v).vertices]
    except Exception:
        pass  # flat or degenerate point sets: use them all
    best = 0.0
    for start in range(0, len(v), 2048):  # chunked to bound memory
        d = np.linalg.norm(v[start:start + 2048, None, :] - v[None, :, :], axis=-1)
        best = max(best, float(d.max()))
    return best
