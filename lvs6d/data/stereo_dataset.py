"""``StereoSceneDataset``: one stereo pair per item, with every object UniPR learns from.

The index is built from the scenes' ``scene_gt.json`` files only; images, masks, depth and
shape samples are read in ``__getitem__``. The object holds paths, small dataclasses and
empty-at-start caches only (no open file, no torch object), so it pickles into DataLoader
workers; each worker then caches a few scenes' JSON and the shape points it has used.

It is a map-style dataset (``__len__`` / ``__getitem__``) without subclassing
``torch.utils.data.Dataset``, so that importing this module does not import torch; DataLoader,
Subset and ConcatDataset accept it as is.
"""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path

import numpy as np

from lvs6d.data.collate import collate_stereo  # noqa: F401  (re-exported: the dataset's collate_fn)
from lvs6d.data.optional_torch import require_torch
from lvs6d.data.resize import resize_image, resize_K, resize_nearest, scale_boxes_xyxy
from lvs6d.dataset.reader import (FrameRef, SceneRecords, bop_to_xyxy, list_frames, load_dataset_meta,
                                  load_scene_records)
from lvs6d.dataset.shape_samples import load_shape_arrays, shape_path, shapes_dir

# Scenes whose JSON a worker keeps in memory (frames of a scene are usually read together).
SCENE_CACHE_SIZE = 8
# Where min_visible_px applies: the left view only, or both views (UniPR's converter).
VISIBLE_IN = ("left", "both")


class StereoSceneDataset:
    """Stereo pairs of one split of an lvs6d dataset folder, as torch tensors.

    Parameters
    ----------
    root : path-like
        Dataset folder (``docs/format.md``).
    split : str
        Split folder, e.g. "train" or "test".
    resize : (height_px, width_px) or None
        Resize both views to this size; K, boxes, masks and depth follow. None keeps the size.
    with_masks : bool
        Add the visible masks of both views.
    with_depth : bool
        Add the depth of both views.
    min_visible_px : int
        Drop objects with fewer visible pixels (BOP ``px_count_visib``, at the stored
        resolution) in the view(s) ``visible_in`` names. UniPR drops objects under 200 pixels.
    visible_in : {"left", "both"}
        Where ``min_visible_px`` applies: the left view (the default: an object half out of the
        right image is kept, with its right box clipped or zero), or both views, which keeps
        the objects UniPR's data converter keeps from ``lvs6d export --format unipr``.
    with_shape_points : bool
        Add each object's surface points in its frame pose (needs ``shapes/``, ``lvs6d shapes``).
    n_shape_points : int
        Points per object: the first ``n_shape_points`` of the stored ``surface_points``, which
        are i.i.d. uniform on the surface, so the prefix is a uniform sample and items are
        deterministic.

    Notes
    -----
    Item ``i`` is a dict:

    - ``image_left``, ``image_right`` : (3, H, W) float32, RGB in [0, 1].
    - ``K`` : (3, 3) float32, pixels, OpenCV pixel centres, scaled to the resized images.
    - ``baseline_m`` : () float32, metres. ``scene_id``, ``im_id`` : () int64.
    - ``depth_left``, ``depth_right`` : (1, H, W) float32, metres, 0 = no surface (with_depth).
    - ``objects`` : dict of per-object tensors, N = objects kept, rows in ``scene_gt`` order:

      - ``gt_id`` (N,) int64 (GTID), ``obj_id`` (N,) int64, ``category_id`` (N,) int64
        (``categories.json``);
      - ``center_m`` (N, 3) float32, model origin, metres, left camera frame;
      - ``scale_m`` (N,) float32, bounding-sphere radius, metres;
      - ``R_cam_from_obj`` (N, 3, 3) float32; ``size_m`` (N, 3) float32, model AABB extents;
      - ``box_left_xyxy``, ``box_right_xyxy`` (N, 4) float32, visible-mask boxes in resized
        pixels, pixel-edge convention (pixel i covers [i, i + 1); a K projection u sits at
        u + 0.5); zeros where the object is not visible in that view;
      - ``visible_right`` (N,) bool, ``px_count_visib_left`` / ``_right`` (N,) int64,
        ``visib_fract_left`` / ``_right`` (N,) float32;
      - ``mask_left``, ``mask_right`` (N, H, W) bool, visible masks (with_masks);
      - ``shape_points`` (N, P, 3) float32, surface points in the spherical voxel space rotated
        by ``R_cam_from_obj`` (unit radius; ``* scale_m + center_m`` puts them in the left
        camera frame) (with_shape_points).
    """

    def __init__(self, root, *, split: str = "train", resize: tuple[int, int] | None = None,
                 with_masks: bool = False, with_depth: bool = False, min_visible_px: int = 200,
                 visible_in: str = "left", with_shape_points: bool = True,
                 n_shape_points: int = 2048) -> None:
        require_torch("StereoSceneDataset")  # fail here, not in a worker
        if resize is not None:
            if len(resize) != 2 or min(int(s) for s in resize) < 1:
                raise ValueError(f"resize must be (height_px, width_px) > 0, got {resize!r}")
            resize = (int(resize[0]), int(resize[1]))
        if min_visible_px < 0 or n_shape_points < 1:
            raise ValueError("min_visible_px >= 0 and n_shape_points >= 1 are required")
        if visible_in not in VISIBLE_IN:
            raise ValueError(f"visible_in must be one of {VISIBLE_IN}, got {visible_in!r}")
        self.root = Path(root)
        self.split = str(split)
        self.resize = resize
        self.with_masks = bool(with_masks)
        self.with_depth = bool(with_depth)
        self.min_visible_px = int(min_visible_px)
        self.visible_in = str(visible_in)
        self.with_shape_points = bool(with_shape_points)
        self.n_shape_points = int(n_shape_points)
        self.meta = load_dataset_meta(self.root)
        self._category_ids = self.meta.category_ids
        frames, obj_ids = list_frames(self.root, self.split)
        self.frames: tuple[FrameRef, ...] = tuple(frames)
        if self.with_shape_points:
            self._check_shapes(obj_ids)
        # Per-process caches, empty when pickled into a worker.
        self._scenes: OrderedDict = OrderedDict()
        self._points: dict[int, np.ndarray] = {}

    @property
    def image_size_hw(self) -> tuple[int, int]:
        """(H, W) of the items' images."""
        return self.resize or (self.meta.height_px, self.meta.width_px)

    def __len__(self) -> int:
        return len(self.frames)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_scenes"], state["_points"] = OrderedDict(), {}  # workers start with empty caches
        return state

    # -- files -------------------------------------------------------------------------------

    def _check_shapes(self, obj_ids) -> None:
        folder = shapes_dir(self.root)
        hint = (f"run `lvs6d shapes {self.root}` first, or pass with_shape_points=False")
        if not folder.is_dir():
            raise FileNotFoundError(f"{folder}: missing (StereoSceneDataset serves shape points "
                                    f"from shapes/obj_OBJID.npz); {hint}")
        missing = [shape_path(self.root, i) for i in sorted(obj_ids) if not shape_path(self.root, i).is_file()]
        if missing:
            more = f" and {len(missing) - 1} more" if len(missing) > 1 else ""
            raise FileNotFoundError(f"{missing[0]}: missing shape samples{more}; {hint}")

    def _scene(self, split: str, scene_id: int) -> SceneRecords:
        key = (split, scene_id)
        if key in self._scenes:
            self._scenes.move_to_end(key)
            return self._scenes[key]
        rec = load_scene_records(self.root, split, scene_id)
        self._scenes[key] = rec
        if len(self._scenes) > SCENE_CACHE_SIZE:
            self._scenes.popitem(last=False)
        return rec

    def _surface_points(self, obj_id: int) -> np.ndarray:
        """(P, 3) float32, the first P stored surface points, model spherical space."""
        if obj_id not in self._points:
            path = shape_path(self.root, obj_id)
            pts = load_shape_arrays(path, ("surface_points",))["surface_points"]  # this one key only
            if len(pts) < self.n_shape_points:
                raise ValueError(f"{path}: surface_points has shape {pts.shape}; need at least "
                                 f"n_shape_points={self.n_shape_points} rows of 3")
            self._points[obj_id] = np.ascontiguousarray(pts[:self.n_shape_points], np.float32)
        return self._points[obj_id]

    # -- items -------------------------------------------------------------------------------

    def frame(self, index: int) -> FrameRef:
        """Which (split, scene, im_id) item ``index`` is."""
        return self.frames[index]

    def item_arrays(self, index: int) -> dict:
        """Item ``index`` as NumPy arrays (same keys and layouts as the tensors, HWC images)."""
        ref = self.frames[index]
        rec = self._scene(ref.split, ref.scene_id)
        src_hw = (self.meta.height_px, self.meta.width_px)
        dst_hw = self.image_size_hw
        objs = rec.objects(ref.im_id)
        views = ("left",) if self.visible_in == "left" else ("left", "right")
        px = np.min([objs.px_count_visib[v] for v in views], axis=0)          # (N,) int64
        keep = np.flatnonzero(px >= self.min_visible_px)

        out = {"K": resize_K(rec.camera(ref.im_id, "left").K, src_hw, dst_hw),
               "baseline_m": np.float32(self.meta.baseline_m),
               "scene_id": np.int64(ref.scene_id), "im_id": np.int64(ref.im_id)}
        for view in ("left", "right"):
            out[f"image_{view}"] = resize_image(rec.rgb(ref.im_id, view), dst_hw)
            if self.with_depth:
                d = rec.depth_m(ref.im_id, view).astype(np.float32)
                out[f"depth_{view}"] = resize_nearest(d, dst_hw)  # (h, w) metres

        o = {"gt_id": objs.gt_id[keep], "obj_id": objs.obj_id[keep],
             "category_id": np.asarray([self._category_ids[objs.category[i]] for i in keep], np.int64),
             "center_m": objs.center_m[keep], "scale_m": objs.scale_m[keep],
             "R_cam_from_obj": objs.R_cam_from_obj[keep], "size_m": objs.size_m[keep]}
        for view in ("left", "right"):
            px = objs.px_count_visib[view][keep]
            boxes = scale_boxes_xyxy(bop_to_xyxy(objs.bbox_visib[view][keep]), src_hw, dst_hw)
            boxes[px == 0] = 0.0  # BOP's [-1, -1, -1, -1]: no visible pixel in this view
            o[f"box_{view}_xyxy"] = boxes
            o[f"px_count_visib_{view}"] = px
            o[f"visib_fract_{view}"] = objs.visib_fract[view][keep]
            if self.with_masks:
                masks = [resize_nearest(rec.mask_visib(ref.im_id, g, view), dst_hw)
                         for g in objs.gt_id[keep]]
                o[f"mask_{view}"] = np.stack(masks) if masks else np.zeros((0, *dst_hw), bool)
        o["visible_right"] = o["px_count_visib_right"] > 0
        if self.with_shape_points:
            P = self.n_shape_points
            pts = [self._surface_points(int(i)) for i in o["obj_id"]]
            canon = np.stack(pts) if pts else np.zeros((0, P, 3), np.float32)   # (N, P, 3)
            # p_cam-oriented = R @ p for each point: (N, P, 3) x (N, 3, 3)^T
            o["shape_points"] = np.einsum("npj,nij->npi", canon, o["R_cam_from_obj"].astype(np.float32))
        out["objects"] = o
        return out

    def __getitem__(self, index: int) -> dict:
        torch = require_torch("StereoSceneDataset")
        a = self.item_arrays(index)

        def image(x: np.ndarray):
            return torch.from_numpy(np.ascontiguousarray(x.transpose(2, 0, 1))).float().div_(255.0)  # (3, H, W)

        item = {"image_left": image(a["image_left"]), "image_right": image(a["image_right"]),
                "K": torch.from_numpy(a["K"]).float(),                                # (3, 3)
                "baseline_m": torch.tensor(float(a["baseline_m"]), dtype=torch.float32),
                "scene_id": torch.tensor(int(a["scene_id"]), dtype=torch.int64),
                "im_id": torch.tensor(int(a["im_id"]), dtype=torch.int64)}
        for view in ("left", "right"):
            if f"depth_{view}" in a:
                item[f"depth_{view}"] = torch.from_numpy(a[f"depth_{view}"])[None]  # (1, H, W)
        objects = {}
        for k, v in a["objects"].items():
            t = torch.from_numpy(np.ascontiguousarray(v))
            objects[k] = t.float() if t.is_floating_point() else t  # geometry as float32
        item["objects"] = objects
        return item


def build_stereo_dataset(root, **kw) -> StereoSceneDataset:
    """A :class:`StereoSceneDataset` over ``root``; keyword arguments as its constructor's."""
    return StereoSceneDataset(root, **kw)
