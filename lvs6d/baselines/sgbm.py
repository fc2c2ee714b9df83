"""The stereo baseline: SGBM depth, points above the known table, 3D clusters, a box and a hull each.

No learning and no classifier. Per frame:

1. disparity from OpenCV SGBM on the rectified pair (:mod:`lvs6d.stereo_depth`),
   depth Z = fx * B / d, back-projected into the left camera frame;
2. points moved to the world with the given camera pose (``cam_R_w2c``, ``cam_t_w2c``): the
   table top is the known plane z = 0 ("camera pose given"; no plane fitting);
3. points between ``min_height_m`` and ``max_height_m`` above the table are kept, put on a
   voxel grid and split into 26-connected components (scipy.ndimage.label); components with
   fewer than ``min_cluster_px`` points are dropped;
4. per component, a world-up-aligned box: the minimal-area rectangle of the points' x, y
   (cv2.minAreaRect) and z from the table (0) to the highest point, since objects rest on
   the table and their lowest part is often unseen. ``R_cam_from_obj`` maps the box axes
   (rectangle edges, world up) into the camera; ``size_m`` are the box extents;
   ``center_m`` its centre; ``scale_m`` half the box diagonal (the box's bounding sphere);
   the mesh is the convex hull of the points and their drops onto the table (trimesh), in
   the left camera frame, metres;
5. score = n / (n + n_ref), n the component's point count and n_ref = 0.2 % of the image's
   pixels: monotone in size and comparable across frames and resolutions.

The category is "unknown", unless ``category_from_gt``: then each cluster takes the category
of the ground-truth object whose centre is nearest (an upper bound on classification, for
class-aware metrics only; it reads ground truth and is no real method).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lvs6d.baselines.frames import Frame
from lvs6d.baselines.oracle import save_mesh_m
from lvs6d.dataset.predictions import PredObject, floats
from lvs6d.stereo_depth import SgbmParams, backproject, depth_from_disparity, sgbm_disparity
from lvs6d.table_clusters import Cluster, hull_mesh_world, upright_box, voxel_clusters


def points_above_table(frame: Frame, depth_m: np.ndarray, min_height_m: float,
                       max_height_m: float) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) float64 metres between the two heights, and their (N, 2) pixels."""
    pts_cam, pix = backproject(depth_m, frame.K)  # (N, 3) metres, left camera
    # X_cam = R X_world + t  =>  X_world = R^T (X_cam - t); row vectors: (X - t) @ R
    pts_w = (pts_cam - frame.t_cam_from_world_m) @ frame.R_cam_from_world
    keep = (pts_w[:, 2] > min_height_m) & (pts_w[:, 2] < max_height_m)
    return pts_w[keep], pix[keep]



@dataclass
class SgbmBaseline:
    """SGBM stereo + above-table clustering (see the module docstring).

    Parameters
    ----------
    sgbm : SgbmParams
        Matcher parameters.
    min_height_m, max_height_m : float
        Points kept lie this far above the table top, metres (5 mm clears the table's depth
        noise at 1 m; 0.5 m is above any tabletop object).
    voxel_m : float
        Voxel side for the connected components, metres (1 cm: neighbouring objects a
        centimetre apart stay apart while one object's surface stays connected).
    min_cluster_px : int
        Smallest component kept, points (= left-image pixels).
    min_voxel_points : int
        Voxels with fewer points count as empty (3: a 1 cm voxel of a surface at 1 m holds
        about 6 points at 320 px wide, far more at 1920 px; stray matches hold 1 or 2).
    category_from_gt : bool
        Name each cluster after the nearest ground-truth centre (upper bound on classification).
    write_meshes : bool
        Write the convex hull meshes (``mesh_path``).
    """

    sgbm: SgbmParams = field(default_factory=SgbmParams)
    min_height_m: float = 0.005
    max_height_m: float = 0.5
    voxel_m: float = 0.01
    min_cluster_px: int = 100
    min_voxel_points: int = 3
    category_from_gt: bool = False
    write_meshes: bool = True
    name: str = "sgbm"

    def depth_m(self, frame: Frame) -> np.ndarray:
        """(H, W) float64 SGBM depth of the left view, metres; NaN where no match."""
        fx = float(frame.K[0, 0])
        disp = sgbm_disparity(frame.rgb("left"), frame.rgb("right"), fx, frame.baseline_m, self.sgbm)
        return depth_from_disparity(disp, fx, frame.baseline_m)

    def clusters(self, frame: Frame, depth_m: np.ndarray | None = None) -> list[Cluster]:
        """Above-table clusters of one frame, largest first (``depth_m`` computed if None)."""
        depth_m = self.depth_m(frame) if depth_m is None else depth_m
        pts, pix = points_above_table(frame, depth_m, self.min_height_m, self.max_height_m)
        return voxel_clusters(pts, pix, self.voxel_m, self.min_cluster_px, self.min_voxel_points)

    def _category(self, frame: Frame, center_cam_m: np.ndarray) -> str:
        if not self.category_from_gt or not frame.gt:
            return "unknown"
        c = np.array([g.center_m for g in frame.gt], np.float64)  # (G, 3) metres, left camera
        return str(frame.gt[int(np.argmin(np.linalg.norm(c - center_cam_m, axis=1)))].category)

    def predict(self, frame: Frame, pred_dir: Path, mesh_subdir: str) -> list[PredObject]:
        """Predictions of one frame; hull meshes go to ``pred_dir / mesh_subdir``."""
        R_cw, t_cw = frame.R_cam_from_world, frame.t_cam_from_world_m
        depth = self.depth_m(frame)
        n_ref = 0.002 * depth.size  # 0.2 % of the image, pixels
        out = []
        for k, cl in enumerate(self.clusters(frame, depth)):
            box = upright_box(cl.points_world_m)
            center_cam = R_cw @ box.center_world_m + t_cw
            mesh_path = None
            if self.write_meshes:
                hull = hull_mesh_world(cl.points_world_m)
                v_cam = np.asarray(hull.vertices) @ R_cw.T + t_cw  # (V, 3) metres, left camera
                mesh_path = f"{mesh_subdir}/{frame.scene_id:06d}_{frame.im_id:06d}_{k:06d}.ply"
                save_mesh_m(Path(pred_dir) / mesh_path, v_cam, np.asarray(hull.faces))
            n = len(cl.points_world_m)
            out.append(PredObject(
                score=float(n / (n + n_ref)), category=self._category(frame, center_cam),
                center_m=floats(center_cam), scale_m=0.5 * float(np.linalg.norm(box.size_m)),
                size_m=floats(box.size_m), R_cam_from_obj=floats(R_cw @ box.R_world_from_box),
                mesh_path=mesh_path))
        return out


def build_sgbm(category_from_gt: bool = False, write_meshes: bool = True, **kwargs) -> SgbmBaseline:
    return SgbmBaseline(category_from_gt=category_from_gt, write_meshes=write_meshes, **kwargs)
