"""One stereo pair's item: the code both torch datasets share (folder and shards).

:class:`~lvs6d.loaders.stereo_dataset.StereoSceneDataset` (a dataset folder) and
:class:`~lvs6d.loaders.shards.ShardStereoDataset` (a shard set, ``docs/format.md``, "Shards")
read a pair through the :class:`lvs6d.dataset.reader.PairSource` interface (its records,
images, masks, depth, stereo ground truth, camera effects) and turn it into an item here, so
the two give the same item for the same pair, array for array (tested).

:class:`ItemOptions` holds the item's options, checked once (:func:`item_options`);
:class:`ItemBuilder` builds the NumPy item (:meth:`ItemBuilder.arrays`); :func:`item_tensors`
turns it into the torch item. Every pair is checked before it is served
(:mod:`lvs6d.dataset.checks`): the frame's K finite and invertible, each object's pose finite with
a rotation, every image, depth map and mask of the dataset's size (never silently resized to
it); a ValueError names the file or shard member.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lvs6d.dataset.checks import finite_problem, intrinsics_problem, pose_problem, size_problem
from lvs6d.dataset.reader import DatasetMeta, FrameObjects, PairSource, bop_to_xyxy
from lvs6d.loaders.optional_torch import require_torch
from lvs6d.loaders.resize import resize_image, resize_K, resize_nearest, scale_boxes_xyxy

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


@dataclass(frozen=True)
class ItemOptions:
    """The options that shape an item, checked (:func:`item_options`)."""

    resize: tuple[int, int] | None
    contents: ItemContents
    min_visible_px: int
    visible_in: str
    n_shape_points: int


def item_options(resize, contents, min_visible_px, visible_in, n_shape_points) -> ItemOptions:
    """The torch datasets' item arguments checked and normalised; ValueError / TypeError naming the bad one."""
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
    return ItemOptions(resize=resize, contents=contents, min_visible_px=int(min_visible_px),
                       visible_in=str(visible_in), n_shape_points=int(n_shape_points))


class ItemBuilder:
    """Builds the items of one dataset's pairs: its meta (image size, baseline, categories,
    disparity scale), the item options and where the shape points come from.

    ``surface_points(obj_id)`` gives the (P, 3) float32 canonical surface points of a model,
    P = ``n_shape_points`` (only called with ``contents.with_shape_points``).
    """

    def __init__(self, meta: DatasetMeta, options: ItemOptions,
                 surface_points: Callable[[int], np.ndarray] | None = None) -> None:
        self.meta = meta
        self.options = options
        self.surface_points = surface_points
        self.category_ids = meta.category_ids

    @property
    def image_size_hw(self) -> tuple[int, int]:
        """(H, W) of the items' images."""
        return self.options.resize or (self.meta.height_px, self.meta.width_px)

    def frame_K(self, pair: PairSource) -> np.ndarray:
        """The left view's K of the pair, finite and invertible; ValueError naming the file."""
        cam = pair.camera("left")
        where = f"{pair.where('scene_camera', 'left')}: image {pair.im_id}"
        if cam.cam_K is None:
            raise ValueError(f"{where}: no cam_K (intrinsics)")
        why = intrinsics_problem(cam.K)
        if why:
            raise ValueError(f"{where}: cam_K {why}")
        return cam.K

    def check_objects(self, pair: PairSource, objs: FrameObjects) -> None:
        """Every object's pose (centre, rotation) and size finite, the rotation a rotation;
        ValueError naming scene_gt_lvs6d.json (or its shard member)."""
        where = f"{pair.where('scene_gt_lvs6d')}: image {pair.im_id}"
        for n in range(len(objs)):
            why = pose_problem(objs.R_cam_from_obj[n], objs.center_m[n], "R_cam_from_obj", "center_m")
            if why is None and finite_problem(objs.size_m[n], 3):
                why = f"size_m {finite_problem(objs.size_m[n], 3)}"
            if why is None and not (np.isfinite(objs.scale_m[n]) and objs.scale_m[n] > 0):
                why = f"scale_m {objs.scale_m[n]} must be a finite radius > 0"
            if why:
                raise ValueError(f"{where}: object {n} (obj_id {int(objs.obj_id[n])}): {why}")

    def image(self, where: str, a: np.ndarray, what: str) -> np.ndarray:
        """``a`` read from ``where`` if it has the dataset's size (and for an RGB ``what``,
        8-bit RGB); ValueError naming the file otherwise (never silently resized)."""
        why = size_problem(a.shape, self.meta.width_px, self.meta.height_px)
        if why is None and what == "rgb" and (a.ndim != 3 or a.shape[2] != 3 or a.dtype != np.uint8):
            why = f"expected an 8-bit RGB image, got shape {a.shape} {a.dtype}"
        if why:
            raise ValueError(f"{where}: {why}")
        return a

    def arrays(self, pair: PairSource) -> dict:
        """The pair's item as NumPy arrays (same keys and layouts as the tensors, HWC images)."""
        opts, contents, meta = self.options, self.options.contents, self.meta
        src_hw = (meta.height_px, meta.width_px)
        dst_hw = self.image_size_hw
        objs = pair.objects()
        self.check_objects(pair, objs)
        views = ("left",) if opts.visible_in == "left" else ("left", "right")
        px = np.min([objs.px_count_visib[v] for v in views], axis=0)          # (N,) int64
        keep = np.flatnonzero(px >= opts.min_visible_px)

        out = {"K": resize_K(self.frame_K(pair), src_hw, dst_hw),
               "baseline_m": np.float32(meta.baseline_m),
               "scene_id": np.int64(pair.scene_id), "im_id": np.int64(pair.im_id)}
        for view in ("left", "right"):
            out[f"image_{view}"] = resize_image(self.image(pair.where("rgb", view), pair.rgb(view), "rgb"), dst_hw)
            if contents.with_depth:
                d = self.image(pair.where("depth", view), pair.depth_m(view), "depth").astype(np.float32)
                out[f"depth_{view}"] = resize_nearest(d, dst_hw)  # (h, w) metres
            if contents.with_stereo_gt:
                assert meta.disparity_scale is not None  # the datasets refuse with_stereo_gt without it
                disp = pair.disparity_px(meta.disparity_scale, view)  # (H, W) stored px
                occ = pair.occluded(view)
                for name, a in (("disparity", disp), ("occlusion", occ)):
                    if a.shape != src_hw:
                        raise ValueError(f"{pair.where(name, view)}: {name} map is {a.shape}, the "
                                         f"dataset's images are {src_hw} (camera.json)")
                # fx scales by dst_w / src_w (resize_K), and so does a disparity in pixels.
                sx = np.float32(dst_hw[1] / src_hw[1])
                out[f"disparity_{view}"] = resize_nearest(disp, dst_hw) * sx   # (h, w) resized px
                out[f"occlusion_{view}"] = resize_nearest(occ, dst_hw)         # (h, w) bool
        if contents.with_camera_effects:
            effects = pair.camera_effects()
            if effects is None:
                raise FileNotFoundError(f"{pair.where('camera_effects')}: missing (with_camera_effects)")
            out["camera_effects"] = effects

        o = {"gt_id": objs.gt_id[keep], "obj_id": objs.obj_id[keep],
             "category_id": np.asarray([self.category_ids[objs.category[i]] for i in keep], np.int64),
             "center_m": objs.center_m[keep], "scale_m": objs.scale_m[keep],
             "R_cam_from_obj": objs.R_cam_from_obj[keep], "size_m": objs.size_m[keep]}
        for view in ("left", "right"):
            px = objs.px_count_visib[view][keep]
            boxes = scale_boxes_xyxy(bop_to_xyxy(objs.bbox_visib[view][keep]), src_hw, dst_hw)
            boxes[px == 0] = 0.0  # BOP's [-1, -1, -1, -1]: no visible pixel in this view
            o[f"box_{view}_xyxy"] = boxes
            o[f"px_count_visib_{view}"] = px
            o[f"visib_fract_{view}"] = objs.visib_fract[view][keep]
            if contents.with_masks:
                masks = [resize_nearest(self.image(pair.where("mask_visib", view, int(g)),
                                                   pair.mask_visib(int(g), view), "mask"), dst_hw)
                         for g in objs.gt_id[keep]]
                o[f"mask_{view}"] = np.stack(masks) if masks else np.zeros((0, *dst_hw), bool)
        o["visible_right"] = o["px_count_visib_right"] > 0
        if contents.with_shape_points:
            assert self.surface_points is not None
            P = opts.n_shape_points
            pts = [self.surface_points(int(i)) for i in o["obj_id"]]
            canon = np.stack(pts) if pts else np.zeros((0, P, 3), np.float32)   # (N, P, 3)
            # p_cam-oriented = R @ p for each point: (N, P, 3) x (N, 3, 3)^T
            o["shape_points"] = np.einsum("npj,nij->npi", canon, o["R_cam_from_obj"].astype(np.float32))
        out["objects"] = o
        return out


def item_tensors(a: dict, what: str = "StereoSceneDataset") -> dict:
    """The torch item of :meth:`ItemBuilder.arrays`' NumPy item (CHW float images in [0, 1],
    (1, H, W) maps, float32 geometry; ``docs/dataset_loading.md``)."""
    torch = require_torch(what)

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
