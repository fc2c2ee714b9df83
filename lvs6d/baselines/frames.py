"""Frames of one dataset split, as a baseline reads them: camera, pose and ground truth.

A :class:`Frame` holds what every baseline needs about one left/right image pair; the images
themselves are read on demand so that iterating a split is cheap.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from lvs6d.dataset import layout
from lvs6d.dataset.bop_io import load_json, load_png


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
    gt : list of dict
        ``scene_gt_lvs6d.json`` entries of this image (read-only by convention).
    gt_info : list of dict
        ``scene_gt_info.json`` entries of this image, aligned with ``gt``.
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
    gt: list
    gt_info: list
    depth_scale: float

    @property
    def scene_path(self) -> Path:
        return layout.scene_dir(self.root, self.split, self.scene_id)

    def rgb(self, view: str = "left") -> np.ndarray:
        """(H, W, 3) uint8 sRGB image of ``view``."""
        sfx = layout.suffix(view)
        return load_png(self.scene_path / layout.RGB_TPL.format(sfx=sfx, im_id=self.im_id))

    def depth_m(self) -> np.ndarray:
        """(H, W) float64 ground-truth depth of the left view, metres (0 = no surface)."""
        from lvs6d.dataset.bop_io import load_depth
        return load_depth(self.scene_path / layout.DEPTH_TPL.format(sfx="", im_id=self.im_id),
                          self.depth_scale)

    def visible_gt(self, min_visib_px: int) -> list[tuple[int, dict]]:
        """(gt_id, entry) of the ground-truth objects with at least ``min_visib_px`` visible pixels."""
        out = []
        for gt_id, (g, info) in enumerate(zip(self.gt, self.gt_info)):
            if int(info.get("px_count_visib", 0)) >= min_visib_px:
                out.append((gt_id, g))
        return out


def scene_ids(root: Path, split: str) -> list[int]:
    """Ids of the complete scenes (with ``_DONE``) of ``split``, sorted."""
    d = Path(root) / split
    if not d.is_dir():
        raise FileNotFoundError(f"{d}: no such split folder")
    return sorted(int(p.name) for p in d.iterdir()
                  if p.is_dir() and p.name.isdigit() and (p / layout.DONE_FILE).is_file())


def iter_frames(root: str | Path, split: str, max_frames: int | None = None) -> Iterator[Frame]:
    """Yield the frames of ``split`` in (scene_id, im_id) order, at most ``max_frames``."""
    root = Path(root)
    baseline_m = float(load_json(root / layout.DATASET_FILES["camera_stereo"])["baseline_mm"]) / 1000.0
    n = 0
    for sid in scene_ids(root, split):
        sdir = layout.scene_dir(root, split, sid)
        cams = load_json(sdir / layout.SCENE_JSON["scene_camera"].format(sfx=""), keys_to_int=True)
        gts = load_json(sdir / layout.SCENE_LVS6D, keys_to_int=True)
        infos = load_json(sdir / layout.SCENE_JSON["scene_gt_info"].format(sfx=""), keys_to_int=True)
        for im_id in sorted(cams):
            if max_frames is not None and n >= max_frames:
                return
            c = cams[im_id]
            yield Frame(root=root, split=split, scene_id=sid, im_id=im_id,
                        K=np.asarray(c["cam_K"], np.float64).reshape(3, 3), baseline_m=baseline_m,
                        R_cam_from_world=np.asarray(c["cam_R_w2c"], np.float64).reshape(3, 3),
                        t_cam_from_world_m=np.asarray(c["cam_t_w2c"], np.float64) / 1000.0,
                        gt=list(gts.get(im_id, [])), gt_info=list(infos.get(im_id, [])),
                        depth_scale=float(c.get("depth_scale", 1.0)))
            n += 1
