"""Writing predictions: OBJ meshes in the left camera frame, an ``lvs6d-predictions`` file, an overlay.

Layout of ``OUT`` (every file written atomically)::

    OUT/predictions.json                 lvs6d-predictions v1 (docs/evaluation.md), readable by lvs6d eval
    OUT/meshes/SCENE_IMID_K.obj          one mesh per object, metres, left camera frame (OpenCV)
    OUT/overlay.png | overlays/SCENE_IMID.png   the projected meshes over the left image
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lvs6d.atomic import atomic_write_bytes
from lvs6d.boxes3d import min_volume_box_axes
from lvs6d.dataset.bop_io import save_png
from lvs6d.dataset.predictions import PredFrame, Predictions, PredObject, save_predictions
from lvs6d.model.infer.detections import PredictedObject
from lvs6d.model.infer.predict import overlay


def obj_text(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """Wavefront OBJ of a triangle mesh: (V, 3) float vertices, (F, 3) int faces (0-based)."""
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    return ("# lvs6d predict: metres, left camera frame (OpenCV)\n" + "\n".join(lines) + "\n").encode()


def frame_objects(out_dir: Path, objects: list[PredictedObject], scene_id: int, im_id: int) -> list[PredObject]:
    """Write each object's mesh under ``out_dir/meshes`` and return the predictions-file records."""
    recs = []
    for k, o in enumerate(objects):
        mesh_path = None
        if len(o.faces):
            rel = f"meshes/{scene_id:06d}_{im_id:06d}_{k:03d}.obj"
            atomic_write_bytes(out_dir / rel, obj_text(o.vertices_m, o.faces))
            mesh_path = rel
        # Without a rotation, the box of the reconstruction is its smallest box, not its camera
        # AABB (a rotated object's AABB is up to twice its box; docs/evaluation.md).
        # A fitted box (lvs6d.model.infer.boxfit) is written as it is, extents and axes.
        R_box, size = None, None
        if o.R_cam_from_box is not None:
            R_box = tuple(float(x) for x in np.asarray(o.R_cam_from_box, float).ravel())
            size = tuple(float(x) for x in np.asarray(o.size_m, float))
        elif o.R_cam_from_obj is None and len(o.faces):
            R_box = tuple(float(x) for x in min_volume_box_axes(o.vertices_m).ravel())
        recs.append(PredObject(score=min(max(o.score, 0.0), 1.0), category=o.category,
                               center_m=tuple(float(x) for x in o.center_m), scale_m=float(o.scale_m),
                               R_cam_from_obj=(None if o.R_cam_from_obj is None
                                               else tuple(float(x) for x in o.R_cam_from_obj.ravel())),
                               mesh_path=mesh_path, latent=tuple(float(x) for x in o.latent), R_cam_from_box=R_box,
                               size_m=size))
    return recs


def write_pair_outputs(out_dir: str | Path, objects: list[PredictedObject], left_rgb: np.ndarray, K: np.ndarray, *,
                       method: str = "unipr", dataset: str = "", scene_id: int = 0, im_id: int = 0) -> Path:
    """Write the outputs of one pair; returns the predictions file."""
    out_dir = Path(out_dir)
    recs = frame_objects(out_dir, objects, scene_id, im_id)
    path = out_dir / "predictions.json"
    save_predictions(path, Predictions(method=method, dataset=dataset, split="",
                                       frames=(PredFrame(scene_id=scene_id, im_id=im_id, objects=tuple(recs)),)))
    save_png(out_dir / "overlay.png", overlay(left_rgb, objects, K))
    return path
