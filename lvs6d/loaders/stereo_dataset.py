"""``StereoSceneDataset``: one stereo pair per item, with every object UniPR learns from.

The index is built from the scenes' ``scene_gt.json`` files only; images, masks, depth, stereo
ground truth (disparity, occlusion), camera-effect records and shape samples are read in
``__getitem__``. The object holds paths, small dataclasses and empty-at-start caches only (no
open file, no torch object), so it pickles into DataLoader workers; each worker then caches a
few scenes' JSON and the shape points it has used.

Every item is checked before it is served (:mod:`lvs6d.dataset.checks`): camera.json's and the
frame's K finite and invertible, each object's pose finite with a rotation, every image, depth
map and mask of camera.json's size (never silently resized to it); a ValueError names the file.
The item itself is built by :mod:`lvs6d.loaders.items`, which the shard loader
(:mod:`lvs6d.loaders.shards`) shares, so both give the same item for the same pair.

It is a map-style dataset (``__len__`` / ``__getitem__``) without subclassing
``torch.utils.data.Dataset``, so that importing this module does not import torch; DataLoader,
Subset and ConcatDataset accept it as is.
"""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path

import numpy as np

from lvs6d.dataset.checks import intrinsics_problem
from lvs6d.dataset.files import camera_effects_path, dataset_file, load_camera
from lvs6d.dataset.layout import scene_dir
from lvs6d.dataset.reader import FrameRef, SceneRecords, list_frames, load_dataset_meta, load_scene_records
from lvs6d.dataset.shape_samples import load_shape_arrays, shape_path, shapes_dir
from lvs6d.loaders.collate import collate_stereo  # noqa: F401  (re-exported: the dataset's collate_fn)
from lvs6d.loaders.items import VISIBLE_IN, ItemBuilder, ItemContents, item_options, item_tensors
from lvs6d.loaders.optional_torch import require_torch

__all__ = ["VISIBLE_IN", "ItemContents", "StereoSceneDataset", "build_stereo_dataset"]

# Scenes whose JSON a worker keeps in memory (frames of a scene are usually read together).
SCENE_CACHE_SIZE = 8


class StereoSceneDataset:
    """Stereo pairs of one split of an lvs6d dataset folder, as torch tensors.

    Parameters
    ----------
    root : path-like
        Dataset folder (``docs/format.md``).
    split : str
        Split folder, e.g. "train" or "test".
    resize : (height_px, width_px) or None
        Resize both views to this size; K, boxes, masks, depth and the stereo ground truth
        follow. None keeps the size.
    contents : ItemContents or None
        The optional item contents (masks, depth, stereo ground truth, camera effects, shape
        points); None is ``ItemContents()``: shape points only.
    min_visible_px : int
        Drop objects with fewer visible pixels (BOP ``px_count_visib``, at the stored
        resolution) in the view(s) ``visible_in`` names. UniPR drops objects under 200 pixels.
    visible_in : {"left", "both"}
        Where ``min_visible_px`` applies: the left view (the default: an object half out of the
        right image is kept, with its right box clipped or zero), or both views, which keeps
        the objects UniPR's data converter keeps from ``lvs6d export --format unipr``.
    n_shape_points : int
        With ``contents.with_shape_points`` (needs ``shapes/``, ``lvs6d shapes``), points per
        object: the first ``n_shape_points`` of the stored ``surface_points``, which
        are i.i.d. uniform on the surface, so the prefix is a uniform sample and items are
        deterministic.

    Notes
    -----
    Item ``i`` is a dict:

    - ``image_left``, ``image_right`` : (3, H, W) float32, RGB in [0, 1].
    - ``K`` : (3, 3) float32, pixels, OpenCV pixel centres, scaled to the resized images.
    - ``baseline_m`` : () float32, metres. ``scene_id``, ``im_id`` : () int64.
    - ``depth_left``, ``depth_right`` : (1, H, W) float32, metres, 0 = no surface (with_depth).
    - ``disparity_left``, ``disparity_right`` : (1, H, W) float32, pixels *of the resized
      images*, 0 = no ground truth (with_stereo_gt). Disparity is a horizontal distance in
      pixels, so resizing scales it by W / W_stored (as fx scales): d = K[0, 0] * baseline_m /
      depth holds at every size. Resized with nearest neighbour, like depth (never averaged
      across an edge). Each view's own convention: a left pixel (u, v) matches the right pixel
      (u - d, v), a right pixel (u, v) the left (u + d, v).
    - ``occlusion_left``, ``occlusion_right`` : (1, H, W) bool, True where the pixel's surface
      point is not seen in the other view (with_stereo_gt), nearest neighbour when resized.
    - ``camera_effects`` : dict, the pair's ``scene_camera_effects.json`` record
      ``{"left", "right", "rectification"}`` as plain JSON data, in the stored image's pixels
      (not rescaled by ``resize``) (with_camera_effects).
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
                 contents: ItemContents | None = None, min_visible_px: int = 200,
                 visible_in: str = "left", n_shape_points: int = 2048) -> None:
        require_torch("StereoSceneDataset")  # fail here, not in a worker
        opts = item_options(resize, contents, min_visible_px, visible_in, n_shape_points)
        contents = opts.contents
        self.root = Path(root)
        self.split = str(split)
        self.resize = opts.resize
        self.contents = contents
        self.min_visible_px = opts.min_visible_px
        self.visible_in = opts.visible_in
        self.n_shape_points = opts.n_shape_points
        self.meta = load_dataset_meta(self.root)
        self._check_camera()
        self._category_ids = self.meta.category_ids
        frames, obj_ids = list_frames(self.root, self.split)
        self.frames: tuple[FrameRef, ...] = tuple(frames)
        if contents.with_shape_points:
            self._check_shapes(obj_ids)
        if contents.with_stereo_gt and self.meta.disparity_scale is None:
            raise FileNotFoundError(
                f"{dataset_file(self.root, 'dataset_info')}: no disparity_scale, so the dataset has no "
                "stereo ground truth (disparity/, occlusion/); render it with --set "
                "output.stereo_gt=true, or pass contents=ItemContents(with_stereo_gt=False)")
        if contents.with_camera_effects:
            self._check_camera_effects()
        self._builder = ItemBuilder(self.meta, opts, self._surface_points)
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

    def _check_camera(self) -> None:
        """camera.json's K finite and invertible, its image size and the baseline usable;
        ValueError naming the file."""
        path = dataset_file(self.root, "camera")
        why = intrinsics_problem(load_camera(self.root).K)
        if why:
            raise ValueError(f"{path}: K (fx, fy, cx, cy) {why}")
        if min(self.meta.width_px, self.meta.height_px) < 1:
            raise ValueError(f"{path}: width x height {self.meta.width_px} x {self.meta.height_px} must be at "
                             "least 1 x 1")
        b = self.meta.baseline_m
        if not (np.isfinite(b) and b > 0):
            raise ValueError(f"{dataset_file(self.root, 'camera_stereo')}: baseline_mm {b * 1000.0} must be a "
                             "finite distance > 0")

    def _check_shapes(self, obj_ids) -> None:
        folder = shapes_dir(self.root)
        hint = (f"run `lvs6d shapes {self.root}` first, or pass "
                "contents=ItemContents(with_shape_points=False)")
        if not folder.is_dir():
            raise FileNotFoundError(f"{folder}: missing (StereoSceneDataset serves shape points "
                                    f"from shapes/obj_OBJID.npz); {hint}")
        missing = [shape_path(self.root, i) for i in sorted(obj_ids) if not shape_path(self.root, i).is_file()]
        if missing:
            more = f" and {len(missing) - 1} more" if len(missing) > 1 else ""
            raise FileNotFoundError(f"{missing[0]}: missing shape samples{more}; {hint}")

    def _check_camera_effects(self) -> None:
        for split, scene_id in sorted({(f.split, f.scene_id) for f in self.frames}):
            path = camera_effects_path(scene_dir(self.root, split, scene_id))
            if not path.is_file():
                raise FileNotFoundError(
                    f"{path}: missing, so the scene has no camera-effect records; render the "
                    "dataset with --set effects.enabled=true, or pass "
                    "contents=ItemContents(with_camera_effects=False)")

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
        return self._builder.arrays(self._scene(ref.split, ref.scene_id).pair(ref.im_id))

    def __getitem__(self, index: int) -> dict:
        return item_tensors(self.item_arrays(index), "StereoSceneDataset")


def build_stereo_dataset(root, **kw) -> StereoSceneDataset:
    """A :class:`StereoSceneDataset` over ``root``; keyword arguments as its constructor's."""
    return StereoSceneDataset(root, **kw)
