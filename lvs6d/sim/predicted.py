"""A SimScene from one frame of a predictions file (``lvs6d-predictions``, see
:mod:`lvs6d.dataset.predictions`) and the dataset camera pose of that frame.

Predicted meshes are in the left camera frame, metres; each becomes an object whose frame is
centred at ``center_m`` with the axes of ``R_cam_from_obj`` (camera axes when not predicted),
placed in the world with ``T_world_from_cam`` of the frame (``scene_camera.json``), or, with
no dataset given, with the table plane estimated from the predicted meshes
(:mod:`lvs6d.sim.table_plane`). Objects without a mesh are skipped.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lvs6d.dataset import files as F
from lvs6d.dataset import layout as L
from lvs6d.dataset.predictions import load_predictions
from lvs6d.sim.scene import SimObject, SimScene, SimTable, T_world_from_cam, table_from_info
from lvs6d.sim.table_plane import estimate_T_world_from_cam
from lvs6d.untrusted import check_name, path_under


def predicted_object(name: str, category: str, mesh_cam, center_m, R_cam_from_obj,
                     T_world_from_cam_: np.ndarray) -> SimObject:
    """One predicted object.

    mesh_cam : trimesh.Trimesh, metres, left camera frame.
    center_m : (3,) float, metres, left camera frame.
    R_cam_from_obj : (3, 3) float64 or None (identity: camera axes).
    T_world_from_cam_ : (4, 4) float64, metres.
    """
    import trimesh

    R = np.eye(3) if R_cam_from_obj is None else np.asarray(R_cam_from_obj, np.float64).reshape(3, 3)
    c = np.asarray(center_m, np.float64)
    v_obj = (np.asarray(mesh_cam.vertices, np.float64) - c) @ R          # (V, 3) = R^T (v - c)
    mesh = trimesh.Trimesh(vertices=v_obj, faces=np.asarray(mesh_cam.faces), process=False)
    vc = getattr(mesh_cam.visual, "vertex_colors", None)
    if vc is not None and len(vc) == len(v_obj):
        mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=np.asarray(vc, np.uint8))
    T_co = np.eye(4)
    T_co[:3, :3], T_co[:3, 3] = R, c
    return SimObject(name=name, category=category, mesh=mesh, T_world_from_obj=T_world_from_cam_ @ T_co)


def load_predicted_scene(pred_path: str | Path, dataset_root: str | Path, scene_id: int | None = None,
                         im_id: int | None = None, min_score: float = 0.0) -> SimScene:
    """The predicted objects of one frame (default: the first frame of the file)."""
    import trimesh


    preds = load_predictions(pred_path)
    frames = [f for f in preds.frames if (scene_id is None or f.scene_id == scene_id)
              and (im_id is None or f.im_id == im_id)]
    if not frames:
        raise ValueError(f"{pred_path}: no predicted frame for scene {scene_id}, image {im_id}")
    fr = frames[0]
    kept = [(k, o, trimesh.load(path_under(preds.base_dir, o.mesh_path, f"{pred_path}: mesh_path"),
                                force="mesh", process=False))
            for k, o in enumerate(fr.objects) if o.mesh_path is not None and o.score >= min_score]
    for k, o, _ in kept:  # the category names files and MJCF / URDF elements
        check_name(o.category, f"{pred_path}: frame object {k} category")
    if dataset_root is None:
        T_wc = estimate_T_world_from_cam([np.asarray(m.vertices, np.float64) for _, _, m in kept])
        table, pose = SimTable(), "estimated from the predicted meshes"
    else:
        sdir = L.scene_dir(Path(dataset_root), preds.split, fr.scene_id)
        T_wc = T_world_from_cam(F.load_scene_camera(sdir, "left")[int(fr.im_id)])
        has_info = F.scene_json_path(sdir, "scene_info").is_file()
        table = table_from_info(F.load_scene_info(sdir).to_json()) if has_info else SimTable()
        pose = "dataset camera pose"
    objs = [predicted_object(f"pred{k:02d}_{o.category}", o.category, mesh, o.center_m, o.R_cam_from_obj, T_wc)
            for k, o, mesh in kept]
    return SimScene(table=table, objects=tuple(objs),
                    source={"kind": "prediction", "predictions": str(pred_path), "method": preds.method,
                            "split": preds.split, "scene_id": fr.scene_id, "im_id": fr.im_id,
                            "camera_pose": pose})
