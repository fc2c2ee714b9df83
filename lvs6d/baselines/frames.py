"""Frames of one dataset split, as a baseline reads them: camera, pose and ground truth.

A :class:`Frame` holds what every baseline needs about one left/right image pair; the images
themselves are read on demand so that iterating a split is cheap.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from lvs6d.dataset import files as F
from lvs6d.dataset import layout


@dataclass(frozen=True)
class Frame:
    """One stereo pair of a scene.

    Attributes
    ----------
    root : Path
        Dataset folder.
    split : str
        Split name ("train", "test", ...).
    scene_id, im_id : int
        BOP scene and image ids.
    K : (3, 3) float64
        Left intrinsics, pixels (shared by the rectified right view).
    baseline_m : float
        Stereo baseline, metres (right centre at +baseline along the left camera's x).
    R_cam_from_world : (3, 3) float64
        Rotation of the left camera pose (BOP ``cam_R_w2c``).
    t_cam_from_world_m : (3,) float64
        Translation of the left camera pose, metres (BOP ``cam_t_w2c`` / 1000).
    gt : tuple of lvs6d.dataset.records.Lvs6dEntry
        ``scene_gt_lvs6d.json`` entries of this image.
    gt_info : tuple of lvs6d.dataset.records.GtInfoEntry
        ``scene_gt_info.json`` entries of this image (left view), aligned with ``gt``.
    depth_scale : float
        Depth PNG value * depth_scale = mm.
    """

    root: Path
    split: str
    scene_id: int
    im_id: int
    K: np.ndarray
    baseline_m: float
    R_cam_from_world: np.ndarray
    t_cam_from_world_m: np.ndarray
    gt: tuple
    gt_info: tuple
    depth_scale: float

    @property
    def scene_path(self) -> Path:
        return layout.scene_dir(self.root, self.split, self.scene_id)

    def rgb(self, view: str = "left") -> np.ndarray:
        """(H, W, 3) uint8 sRGB image of ``view``."""
        return F.load_rgb(self.scene_path, self.im_id, view)

    def depth_m(self) -> np.ndarray:
        """(H, W) float64 ground-truth depth of the left view, metres (0 = no surface)."""
        return F.load_depth_m(self.scene_path, self.im_id, self.depth_scale, "left")

    def visible_gt(self, min_visib_px: int) -> list[tuple[int, object]]:
        """(gt_id, entry) of the ground-truth objects with at least ``min_visib_px`` visible pixels."""
        out = []
        for gt_id, (g, info) in enumerate(zip(self.gt, self.gt_info)):
            if info.px_count_visib >= min_visib_px:
                out.append((gt_id, g))
        return out


def scene_ids(root: Path, split: str) -> list[int]:
    """Ids of the complete scenes (with ``_DONE``) of ``split``, sorted."""
    return F.complete_scenes(root, split)


def iter_frames(root: str | Path, split: str, max_frames: int | None = None) -> Iterator[Frame]:
    """Yield the frames of ``split`` in (scene_id, im_id) order, at most ``max_frames``."""
    root = Path(root)
    baseline_m = F.load_camera_stereo(root).baseline_m
    n = 0
    for sid in scene_ids(root, split):
        sdir = layout.scene_dir(root, split, sid)
        cams = F.load_scene_camera(sdir, "left")
        gts = F.load_scene_gt_lvs6d(sdir)
        infos = F.load_scene_gt_info(sdir, "left")
        for im_id in sorted(cams):
            if max_frames is not None and n >= max_frames:
                return
            c = cams[im_id]
            yield Frame(root=root, split=split, scene_id=sid, im_id=im_id, K=c.K, baseline_m=baseline_m,
                        R_cam_from_world=c.R_w2c, t_cam_from_world_m=c.t_w2c_mm / 1000.0,
                        gt=gts.get(im_id, ()), gt_info=infos.get(im_id, ()), depth_scale=c.depth_scale)
            n += 1
