"""The typed reader of a dataset folder (``docs/format.md``): dataset meta, frame index, scenes.

Built on the paired load / save functions of :mod:`lvs6d.dataset.files` and the records of
:mod:`lvs6d.dataset.records`. :func:`load_dataset_meta` reads the dataset-level files;
:func:`list_frames` builds the (split, scene, im_id) index from ``scene_gt.json``;
:func:`load_scene_records` reads one scene's JSON files; :meth:`SceneRecords.objects` and
:meth:`SceneRecords.camera` turn one frame's entries into arrays. Every reader of this
package (the torch dataset, exports, eval, baselines, sim, commands) goes through here or
:mod:`lvs6d.dataset.files`, so they agree on every field.

Boxes: BOP's ``bbox_visib`` is [x, y, w, h] with w = x_max - x_min over pixel indices (a
one-pixel mask has w = 0). :func:`bop_to_xyxy` turns it into the *pixel-edge* convention of
COCO and torchvision, where pixel i covers [i, i + 1): xyxy = (x, y, x + w + 1, y + h + 1). A
camera-frame point projected with K (OpenCV: pixel i centred at u = i) lies at u + 0.5 in
these coordinates.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from lvs6d.dataset import files as F
from lvs6d.dataset import layout
from lvs6d.dataset.records import (
    CameraEntry,
    CameraInfo,
    Category,
    DatasetInfo,
    GtEntry,
    GtInfoEntry,
    Lvs6dEntry,
    ObjectInfo,
    StereoInfo,
)
from lvs6d.untrusted import check_name

VIEWS = layout.VIEWS


@dataclass(frozen=True)
class FrameRef:
    """One stereo pair of the dataset: ``SPLIT/SCENE`` folder and image id."""

    split: str
    scene_id: int
    im_id: int


@dataclass(frozen=True, eq=False)
class DatasetMeta:
    """Dataset-level files: camera, stereo rig, categories, objects.

    Attributes
    ----------
    width_px, height_px : int
        Image size of both views.
    baseline_m : float
        Stereo baseline, metres (right camera centre at +baseline along the left camera's x).
    depth_scale : float
        Depth PNG value * depth_scale = millimetres.
    categories : tuple of Category
        ``categories.json`` entries, in file order.
    objects : dict of int -> ObjectInfo
        ``objects.json`` keyed by int obj_id.
    created : str
        ``dataset_info.json`` "created" (UTC ISO-8601), "" if absent.
    disparity_scale : float or None
        Disparity PNG value / disparity_scale = pixels (``dataset_info.json``); None when the
        dataset has no stereo ground truth (rendered without ``output.stereo_gt``).
    """

    root: Path
    width_px: int
    height_px: int
    baseline_m: float
    depth_scale: float
    categories: tuple[Category, ...]
    objects: dict[int, ObjectInfo]
    created: str
    disparity_scale: float | None = None

    @property
    def category_ids(self) -> dict[str, int]:
        """Category name -> id (``categories.json``)."""
        return {c.name: int(c.id) for c in self.categories}


def load_dataset_meta(root: str | Path) -> DatasetMeta:
    """Read camera.json, camera_stereo.json, categories.json, objects.json (and dataset_info)."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: no such dataset folder")
    info = F.load_dataset_info(root) if F.dataset_file(root, "dataset_info").is_file() else None
    where = {kind: str(F.dataset_file(root, kind)) for kind in ("categories", "objects", "dataset_info")}
    return dataset_meta_from_records(root, F.load_camera(root), F.load_camera_stereo(root),
                                     F.load_categories(root), F.load_objects(root), info, where)


def dataset_meta_from_records(root: Path, cam: CameraInfo, stereo: StereoInfo, cats: tuple[Category, ...],
                              objects: dict[int, ObjectInfo], info: DatasetInfo | None,
                              where: Mapping[str, str]) -> DatasetMeta:
    """The :class:`DatasetMeta` of the dataset-level records (read from a folder, or from a shard
    set's meta file), checked; ``where`` names the place of "categories", "objects" and
    "dataset_info" in messages."""
    # Category names become file names downstream (exports): refuse any that is not a plain name.
    for c in cats:
        check_name(c.name, f"{where['categories']}: category name")
    for obj_id, o in objects.items():
        check_name(o.category, f"{where['objects']}: object {obj_id} category")
    created, disparity_scale = "", None
    if info is not None:
        created = str(info.created or "")
        if info.disparity_scale is not None:
            disparity_scale = float(info.disparity_scale)
            if not disparity_scale > 0:
                raise ValueError(f"{where['dataset_info']}: disparity_scale must be "
                                 f"> 0, got {info.disparity_scale!r}")
    return DatasetMeta(root=Path(root), width_px=cam.width_px, height_px=cam.height_px,
                       baseline_m=stereo.baseline_m, depth_scale=cam.depth_scale, categories=cats,
                       objects=objects, created=created, disparity_scale=disparity_scale)


def list_frames(root: str | Path, split: str) -> tuple[list[FrameRef], set[int]]:
    """The frame index of a split, from each scene's ``scene_gt.json`` alone.

    Returns
    -------
    frames : list of FrameRef
        Sorted by scene, then im_id.
    obj_ids : set of int
        Every obj_id annotated in those frames.
    """
    frames = []
    obj_ids: set[int] = set()
    for scene_id in F.complete_scenes(root, split):
        gt = F.load_scene_gt(layout.scene_dir(Path(root), split, scene_id))
        for im_id in sorted(gt):
            frames.append(FrameRef(split, scene_id, im_id))
            obj_ids.update(g.obj_id for g in gt[im_id])
    return frames, obj_ids


FrameCamera = CameraEntry  # one view's camera in one frame: .K, .R_w2c, .t_w2c_mm, .depth_scale


@dataclass(frozen=True, eq=False)
class FrameObjects:
    """Every annotated object of one frame, aligned with ``scene_gt.json`` (row n = GTID n).

    Attributes
    ----------
    gt_id : (N,) int64
        Index in the frame's ``scene_gt.json`` list (the GTID of mask file names).
    obj_id : (N,) int64
    category : tuple of str
        Category names.
    center_m : (N, 3) float64
        Model origin (AABB centre = bounding-sphere centre), metres, left camera frame.
    scale_m : (N,) float64
        Bounding-sphere radius, metres.
    R_cam_from_obj : (N, 3, 3) float64
        Model -> camera rotation (both cameras: the pair is rectified).
    size_m : (N, 3) float64
        Model AABB extents along its x, y, z, metres.
    t_m2c_mm : dict of view -> (N, 3) float64
        ``cam_t_m2c`` of each view, millimetres, that view's camera frame.
    bbox_visib : dict of view -> (N, 4) int64
        BOP [x, y, w, h] of the visible mask (w = x_max - x_min); [-1, -1, -1, -1] if invisible.
    px_count_visib : dict of view -> (N,) int64
        Visible pixels.
    visib_fract : dict of view -> (N,) float64
    """

    gt_id: np.ndarray
    obj_id: np.ndarray
    category: tuple
    center_m: np.ndarray
    scale_m: np.ndarray
    R_cam_from_obj: np.ndarray
    size_m: np.ndarray
    t_m2c_mm: dict
    bbox_visib: dict
    px_count_visib: dict
    visib_fract: dict

    def __len__(self) -> int:
        return len(self.gt_id)


def frame_objects(lv: Sequence[Lvs6dEntry], gt: Mapping[str, Sequence[GtEntry]],
                  info: Mapping[str, Sequence[GtInfoEntry]], where: str) -> FrameObjects:
    """One frame's objects as arrays, from its ``scene_gt_lvs6d`` entries and each view's
    ``scene_gt`` / ``scene_gt_info`` entries (aligned by position); ValueError naming ``where``
    when the lists differ in length."""
    n = len(lv)
    for view in VIEWS:
        if len(gt[view]) != n or len(info[view]) != n:
            raise ValueError(f"{where}: scene_gt / scene_gt_info / "
                             f"scene_gt_lvs6d lists differ in length ({view} view)")
    per_view: dict[str, dict[str, np.ndarray]] = {
        "t_m2c_mm": {v: np.asarray([g.cam_t_m2c_mm for g in gt[v]], np.float64).reshape(n, 3) for v in VIEWS},
        "bbox_visib": {v: np.asarray([g.bbox_visib for g in info[v]], np.int64).reshape(n, 4) for v in VIEWS},
        "px_count_visib": {v: np.asarray([g.px_count_visib for g in info[v]], np.int64).reshape(n) for v in VIEWS},
        "visib_fract": {v: np.asarray([g.visib_fract for g in info[v]], np.float64).reshape(n) for v in VIEWS},
    }
    return FrameObjects(
        gt_id=np.arange(n, dtype=np.int64),
        obj_id=np.asarray([e.obj_id for e in lv], np.int64).reshape(n),
        category=tuple(e.category for e in lv),
        center_m=np.asarray([e.center_m for e in lv], np.float64).reshape(n, 3),
        scale_m=np.asarray([e.scale_m for e in lv], np.float64).reshape(n),
        R_cam_from_obj=np.asarray([e.R_cam_from_obj for e in lv], np.float64).reshape(n, 3, 3),
        size_m=np.asarray([e.size_m for e in lv], np.float64).reshape(n, 3),
        **per_view)


def bop_to_xyxy(bbox_visib: np.ndarray) -> np.ndarray:
    """(N, 4) BOP [x, y, w, h] -> (N, 4) float64 xyxy, pixel-edge convention (module docstring)."""
    b = np.asarray(bbox_visib, np.float64).reshape(-1, 4)
    return np.stack([b[:, 0], b[:, 1], b[:, 0] + b[:, 2] + 1.0, b[:, 1] + b[:, 3] + 1.0], axis=1)


@dataclass(frozen=True, eq=False)
class SceneRecords:
    """The JSON files of one scene folder as typed records, keyed by view and int im_id."""

    split: str
    scene_id: int
    scene_dir: Path
    scene_camera: dict     # view -> im_id -> CameraEntry
    scene_gt: dict         # view -> im_id -> tuple of GtEntry
    scene_gt_info: dict    # view -> im_id -> tuple of GtInfoEntry
    scene_gt_lvs6d: dict   # im_id -> tuple of Lvs6dEntry (left camera frame)

    def camera(self, im_id: int, view: str = "left") -> CameraEntry:
        return self.scene_camera[view][int(im_id)]

    def objects(self, im_id: int) -> FrameObjects:
        im_id = int(im_id)
        return frame_objects(self.scene_gt_lvs6d[im_id], {v: self.scene_gt[v][im_id] for v in VIEWS},
                             {v: self.scene_gt_info[v][im_id] for v in VIEWS}, f"{self.scene_dir}: im_id {im_id}")

    def pair(self, im_id: int) -> FolderPair:
        """One stereo pair of the scene as a :class:`PairSource` (what the torch dataset reads)."""
        return FolderPair(self, int(im_id))

    def rgb(self, im_id: int, view: str = "left") -> np.ndarray:
        """(H, W, 3) uint8 sRGB image."""
        return F.load_rgb(self.scene_dir, im_id, view)

    def depth_m(self, im_id: int, view: str = "left") -> np.ndarray:
        """(H, W) float64 depth, metres (0 = no surface), with that view's depth_scale."""
        return F.load_depth_m(self.scene_dir, im_id, self.camera(im_id, view).depth_scale, view)

    def mask_visib(self, im_id: int, gt_id: int, view: str = "left") -> np.ndarray:
        """(H, W) bool visible mask of object ``gt_id``."""
        return F.load_mask(self.scene_dir, im_id, gt_id, view, visible=True)

    def disparity_px(self, im_id: int, disparity_scale: float, view: str = "left") -> np.ndarray:
        """(H, W) float32 disparity of ``view``, pixels (0 = no ground truth; output.stereo_gt)."""
        return F.load_disparity(self.scene_dir, im_id, disparity_scale, view)

    def occluded(self, im_id: int, view: str = "left") -> np.ndarray:
        """(H, W) bool: pixels of ``view`` whose point the other view does not see (output.stereo_gt)."""
        return F.load_occlusion(self.scene_dir, im_id, view)

    def camera_effects(self, im_id: int) -> dict | None:
        """``scene_camera_effects.json``'s record of one pair ({"left", "right", "rectification"}),
        or None when the scene has no such file (rendered without effects.enabled)."""
        path = self.camera_effects_path()
        if not path.is_file():
            return None
        records = F.load_camera_effects(self.scene_dir)
        if int(im_id) not in records:
            raise ValueError(f"{path}: no record for image {int(im_id)}")
        return records[int(im_id)]

    def camera_effects_path(self) -> Path:
        return F.camera_effects_path(self.scene_dir)

    def disparity_path(self, im_id: int, view: str) -> Path:
        return F.disparity_path(self.scene_dir, im_id, view)

    def occlusion_path(self, im_id: int, view: str) -> Path:
        return F.occlusion_path(self.scene_dir, im_id, view)

    def rgb_path(self, im_id: int, view: str) -> Path:
        return F.rgb_path(self.scene_dir, im_id, view)

    def depth_path(self, im_id: int, view: str) -> Path:
        return F.depth_path(self.scene_dir, im_id, view)

    def mask_visib_path(self, im_id: int, gt_id: int, view: str) -> Path:
        return F.mask_path(self.scene_dir, im_id, gt_id, view, visible=True)


class PairSource(Protocol):
    """One stereo pair's records and arrays, wherever they are stored: a scene folder
    (:class:`FolderPair`) or a shard (:class:`lvs6d.dataset.shards.ShardPair`). The torch
    datasets build their items from this interface alone (:mod:`lvs6d.loaders.items`), so both
    layouts give the same item for the same pair.

    ``where(kind, view, gt_id)`` names the file or member of ``kind`` ("scene_camera",
    "scene_gt_lvs6d", "rgb", "depth", "mask_visib", "disparity", "occlusion", "camera_effects")
    for messages. The arrays are those of :class:`SceneRecords`' methods of the same names.
    """

    scene_id: int
    im_id: int

    def camera(self, view: str = "left") -> CameraEntry: ...
    def objects(self) -> FrameObjects: ...
    def rgb(self, view: str = "left") -> np.ndarray: ...
    def depth_m(self, view: str = "left") -> np.ndarray: ...
    def mask_visib(self, gt_id: int, view: str = "left") -> np.ndarray: ...
    def disparity_px(self, disparity_scale: float, view: str = "left") -> np.ndarray: ...
    def occluded(self, view: str = "left") -> np.ndarray: ...
    def camera_effects(self) -> dict | None: ...
    def where(self, kind: str, view: str = "left", gt_id: int = 0) -> str: ...


class FolderPair:
    """One stereo pair of a scene folder (:class:`PairSource`): ``rec``'s records and files of ``im_id``."""

    def __init__(self, rec: SceneRecords, im_id: int) -> None:
        self.rec, self.scene_id, self.im_id = rec, rec.scene_id, int(im_id)

    def camera(self, view: str = "left") -> CameraEntry:
        return self.rec.camera(self.im_id, view)

    def objects(self) -> FrameObjects:
        return self.rec.objects(self.im_id)

    def rgb(self, view: str = "left") -> np.ndarray:
        return self.rec.rgb(self.im_id, view)

    def depth_m(self, view: str = "left") -> np.ndarray:
        return self.rec.depth_m(self.im_id, view)

    def mask_visib(self, gt_id: int, view: str = "left") -> np.ndarray:
        return self.rec.mask_visib(self.im_id, gt_id, view)

    def disparity_px(self, disparity_scale: float, view: str = "left") -> np.ndarray:
        return self.rec.disparity_px(self.im_id, disparity_scale, view)

    def occluded(self, view: str = "left") -> np.ndarray:
        return self.rec.occluded(self.im_id, view)

    def camera_effects(self) -> dict | None:
        return self.rec.camera_effects(self.im_id)

    def where(self, kind: str, view: str = "left", gt_id: int = 0) -> str:
        rec, im_id = self.rec, self.im_id
        if kind in ("scene_camera", "scene_gt_lvs6d"):
            return str(F.scene_json_path(rec.scene_dir, kind, view))
        paths = {"rgb": lambda: rec.rgb_path(im_id, view), "depth": lambda: rec.depth_path(im_id, view),
                 "mask_visib": lambda: rec.mask_visib_path(im_id, gt_id, view),
                 "disparity": lambda: rec.disparity_path(im_id, view),
                 "occlusion": lambda: rec.occlusion_path(im_id, view), "camera_effects": rec.camera_effects_path}
        return str(paths[kind]())


def load_scene_records(root: str | Path, split: str, scene_id: int) -> SceneRecords:
    """Read the JSON files of ``root/split/SCENE`` (both views)."""
    sdir = layout.scene_dir(Path(root), split, scene_id)
    return SceneRecords(split=split, scene_id=int(scene_id), scene_dir=sdir,
                        scene_camera={v: F.load_scene_camera(sdir, v) for v in VIEWS},
                        scene_gt={v: F.load_scene_gt(sdir, v) for v in VIEWS},
                        scene_gt_info={v: F.load_scene_gt_info(sdir, v) for v in VIEWS},
                        scene_gt_lvs6d=F.load_scene_gt_lvs6d(sdir))


def iter_frames(root: str | Path, split: str):
    """Yield (FrameRef, SceneRecords) for every frame of a split, one scene's JSON at a time."""
    for scene_id in F.complete_scenes(root, split):
        rec = load_scene_records(root, split, scene_id)
        for im_id in sorted(rec.scene_gt["left"]):
            yield FrameRef(split, scene_id, im_id), rec
