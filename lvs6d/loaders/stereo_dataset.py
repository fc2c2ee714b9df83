"""``StereoSceneDataset``: one stereo pair per item, with every object UniPR learns from.

The index is built from the scenes' ``scene_gt.json`` files only; images, masks, depth, stereo
ground truth (disparity, occlusion), camera-effect records and shape samples are read in
``__getitem__``. The object holds paths, small dataclasses and empty-at-start caches only (no
open file, no torch object), so it pickles into DataLoader workers; each worker then caches a
few scenes' JSON and the shape points it has used.

Every item is checked before it is served (:mod:`lvs6d.dataset.checks`): camera.json's and the
frame's K finite and invertible, each object's pose finite with a rotation, every image, depth
map and mask of camera.json's size (never silently resized to it); a ValueError names the file.

It is a map-style dataset (``__len__`` / ``__getitem__``) without subclassing
``torch.utils.data.Dataset``, so that importing this module does not import torch; DataLoader,
Subset and ConcatDataset accept it as is.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lvs6d.dataset.checks import finite_problem, intrinsics_problem, pose_problem, size_problem
from lvs6d.dataset.files import camera_effects_path, dataset_file, load_camera, scene_json_path
from lvs6d.dataset.layout import scene_dir
from lvs6d.dataset.reader import FrameRef, SceneRecords, bop_to_xyxy, list_frames, load_dataset_meta, load_scene_records
from lvs6d.dataset.shape_samples import load_shape_arrays, shape_path, shapes_dir
from lvs6d.loaders.collate import collate_stereo  # noqa: F401  (re-exported: the dataset's collate_fn)
from lvs6d.loaders.optional_torch import require_torch
from lvs6d.loaders.resize import resize_image, resize_K, resize_nearest, scale_boxes_xyxy

# Scenes whose JSON a worker keeps in memory (frames of a scene are usually read together).
SCENE_CACHE_SIZE = 8
# Where min_visible_px applies: the left view only, or both views (UniPR's converter).
VISIBLE_IN = ("left", "both")


@dataclass(frozen=True)
class ItemContents:
    """Which optional arrays an item carries (the item keys in :class:`StereoSceneDataset`).

    Attributes
    ----------
    with_masks : bool
        The visible masks of both views, ``objects["mask_left" / "mask_right"]``.
    with_depth : bool
        The depth of both views, ``depth_left`` / ``depth_right``.
    with_stereo_gt : bool
        The stereo ground truth of both views, ``disparity_left`` / ``_right`` and
        ``occlusion_left`` / ``_right``; the dataset must be rendered with
        ``output.stereo_gt=true``.
    with_camera_effects : bool
        The pair's ``scene_camera_effects.json`` record as plain data, ``camera_effects``; the
        dataset must be rendered with ``effects.enabled=true``.
    with_shape_points : bool
        Each object's posed surface points, ``objects["shape_points"]`` (needs ``shapes/``).
    """

    with_masks: bool = False
    with_depth: bool = False
    with_stereo_gt: bool = False
    with_camera_effects: bool = False
    with_shape_points: bool = True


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
        if resize is not None:
            if len(resize) != 2 or min(int(s) for s in resize) < 1:
                raise ValueError(f"resize must be (height_px, width_px) > 0, got {resize!r}")
            resize = (int(resize[0]), int(resize[1]))
        if min_visible_px < 0 or n_shape_points < 1:
            raise ValueError("min_visible_px >= 0 and n_shape_points >= 1 are required")
        if visible_in not in VISIBLE_IN:
            raise ValueError(f"visible_in must be one of {VISIBLE_IN}, got {visible_in!r}")
        contents = ItemContents() if contents is None else contents
        if not isinstance(contents, ItemContents):
            raise TypeError(f"contents must be an ItemContents, got {type(contents).__name__}")
        self.root = Path(root)
        self.split = str(split)
        self.resize = resize
        self.contents = contents
        self.min_visible_px = int(min_visible_px)
        self.visible_in = str(visible_in)
        self.n_shape_points = int(n_shape_points)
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

    def _frame_camera_K(self, rec: SceneRecords, im_id: int) -> np.ndarray:
        """The left view's K of one image, finite and invertible; ValueError naming the file."""
        cam = rec.camera(im_id, "left")
        where = f"{scene_json_path(rec.scene_dir, 'scene_camera', 'left')}: image {im_id}"
        if cam.cam_K is None:
            raise ValueError(f"{where}: no cam_K (intrinsics)")
        why = intrinsics_problem(cam.K)
        if why:
            raise ValueError(f"{where}: cam_K {why}")
        return cam.K

    def _check_objects(self, rec: SceneRecords, im_id: int, objs) -> None:
        """Every object's pose (centre, rotation) and size finite, the rotation a rotation;
        ValueError naming scene_gt_lvs6d.json."""
        where = f"{scene_json_path(rec.scene_dir, 'scene_gt_lvs6d')}: image {im_id}"
        for n in range(len(objs)):
            why = pose_problem(objs.R_cam_from_obj[n], objs.center_m[n], "R_cam_from_obj", "center_m")
            if why is None and finite_problem(objs.size_m[n], 3):
                why = f"size_m {finite_problem(objs.size_m[n], 3)}"
            if why is None and not (np.isfinite(objs.scale_m[n]) and objs.scale_m[n] > 0):
                why = f"scale_m {objs.scale_m[n]} must be a finite radius > 0"
            if why:
                raise ValueError(f"{where}: object {n} (obj_id {int(objs.obj_id[n])}): {why}")

    def _image(self, path, a: np.ndarray, what: str) -> np.ndarray:
        """``a`` read from ``path`` if it has camera.json's size (and for an RGB ``what``, 8-bit
        RGB); ValueError naming the file otherwise (never silently resized)."""
        why = size_problem(a.shape, self.meta.width_px, self.meta.height_px)
        if why is None and what == "rgb" and (a.ndim != 3 or a.shape[2] != 3 or a.dtype != np.uint8):
            why = f"expected an 8-bit RGB image, got shape {a.shape} {a.dtype}"
        if why:
            raise ValueError(f"{path}: {why}")
        return a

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
        rec = self._scene(ref.split, ref.scene_id)
        src_hw = (self.meta.height_px, self.meta.width_px)
        dst_hw = self.image_size_hw
        objs = rec.objects(ref.im_id)
        self._check_objects(rec, ref.im_id, objs)
        views = ("left",) if self.visible_in == "left" else ("left", "right")
        px = np.min([objs.px_count_visib[v] for v in views], axis=0)          # (N,) int64
        keep = np.flatnonzero(px >= self.min_visible_px)

        out = {"K": resize_K(self._frame_camera_K(rec, ref.im_id), src_hw, dst_hw),
               "baseline_m": np.float32(self.meta.baseline_m),
               "scene_id": np.int64(ref.scene_id), "im_id": np.int64(ref.im_id)}
        for view in ("left", "right"):
            rgb = self._image(rec.rgb_path(ref.im_id, view), rec.rgb(ref.im_id, view), "rgb")
            out[f"image_{view}"] = resize_image(rgb, dst_hw)
            if self.contents.with_depth:
                d = self._image(rec.depth_path(ref.im_id, view), rec.depth_m(ref.im_id, view), "depth")
                d = d.astype(np.float32)
                out[f"depth_{view}"] = resize_nearest(d, dst_hw)  # (h, w) metres
            if self.contents.with_stereo_gt:
                disp = rec.disparity_px(ref.im_id, self.meta.disparity_scale, view)  # (H, W) stored px
                occ = rec.occluded(ref.im_id, view)
                for name, a in (("disparity", disp), ("occlusion", occ)):
                    if a.shape != src_hw:
                        where = rec.disparity_path if name == "disparity" else rec.occlusion_path
                        raise ValueError(f"{where(ref.im_id, view)}: {name} map is {a.shape}, the "
                                         f"dataset's images are {src_hw} (camera.json)")
                # fx scales by dst_w / src_w (resize_K), and so does a disparity in pixels.
                sx = np.float32(dst_hw[1] / src_hw[1])
                out[f"disparity_{view}"] = resize_nearest(disp, dst_hw) * sx   # (h, w) resized px
                out[f"occlusion_{view}"] = resize_nearest(occ, dst_hw)         # (h, w) bool
        if self.contents.with_camera_effects:
            effects = rec.camera_effects(ref.im_id)
            if effects is None:
                raise FileNotFoundError(f"{rec.camera_effects_path()}: missing (with_camera_effects)")
            out["camera_effects"] = effects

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
            if self.contents.with_masks:
                masks = [resize_nearest(self._image(rec.mask_visib_path(ref.im_id, g, view),
                                                    rec.mask_visib(ref.im_id, g, view), "mask"), dst_hw)
                         for g in objs.gt_id[keep]]
                o[f"mask_{view}"] = np.stack(masks) if masks else np.zeros((0, *dst_hw), bool)
        o["visible_right"] = o["px_count_visib_right"] > 0
        if self.contents.with_shape_points:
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
            for key in (f"depth_{view}", f"disparity_{view}", f"occlusion_{view}"):
                if key in a:
                    item[key] = torch.from_numpy(np.ascontiguousarray(a[key]))[None]  # (1, H, W)
        if "camera_effects" in a:
            item["camera_effects"] = a["camera_effects"]  # plain JSON data
        objects = {}
        for k, v in a["objects"].items():
            t = torch.from_numpy(np.ascontiguousarray(v))
            objects[k] = t.float() if t.is_floating_point() else t  # geometry as float32
        item["objects"] = objects
        return item


def build_stereo_dataset(root, **kw) -> StereoSceneDataset:
    """A :class:`StereoSceneDataset` over ``root``; keyword arguments as its constructor's."""
    return StereoSceneDataset(root, **kw)
