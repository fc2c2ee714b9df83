"""The oracle baseline: predictions copied from the ground truth.

Every visible ground-truth object (at least ``min_visib_px`` visible pixels, the evaluator's
default filter) becomes a prediction with score 1 and the exact centre, scale, box size and
rotation. Its shape is given as ``mesh_path``: the object's BOP model posed into the left
camera frame and converted to metres, written as a binary PLY under the predictions file's
mesh folder; without meshes, ``points_m``: the very surface samples the evaluator draws from
the model (``lvs6d.eval.ground_truth.ModelPoints`` at its default count and seed), so that
every metric of ``lvs6d eval`` at its defaults is exact on it (a test of the evaluator).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lvs6d.baselines.frames import Frame
from lvs6d.dataset.files import load_model_m
from lvs6d.dataset.predictions import PredObject, floats, point_rows
from lvs6d.eval.ground_truth import DEFAULT_N_POINTS, DEFAULT_SEED, ModelPoints


def posed_model_m(model_vertices_mm: np.ndarray, R_cam_from_obj: np.ndarray,
                  center_m: np.ndarray) -> np.ndarray:
    """Model vertices posed into the camera frame.

    Parameters
    ----------
    model_vertices_mm : (V, 3) float
        Vertices, millimetres, model frame.
    R_cam_from_obj : (3, 3) float64
    center_m : (3,) float64
        Model origin in the camera frame, metres.

    Returns
    -------
    (V, 3) float64, metres, left camera frame.
    """
    v_m = np.asarray(model_vertices_mm, np.float64) / 1000.0  # (V, 3) metres, model frame
    return v_m @ np.asarray(R_cam_from_obj, np.float64).T + np.asarray(center_m, np.float64)


def save_mesh_m(path: Path, vertices_m: np.ndarray, faces: np.ndarray) -> None:
    """Write a binary PLY of (V, 3) float64 metres and (F, 3) int faces."""
    import trimesh
    path.parent.mkdir(parents=True, exist_ok=True)
    m = trimesh.Trimesh(vertices=vertices_m, faces=faces, process=False)
    path.write_bytes(trimesh.exchange.ply.export_ply(m, encoding="binary", include_attributes=False))


class OracleBaseline:
    """Predictions equal to the ground truth.

    Parameters
    ----------
    min_visib_px : int
        Ground-truth objects with fewer visible pixels (``px_count_visib``) are left out, so
        that they are not false positives against an evaluator that filters them the same way.
    write_meshes : bool
        Write posed model meshes (``mesh_path``); otherwise give ``points_m``: the evaluator's
        surface samples of the model (not its vertices, which leave the faces between them
        uncovered: F@1cm 0.95 on large triangles), posed.
    """

    name = "oracle"

    def __init__(self, *, min_visib_px: int = 200, write_meshes: bool = True):
        self.min_visib_px = int(min_visib_px)
        self.write_meshes = bool(write_meshes)
        self._models: dict[tuple[Path, int], tuple[np.ndarray, np.ndarray]] = {}
        self._samples: dict[Path, object] = {}  # dataset root -> the evaluator's ModelPoints

    def _model(self, root: Path, obj_id: int) -> tuple[np.ndarray, np.ndarray]:
        """(V, 3) float64 mm vertices and (F, 3) faces of a model, cached."""
        key = (Path(root), int(obj_id))
        if key not in self._models:
            m = load_model_m(root, obj_id)
            self._models[key] = (m.vertices_mm, m.faces)
        return self._models[key]

    def _surface_samples_m(self, root: Path, obj_id: int) -> np.ndarray:
        """(N, 3) float64, metres, model frame: the evaluator's default samples of a model."""

        key = Path(root)
        if key not in self._samples:
            self._samples[key] = ModelPoints(key, DEFAULT_N_POINTS, DEFAULT_SEED)
        return self._samples[key].model_points_m(int(obj_id))

    def predict(self, frame: Frame, pred_dir: Path, mesh_subdir: str) -> list[PredObject]:
        """Predictions of one frame; meshes go to ``pred_dir / mesh_subdir``."""
        out = []
        for gt_id, g in frame.visible_gt(self.min_visib_px):
            R = np.asarray(g.R_cam_from_obj, np.float64).reshape(3, 3)
            c = np.asarray(g.center_m, np.float64)
            mesh_path, points = None, None
            if self.write_meshes:
                verts_mm, faces = self._model(frame.root, g.obj_id)
                rel = (f"{mesh_subdir}/{frame.scene_id:06d}_{frame.im_id:06d}_{gt_id:06d}.ply")
                save_mesh_m(Path(pred_dir) / rel, posed_model_m(verts_mm, R, c), faces)
                mesh_path = rel
            else:
                # (N, 3) metres, left camera: posed exactly as ModelPoints.posed_points_m does
                points = self._surface_samples_m(frame.root, g.obj_id) @ R.T + c
            out.append(PredObject(score=1.0, category=str(g.category), center_m=floats(c),
                                  scale_m=float(g.scale_m), size_m=floats(g.size_m),
                                  R_cam_from_obj=floats(R), mesh_path=mesh_path, points_m=point_rows(points)))
        return out


def build_oracle(min_visib_px: int = 200, write_meshes: bool = True) -> OracleBaseline:
    return OracleBaseline(min_visib_px=min_visib_px, write_meshes=write_meshes)
