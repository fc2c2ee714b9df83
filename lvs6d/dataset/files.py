"""Paired ``load_*`` / ``save_*`` for every file kind of a dataset folder (``docs/format.md``).

The one place outside the writer's image queue that turns a dataset path into bytes or back:
paths come from :mod:`lvs6d.dataset.layout`, JSON entries are the typed records of
:mod:`lvs6d.dataset.records`, the bytes go through :mod:`lvs6d.dataset.bop_io` (atomic
writes). Per-scene files take the scene folder (``layout.scene_dir``) and a view ("left" /
"right"); their content is ``{im_id: entry}`` (scene_camera) or ``{im_id: (entry, ...)}`` in
GTID order, im_id as int. Models are read into metres (:class:`ModelM`); depth into metres
with the scene's ``depth_scale``; masks as bool. A missing or malformed file raises
:class:`FileNotFoundError` / :class:`ValueError` naming the file.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from lvs6d.dataset import bop_io, disparity_io
from lvs6d.dataset import layout as L
from lvs6d.dataset.records import (
    CameraEntry,
    CameraInfo,
    Category,
    DatasetInfo,
    GtEntry,
    GtInfoEntry,
    Lvs6dEntry,
    ModelInfo,
    ObjectInfo,
    SceneInfo,
    StereoInfo,
)
from lvs6d.mesh_visual import decode_visual, vertex_colors_srgb

# -- scene listing ----------------------------------------------------------------------------

# Top-level folders of a dataset that are never split folders (docs/format.md, layout).
NON_SPLIT_DIRS = ("models", "shapes", "splits")


def complete_scenes(root: str | Path, split: str) -> list[int]:
    """Sorted ids of the finished scenes (canonical six-digit name with ``_DONE``) of
    ``root/split``; temporary (``.NNNNNN.tmp-*``) and unfinished folders are left out.

    Raises FileNotFoundError when ``root/split`` is not a folder.
    """
    d = Path(root) / split
    if not d.is_dir():
        raise FileNotFoundError(f"{d}: no such split folder")
    return sorted(L.list_split(Path(root), split).done)


def split_folders(root: str | Path) -> list[str]:
    """Names of the top-level folders of ``root`` that hold scene folders (final or temporary),
    sorted; ``models``, ``shapes``, ``splits`` and dot-names are never split folders."""
    root = Path(root)
    out = []
    for d in sorted(root.iterdir()):
        if not d.is_dir() or d.name in NON_SPLIT_DIRS or d.name.startswith("."):
            continue
        if any(L.SCENE_NAME_RE.match(p.name) or L.TEMP_SCENE_RE.match(p.name) for p in d.iterdir()):
            out.append(d.name)
    return out


# -- per-scene JSON ---------------------------------------------------------------------------

def scene_json_path(scene_dir: Path, kind: str, view: str = "left") -> Path:
    """Path of a per-scene JSON file: ``kind`` is scene_camera, scene_gt, scene_gt_info (per
    view), scene_gt_lvs6d or scene_info (no view)."""
    if kind == "scene_gt_lvs6d":
        return Path(scene_dir) / L.SCENE_LVS6D
    if kind == "scene_info":
        return Path(scene_dir) / L.SCENE_INFO
    return Path(scene_dir) / L.SCENE_JSON[kind].format(sfx=L.suffix(view))


def _load_per_image(path: Path, entry_cls, many: bool) -> dict:
    data = bop_io.load_json(path)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected an object keyed by im_id, got {type(data).__name__}")
    out = {}
    for k, v in data.items():
        try:
            im_id = int(k)
        except ValueError:
            raise ValueError(f"{path}: key {k!r} is not an im_id") from None
        where = f"{path}: im_id {im_id}"
        if many:
            if not isinstance(v, list):
                raise ValueError(f"{where}: expected a list of entries")
            out[im_id] = tuple(entry_cls.from_json(e, f"{where} gt_id {n}") for n, e in enumerate(v))
        else:
            out[im_id] = entry_cls.from_json(v, where)
    return out


def _save_per_image(path: Path, entries: Mapping, many: bool) -> None:
    content = {str(int(k)): ([e.to_json() for e in v] if many else v.to_json()) for k, v in entries.items()}
    bop_io.save_json(path, content)


def load_scene_camera(scene_dir: Path, view: str = "left") -> dict[int, CameraEntry]:
    return _load_per_image(scene_json_path(scene_dir, "scene_camera", view), CameraEntry, False)


def save_scene_camera(scene_dir: Path, entries: Mapping[int, CameraEntry], view: str = "left") -> Path:
    path = scene_json_path(scene_dir, "scene_camera", view)
    _save_per_image(path, entries, False)
    return path


def load_scene_gt(scene_dir: Path, view: str = "left") -> dict[int, tuple[GtEntry, ...]]:
    return _load_per_image(scene_json_path(scene_dir, "scene_gt", view), GtEntry, True)


def save_scene_gt(scene_dir: Path, entries: Mapping[int, tuple[GtEntry, ...]], view: str = "left") -> Path:
    path = scene_json_path(scene_dir, "scene_gt", view)
    _save_per_image(path, entries, True)
    return path


def load_scene_gt_info(scene_dir: Path, view: str = "left") -> dict[int, tuple[GtInfoEntry, ...]]:
    return _load_per_image(scene_json_path(scene_dir, "scene_gt_info", view), GtInfoEntry, True)


def save_scene_gt_info(scene_dir: Path, entries: Mapping[int, tuple[GtInfoEntry, ...]],
                       view: str = "left") -> Path:
    path = scene_json_path(scene_dir, "scene_gt_info", view)
    _save_per_image(path, entries, True)
    return path


def load_scene_gt_lvs6d(scene_dir: Path) -> dict[int, tuple[Lvs6dEntry, ...]]:
    return _load_per_image(scene_json_path(scene_dir, "scene_gt_lvs6d"), Lvs6dEntry, True)


def save_scene_gt_lvs6d(scene_dir: Path, entries: Mapping[int, tuple[Lvs6dEntry, ...]]) -> Path:
    path = scene_json_path(scene_dir, "scene_gt_lvs6d")
    _save_per_image(path, entries, True)
    return path


def load_scene_info(scene_dir: Path) -> SceneInfo:
    path = scene_json_path(scene_dir, "scene_info")
    return SceneInfo.from_json(bop_io.load_json(path), str(path))


def save_scene_info(scene_dir: Path, info: SceneInfo) -> Path:
    path = scene_json_path(scene_dir, "scene_info")
    bop_io.save_json(path, info.to_json())
    return path


# -- dataset-level JSON -----------------------------------------------------------------------

def dataset_file(root: str | Path, kind: str) -> Path:
    """Path of a dataset-level file: dataset_info, camera, camera_stereo, categories, objects,
    models_info."""
    return Path(root) / L.DATASET_FILES[kind]


def _load_record(root: str | Path, kind: str, cls):
    path = dataset_file(root, kind)
    return cls.from_json(bop_io.load_json(path), str(path))


def _save_json(root: str | Path, kind: str, content) -> Path:
    path = dataset_file(root, kind)
    bop_io.save_json(path, content)
    return path


def load_dataset_info(root: str | Path) -> DatasetInfo:
    return _load_record(root, "dataset_info", DatasetInfo)


def save_dataset_info(root: str | Path, info: DatasetInfo) -> Path:
    return _save_json(root, "dataset_info", info.to_json())


def load_camera(root: str | Path) -> CameraInfo:
    return _load_record(root, "camera", CameraInfo)


def save_camera(root: str | Path, camera: CameraInfo) -> Path:
    return _save_json(root, "camera", camera.to_json())


def load_camera_stereo(root: str | Path) -> StereoInfo:
    return _load_record(root, "camera_stereo", StereoInfo)


def save_camera_stereo(root: str | Path, stereo: StereoInfo) -> Path:
    return _save_json(root, "camera_stereo", stereo.to_json())


def load_categories(root: str | Path) -> tuple[Category, ...]:
    """``categories.json`` in file order."""
    path = dataset_file(root, "categories")
    data = bop_io.load_json(path)
    if not isinstance(data, list):
        raise ValueError(f"{path}: expected a list of categories, got {type(data).__name__}")
    return tuple(Category.from_json(c, f"{path}: entry {n}") for n, c in enumerate(data))


def save_categories(root: str | Path, categories) -> Path:
    return _save_json(root, "categories", [c.to_json() for c in categories])


def _load_by_obj_id(path: Path, entry_cls) -> dict:
    data = bop_io.load_json(path)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected an object keyed by obj_id, got {type(data).__name__}")
    out = {}
    for k, v in data.items():
        try:
            obj_id = int(k)
        except ValueError:
            raise ValueError(f"{path}: key {k!r} is not an obj_id") from None
        out[obj_id] = entry_cls.from_json(v, f"{path}: object {obj_id}")
    return out


def load_objects(root: str | Path) -> dict[int, ObjectInfo]:
    """``objects.json`` keyed by int obj_id."""
    return _load_by_obj_id(dataset_file(root, "objects"), ObjectInfo)


def save_objects(root: str | Path, objects: Mapping[int, ObjectInfo]) -> Path:
    return _save_json(root, "objects", {str(int(k)): o.to_json() for k, o in objects.items()})


def load_models_info(root: str | Path) -> dict[int, ModelInfo]:
    """``models/models_info.json`` keyed by int obj_id (mm)."""
    return _load_by_obj_id(dataset_file(root, "models_info"), ModelInfo)


def save_models_info(root: str | Path, models_info: Mapping[int, ModelInfo]) -> Path:
    return _save_json(root, "models_info", {str(int(k)): m.to_json() for k, m in models_info.items()})


# -- models -----------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ModelM:
    """A dataset model (``models/obj_OBJID.ply``) in metres, model frame.

    vertices_m : (V, 3) float64, metres (stored mm * 1e-3).
    vertices_mm : (V, 3) float64, millimetres, as stored (BOP units).
    faces : (F, 3) int64 vertex indices.
    vertex_colors : (V, 4) uint8 sRGBA, or None when the PLY has no colours.
    """

    path: Path
    vertices_m: np.ndarray
    vertices_mm: np.ndarray
    faces: np.ndarray
    vertex_colors: np.ndarray | None

    def to_trimesh(self, colors: bool = False):
        """A trimesh.Trimesh in metres (no processing); with the vertex colours if ``colors``."""
        import trimesh

        m = trimesh.Trimesh(vertices=self.vertices_m, faces=self.faces, process=False, validate=False)
        if colors and self.vertex_colors is not None:
            m.visual = trimesh.visual.ColorVisuals(m, vertex_colors=self.vertex_colors)
        return m


def model_path(root: str | Path, obj_id: int) -> Path:
    return Path(root) / L.MODEL_TPL.format(obj_id=int(obj_id))


# File name of a model as MODEL_TPL writes it (six-digit obj_id).
_MODEL_NAME_RE = re.compile(r"obj_(\d{6})\.ply")


def list_model_files(root: str | Path) -> dict[int, Path]:
    """``{obj_id: path}`` of every ``models/obj_OBJID.ply`` of ``root``, by obj_id; other names
    (``models_info.json``, ...) are left out. Raises FileNotFoundError naming the folder when
    ``root`` has no ``models/`` folder."""
    folder = Path(root) / Path(L.MODEL_TPL).parent
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no models folder (is {root} a dataset folder?)")
    found = {int(m.group(1)): p for p in folder.iterdir() if (m := _MODEL_NAME_RE.fullmatch(p.name))}
    return dict(sorted(found.items()))


def load_model_m(root: str | Path, obj_id: int | None = None) -> ModelM:
    """Read ``models/obj_OBJID.ply`` of ``root`` (or the PLY at ``root`` when ``obj_id`` is None)
    into metres. Raises ValueError naming the file when it is unreadable, has no faces or has
    non-finite vertices; FileNotFoundError when it is missing."""
    path = Path(root) if obj_id is None else model_path(root, obj_id)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing model")
    m = bop_io.load_ply(path)
    import trimesh
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise ValueError(f"{path}: not a triangle mesh (no faces)")
    v_mm = np.asarray(m.vertices, np.float64)
    if not np.all(np.isfinite(v_mm)):
        raise ValueError(f"{path}: vertices are not finite")
    c = decode_visual(m).vertex_colors_srgba
    vc = c if c is not None and len(c) == len(v_mm) else None
    return ModelM(path=path, vertices_m=v_mm * 1e-3, vertices_mm=v_mm,
                  faces=np.asarray(m.faces, np.int64), vertex_colors=vc)


def mesh_vertex_colors(mesh) -> np.ndarray | None:
    """(V, 3) uint8 sRGB per-vertex colours of a trimesh: its vertex colours, or its texture
    sampled at each vertex's UV; None for a mesh without appearance (or an unsampleable texture).
    Decoded by :func:`lvs6d.mesh_visual.vertex_colors_srgb`."""
    return vertex_colors_srgb(mesh)


def save_model_m(root: str | Path, obj_id: int, vertices_m: np.ndarray, faces: np.ndarray,
                 vertex_colors: np.ndarray | None = None, normals: np.ndarray | None = None) -> Path:
    """Write ``models/obj_OBJID.ply``: (V, 3) vertices in metres stored as mm, (F, 3) faces,
    (V, 3|4) uint8 sRGB colours and (V, 3) unit normals when given."""
    path = model_path(root, obj_id)
    bop_io.save_ply_mm(path, np.asarray(vertices_m) * 1000.0, faces, vertex_colors, normals)
    return path


# -- images -----------------------------------------------------------------------------------

def rgb_path(scene_dir: Path, im_id: int, view: str = "left") -> Path:
    return Path(scene_dir) / L.RGB_TPL.format(sfx=L.suffix(view), im_id=int(im_id))


def depth_path(scene_dir: Path, im_id: int, view: str = "left") -> Path:
    return Path(scene_dir) / L.DEPTH_TPL.format(sfx=L.suffix(view), im_id=int(im_id))


def mask_path(scene_dir: Path, im_id: int, gt_id: int, view: str = "left", visible: bool = True) -> Path:
    """Visible (``mask_visib``) or amodal (``mask``) mask file of one object."""
    tpl = L.MASK_VISIB_TPL if visible else L.MASK_TPL
    return Path(scene_dir) / tpl.format(sfx=L.suffix(view), im_id=int(im_id), gt_id=int(gt_id))


def load_rgb(scene_dir: Path, im_id: int, view: str = "left") -> np.ndarray:
    """(H, W, 3) uint8 sRGB image of one view."""
    return bop_io.load_png(rgb_path(scene_dir, im_id, view))


def save_rgb(scene_dir: Path, im_id: int, rgb: np.ndarray, view: str = "left", compression: int = 1) -> Path:
    path = rgb_path(scene_dir, im_id, view)
    bop_io.save_png(path, rgb, compression)
    return path


def load_depth_m(scene_dir: Path, im_id: int, depth_scale: float, view: str = "left") -> np.ndarray:
    """(H, W) float64 depth along the optical axis, metres (0 = no surface); ``depth_scale`` is
    the scene_camera entry's (PNG value * depth_scale = mm)."""
    return bop_io.load_depth(depth_path(scene_dir, im_id, view), depth_scale)


def save_depth_m(scene_dir: Path, im_id: int, depth_m: np.ndarray, depth_scale: float,
                 view: str = "left", compression: int = 1) -> Path:
    path = depth_path(scene_dir, im_id, view)
    bop_io.save_depth(path, depth_m, depth_scale, compression)
    return path


def load_mask(scene_dir: Path, im_id: int, gt_id: int, view: str = "left", visible: bool = True) -> np.ndarray:
    """(H, W) bool mask of one object: visible (``mask_visib``) or amodal (``mask``)."""
    path = mask_path(scene_dir, im_id, gt_id, view, visible)
    return png_values_to_mask(bop_io.load_png(path), str(path))


def png_values_to_mask(values: np.ndarray, where: str) -> np.ndarray:
    """A mask PNG's pixels as an (H, W) bool mask; ValueError naming ``where`` unless single-channel."""
    if values.ndim != 2:
        raise ValueError(f"{where}: a mask must be a single-channel PNG, got shape {values.shape}")
    return values > 0


def save_mask(scene_dir: Path, im_id: int, gt_id: int, mask: np.ndarray, view: str = "left",
              visible: bool = True, compression: int = 1) -> Path:
    path = mask_path(scene_dir, im_id, gt_id, view, visible)
    bop_io.save_png(path, np.asarray(mask).astype(np.uint8) * 255, compression)
    return path


# -- stereo ground truth and camera effects (output.stereo_gt, effects.enabled) ---------------

def disparity_path(scene_dir: Path, im_id: int, view: str = "left") -> Path:
    return Path(scene_dir) / L.DISPARITY_TPL.format(sfx=L.suffix(view), im_id=int(im_id))


def occlusion_path(scene_dir: Path, im_id: int, view: str = "left") -> Path:
    return Path(scene_dir) / L.OCCLUSION_TPL.format(sfx=L.suffix(view), im_id=int(im_id))


def load_disparity(scene_dir: Path, im_id: int, disparity_scale: float, view: str = "left") -> np.ndarray:
    """(H, W) float32 disparity of one view, pixels (0 = no ground truth)."""
    return disparity_io.load_disparity(disparity_path(scene_dir, im_id, view), disparity_scale)


def save_disparity(scene_dir: Path, im_id: int, disparity_px: np.ndarray, disparity_scale: float,
                   view: str = "left", compression: int = 1) -> Path:
    path = disparity_path(scene_dir, im_id, view)
    disparity_io.save_disparity(path, disparity_px, disparity_scale, compression)
    return path


def load_occlusion(scene_dir: Path, im_id: int, view: str = "left") -> np.ndarray:
    """(H, W) bool: pixels of ``view`` whose point the other view does not see."""
    return disparity_io.load_occlusion(occlusion_path(scene_dir, im_id, view))


def save_occlusion(scene_dir: Path, im_id: int, occluded: np.ndarray, view: str = "left",
                   compression: int = 1) -> Path:
    path = occlusion_path(scene_dir, im_id, view)
    disparity_io.save_occlusion(path, occluded, compression)
    return path


def camera_effects_path(scene_dir: Path) -> Path:
    return Path(scene_dir) / L.SCENE_EFFECTS


def load_camera_effects(scene_dir: Path) -> dict[int, dict]:
    """``scene_camera_effects.json``: im_id -> {"left": ..., "right": ..., "rectification": ...}
    (:func:`lvs6d.render.camera_effects.sample_pair_effects`'s record)."""
    path = camera_effects_path(scene_dir)
    data = bop_io.load_json(path)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object of im_id -> record")
    out = {}
    for k, v in data.items():
        if not (isinstance(v, dict) and {"left", "right", "rectification"} <= set(v)):
            raise ValueError(f"{path}: image {k}: expected left, right and rectification records")
        try:
            out[int(k)] = v
        except ValueError:
            raise ValueError(f"{path}: key {k!r} is not an image id") from None
    return out


def save_camera_effects(scene_dir: Path, records: Mapping[int, dict]) -> Path:
    path = Path(scene_dir) / L.SCENE_EFFECTS
    bop_io.save_json(path, {str(k): v for k, v in records.items()})
    return path
