"""Typed records of the JSON files of a dataset folder (``docs/format.md``), one class per entry kind.

Each record is a frozen dataclass whose field names carry the unit (``_mm``, ``_m``, ``_px``)
and whose ``from_json`` / ``to_json`` are the one place that knows the entry's keys. Flat
numeric lists are stored as tuples of numbers, exactly as written (so ``to_json`` gives back
the writer's bytes); properties give them as float64 arrays. ``from_json`` raises
:class:`ValueError` naming the file (``where``) and the field when a required key is missing
or malformed; fields the format marks optional, or that older / hand-made folders may leave
out, are ``None`` when absent and are then not written back.

Poses follow BOP: ``cam_R_m2c`` (row-major 3 x 3) and ``cam_t_m2c`` (mm) take model points to
the camera frame; ``cam_R_w2c`` / ``cam_t_w2c`` world points to the camera frame.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np

# Depth PNG value * depth_scale = mm. The writer always writes the field (output.depth_scale);
# a hand-made scene_camera entry without it falls back to the format's default, 0.1 mm.
DEFAULT_DEPTH_SCALE = 0.1


def _get(d, key: str, where: str):
    if not isinstance(d, dict):
        raise ValueError(f"{where}: expected a JSON object, got {type(d).__name__}")
    if key not in d:
        raise ValueError(f"{where}: missing field {key}")
    return d[key]


def _nums(d, key: str, where: str, n: int | None, cast=float) -> tuple:
    v = _get(d, key, where)
    try:
        out = tuple(cast(x) for x in v)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: field {key} is not a list of numbers") from None
    if n is not None and len(out) != n:
        raise ValueError(f"{where}: field {key} has {len(out)} numbers, expected {n}")
    return out


def _opt(d, key: str, cast):
    v = d.get(key) if isinstance(d, dict) else None
    return None if v is None else cast(v)


def _opt_nums(d, key: str, where: str, n: int | None, cast=float) -> tuple | None:
    return _nums(d, key, where, n, cast) if isinstance(d, dict) and d.get(key) is not None else None


def _num(d, key: str, where: str, cast=float):
    v = _get(d, key, where)
    try:
        return cast(v)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: field {key} is not a number ({v!r})") from None


def _json_value(v):
    return list(v) if isinstance(v, tuple) else v


@dataclass(frozen=True)
class _Record:
    """``to_json``: every field under its JSON key (``_KEYS`` renames), ``None`` left out unless
    the field is in ``_NULLABLE`` (a null the format defines)."""

    _KEYS: ClassVar[dict[str, str]] = {}
    _NULLABLE: ClassVar[frozenset[str]] = frozenset()

    def to_json(self) -> dict:
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None and f.name not in self._NULLABLE:
                continue
            out[self._KEYS.get(f.name, f.name)] = _json_value(v)
        return out


# -- per-scene files --------------------------------------------------------------------------

@dataclass(frozen=True)
class CameraEntry(_Record):
    """One ``scene_camera{sfx}.json`` entry (one view of one image).

    cam_R_w2c : 9 floats, row-major world -> camera rotation.
    cam_t_w2c_mm : 3 floats, world -> camera translation, mm (JSON key ``cam_t_w2c``).
    depth_scale : depth PNG value * depth_scale = mm.
    cam_K : 9 floats, row-major intrinsics, pixels (OpenCV pixel centres); the writer always
        writes it, a hand-made pose-only entry may leave it out (None).
    """

    cam_R_w2c: tuple
    cam_t_w2c_mm: tuple
    depth_scale: float
    cam_K: tuple | None = None
    _KEYS = {"cam_t_w2c_mm": "cam_t_w2c"}

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 intrinsics, pixels."""
        if self.cam_K is None:
            raise ValueError("scene_camera entry without cam_K: no intrinsics")
        return np.asarray(self.cam_K, np.float64).reshape(3, 3)

    @property
    def R_w2c(self) -> np.ndarray:
        """(3, 3) float64 world -> camera rotation."""
        return np.asarray(self.cam_R_w2c, np.float64).reshape(3, 3)

    @property
    def t_w2c_mm(self) -> np.ndarray:
        """(3,) float64 world -> camera translation, mm."""
        return np.asarray(self.cam_t_w2c_mm, np.float64).reshape(3)

    def T_world_from_cam(self) -> np.ndarray:
        """(4, 4) float64, metres: the camera-to-world pose (the inverse of R_w2c, t_w2c)."""
        R, t = self.R_w2c, self.t_w2c_mm / 1000.0  # mm -> m
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R.T, -R.T @ t
        return T

    @classmethod
    def from_json(cls, d, where: str) -> "CameraEntry":
        ds = d.get("depth_scale") if isinstance(d, dict) else None
        return cls(cam_K=_opt_nums(d, "cam_K", where, 9), cam_R_w2c=_nums(d, "cam_R_w2c", where, 9),
                   cam_t_w2c_mm=_nums(d, "cam_t_w2c", where, 3),
                   depth_scale=DEFAULT_DEPTH_SCALE if ds is None else float(ds))


@dataclass(frozen=True)
class GtEntry(_Record):
    """One ``scene_gt{sfx}.json`` entry (one object in one view).

    obj_id : model id. cam_R_m2c : 9 floats, row-major model -> camera rotation.
    cam_t_m2c_mm : 3 floats, model -> camera translation, mm (JSON key ``cam_t_m2c``).
    """

    obj_id: int
    cam_R_m2c: tuple
    cam_t_m2c_mm: tuple
    _KEYS = {"cam_t_m2c_mm": "cam_t_m2c"}

    @property
    def R_m2c(self) -> np.ndarray:
        """(3, 3) float64 model -> camera rotation."""
        return np.asarray(self.cam_R_m2c, np.float64).reshape(3, 3)

    @property
    def t_m2c_mm(self) -> np.ndarray:
        """(3,) float64 model -> camera translation, mm."""
        return np.asarray(self.cam_t_m2c_mm, np.float64).reshape(3)

    @classmethod
    def from_json(cls, d, where: str) -> "GtEntry":
        return cls(obj_id=_num(d, "obj_id", where, int), cam_R_m2c=_nums(d, "cam_R_m2c", where, 9),
                   cam_t_m2c_mm=_nums(d, "cam_t_m2c", where, 3))


@dataclass(frozen=True)
class GtInfoEntry(_Record):
    """One ``scene_gt_info{sfx}.json`` entry (BOP): boxes [x, y, w, h] in pixels with
    w = x_max - x_min, [-1, -1, -1, -1] when empty; pixel counts; visible fraction.
    Only ``px_count_visib`` is required (hand-made folders may carry no more)."""

    px_count_visib: int
    bbox_obj: tuple | None = None
    bbox_visib: tuple | None = None
    px_count_all: int | None = None
    px_count_valid: int | None = None
    visib_fract: float | None = None

    @classmethod
    def from_json(cls, d, where: str) -> "GtInfoEntry":
        return cls(px_count_visib=_num(d, "px_count_visib", where, int),
                   bbox_obj=_opt_nums(d, "bbox_obj", where, 4, int),
                   bbox_visib=_opt_nums(d, "bbox_visib", where, 4, int),
                   px_count_all=_opt(d, "px_count_all", int), px_count_valid=_opt(d, "px_count_valid", int),
                   visib_fract=_opt(d, "visib_fract", float))


def _material(d, where: str) -> dict | None:
    """The ``material`` record of an entry, checked (None when absent)."""
    m = d.get("material") if isinstance(d, dict) else None
    if m is None:
        return None
    if not isinstance(m, dict) or not isinstance(m.get("kind"), str):
        raise ValueError(f"{where}: material: expected an object with a 'kind', got {m!r}")
    return m


@dataclass(frozen=True)
class Lvs6dEntry(_Record):
    """One ``scene_gt_lvs6d.json`` entry (left camera frame, metres), aligned with ``scene_gt``.

    center_m : 3 floats, model origin (AABB centre) in the left camera, metres.
    scale_m : bounding-sphere radius, metres. size_m : 3 floats, AABB extents, metres.
    R_cam_from_obj : 9 floats, row-major model -> camera rotation.
    visib_fract, visib_fract_right : visible fraction in each view (None if absent).
    material : how the object was shaded, the record of
        :meth:`lvs6d.scene.materials.MaterialSpec.to_dict` (kind, ior, roughness, ...), as read;
        None in a dataset written before materials were recorded.
    """

    obj_id: int
    category: str
    center_m: tuple
    scale_m: float
    R_cam_from_obj: tuple
    size_m: tuple
    instance: str | None = None
    visib_fract: float | None = None
    visib_fract_right: float | None = None
    material: dict | None = None

    @property
    def R(self) -> np.ndarray:
        """(3, 3) float64 model -> camera rotation."""
        return np.asarray(self.R_cam_from_obj, np.float64).reshape(3, 3)

    @classmethod
    def from_json(cls, d, where: str) -> "Lvs6dEntry":
        return cls(obj_id=_num(d, "obj_id", where, int), category=str(_get(d, "category", where)),
                   center_m=_nums(d, "center_m", where, 3), scale_m=_num(d, "scale_m", where),
                   R_cam_from_obj=_nums(d, "R_cam_from_obj", where, 9), size_m=_nums(d, "size_m", where, 3),
                   instance=_opt(d, "instance", str), visib_fract=_opt(d, "visib_fract", float),
                   visib_fract_right=_opt(d, "visib_fract_right", float),
                   material=_material(d, where))


@dataclass(frozen=True)
class SceneInfo(_Record):
    """``scene_info.json``: the scene's seeds, table, environment, lights, objects, frames, rig
    and timings (metres, degrees where the key ends in ``_deg``; nested objects as read)."""

    scene_index: int | None = None
    run_seed: int | None = None
    seed_sequence: Any = None
    table: dict | None = None
    environment: dict | None = None
    lighting: Any = None
    objects: Any = None
    objects_dropped: Any = None
    frames: Any = None
    rig: dict | None = None
    timings_s: dict | None = None

    @classmethod
    def from_json(cls, d, where: str) -> "SceneInfo":
        if not isinstance(d, dict):
            raise ValueError(f"{where}: expected a JSON object, got {type(d).__name__}")
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


# -- dataset-level files ----------------------------------------------------------------------

@dataclass(frozen=True)
class DatasetInfo(_Record):
    """``dataset_info.json``: format, version, run config (nested, as read), seed, renderer,
    image size (pixels), baseline (m), depth_scale (PNG value * depth_scale = mm), creation time,
    disparity_scale (disparity PNG value / disparity_scale = pixels; only with output.stereo_gt)."""

    format: str | None             # None only in a file that lacks it (validate reports that)
    format_version: int | None
    lvs6d_version: str | None = None
    config: dict | None = None
    config_sha256: str | None = None
    seed: int | None = None
    renderer: str | None = None
    width_px: int | None = None
    height_px: int | None = None
    baseline_m: float | None = None
    depth_scale: float | None = None
    created: str | None = None
    disparity_scale: float | None = None     # with output.stereo_gt: PNG value / scale = pixels
    _KEYS = {"width_px": "width", "height_px": "height"}

    @classmethod
    def from_json(cls, d, where: str) -> "DatasetInfo":
        if not isinstance(d, dict):
            raise ValueError(f"{where}: expected a JSON object, got {type(d).__name__}")
        return cls(format=d.get("format"), format_version=d.get("format_version"),
                   lvs6d_version=d.get("lvs6d_version"), config=d.get("config"),
                   config_sha256=d.get("config_sha256"), seed=d.get("seed"), renderer=d.get("renderer"),
                   width_px=d.get("width"), height_px=d.get("height"), baseline_m=d.get("baseline_m"),
                   depth_scale=d.get("depth_scale"), created=d.get("created"),
                   disparity_scale=d.get("disparity_scale"))


@dataclass(frozen=True)
class CameraInfo(_Record):
    """``camera.json`` (BOP, both views): focal lengths and principal point (pixels), image
    size (pixels), depth_scale (PNG value * depth_scale = mm)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width_px: int
    height_px: int
    depth_scale: float
    _KEYS = {"width_px": "width", "height_px": "height"}

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 intrinsics, pixels."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_json(cls, d, where: str) -> "CameraInfo":
        ds = d.get("depth_scale") if isinstance(d, dict) else None
        return cls(fx=_num(d, "fx", where), fy=_num(d, "fy", where), cx=_num(d, "cx", where),
                   cy=_num(d, "cy", where), width_px=_num(d, "width", where, int),
                   height_px=_num(d, "height", where, int),
                   depth_scale=DEFAULT_DEPTH_SCALE if ds is None else float(ds))


@dataclass(frozen=True)
class StereoInfo(_Record):
    """``camera_stereo.json``: the rig in the left camera frame, mm (X_right = R X_left + t)."""

    baseline_mm: float
    R_right_from_left: tuple = (1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0)
    t_right_from_left_mm: tuple | None = None
    rectified: bool = True

    @property
    def baseline_m(self) -> float:
        """Distance between the camera centres, metres."""
        return self.baseline_mm / 1000.0

    @classmethod
    def from_json(cls, d, where: str) -> "StereoInfo":
        b = _num(d, "baseline_mm", where)
        return cls(baseline_mm=b, R_right_from_left=_opt_nums(d, "R_right_from_left", where, 9)
                   or (1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0),
                   t_right_from_left_mm=_opt_nums(d, "t_right_from_left_mm", where, 3),
                   rectified=bool(d.get("rectified", True)))


@dataclass(frozen=True)
class Category(_Record):
    """One ``categories.json`` entry: id (1-based), name, subset ("easy" | "medium" | "hard" | None)."""

    id: int
    name: str
    subset: str | None = None
    _NULLABLE = frozenset({"subset"})

    @classmethod
    def from_json(cls, d, where: str) -> "Category":
        return cls(id=_num(d, "id", where, int), name=_get(d, "name", where), subset=d.get("subset"))


@dataclass(frozen=True)
class ObjectInfo(_Record):
    """One ``objects.json`` entry: what the model is (category, instance, source), its split
    ("train" seen | "test" unseen), bounding-sphere radius and AABB extents (mm). The writer
    writes every field; a hand-made table may carry only some (None where absent)."""

    category: str | None = None
    instance: str | None = None
    source: str | None = None
    source_path: str | None = None
    split: str | None = None
    sphere_radius_mm: float | None = None
    size_mm: tuple | None = None
    watertight: bool | None = None
    _NULLABLE = frozenset({"source_path"})

    @classmethod
    def from_json(cls, d, where: str) -> "ObjectInfo":
        if not isinstance(d, dict):
            raise ValueError(f"{where}: expected a JSON object, got {type(d).__name__}")
        return cls(category=d.get("category"), instance=_opt(d, "instance", str),
                   source=d.get("source"), source_path=d.get("source_path"), split=d.get("split"),
                   sphere_radius_mm=_opt(d, "sphere_radius_mm", float),
                   size_mm=_opt_nums(d, "size_mm", where, 3), watertight=d.get("watertight"))


@dataclass(frozen=True)
class ModelInfo(_Record):
    """One ``models/models_info.json`` entry (BOP, mm, model frame): diameter, AABB corner and size."""

    diameter: float
    min_x: float
    min_y: float
    min_z: float
    size_x: float
    size_y: float
    size_z: float

    @classmethod
    def from_json(cls, d, where: str) -> "ModelInfo":
        return cls(**{f.name: _num(d, f.name, where) for f in fields(cls)})
