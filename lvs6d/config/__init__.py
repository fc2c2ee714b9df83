"""Run configuration: one frozen dataclass per concern, loaded from a YAML preset.

A preset in ``scenes/`` is a mapping with one section per concern (``camera``, ``scene``,
``objects``, ``render``, ``output``). Every key of every section is a field below; a key
that is not a field, or a value outside its documented range, raises :class:`ConfigError`
naming the dotted key (``camera.baseline_m``). The CLI only overrides fields
(``--set camera.baseline_m=0.12``); it never adds new ones.

Each field carries its documentation and range in ``metadata`` so that validation, the
CLI help and the docs read one source (:mod:`lvs6d.config.fields`, the mechanism every other
configuration of lvs6d uses too). A renderer's or an object source's own settings are a nested
section named after it (``render.blender.samples``, ``objects.gso.dir``), declared beside its
entry in :mod:`lvs6d.config.renderers` / :mod:`lvs6d.config.sources`.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Mapping

from lvs6d.config.fields import (
    SEED_MAX,
    ConfigError,
    PluginSections,
    build,
    check_seed,
    coerce_field,
    merge,
    option,
    parse_overrides,
    plugin_getattr,
    plugin_sections,
    read_yaml_mapping,
    to_dict,
    yaml_error_line,
)
from lvs6d.config.fields import field_docs as _field_docs
from lvs6d.config.renderers import RENDERERS
from lvs6d.config.sources import SOURCES, is_scanned

__all__ = ["SEED_MAX", "Config", "ConfigError", "build_config", "check_seed", "coerce_field", "config_from_dict",
           "field_docs", "load_config", "merge", "parse_overrides", "yaml_error_line"]


_f = option   # the field helper, short for the many fields below


@dataclass(frozen=True)
class CameraConfig:
    """The rectified stereo rig and where it is placed around the table."""

    width_px: int = _f(1920, "image width", 16, 8192)
    height_px: int = _f(1200, "image height", 16, 8192)
    fx_px: float = _f(1437.195, "focal length along x", 1.0, 1e5)
    fy_px: float = _f(1437.195, "focal length along y", 1.0, 1e5)
    cx_px: float = _f(955.626, "principal point x (OpenCV: pixel i has its centre at u = i)", -1e4, 1e4)
    cy_px: float = _f(592.371, "principal point y", -1e4, 1e4)
    baseline_m: float = _f(0.13, "distance between the left and right camera centres", 0.001, 2.0)
    distance_m: tuple[float, float] = _f((0.5, 1.2), "range of camera distance to the look-at point", 0.05, 10.0)
    elevation_deg: tuple[float, float] = _f((35.0, 75.0), "range of camera elevation above the table plane", 1.0, 89.0)
    look_at_jitter_m: float = _f(0.05, "std. dev. of the look-at point around the objects' centroid", 0.0, 1.0)
    roll_deg: float = _f(5.0, "max. absolute roll of the rig about its optical axis", 0.0, 45.0)
    min_in_view_fraction: float = _f(0.9, "fraction of objects whose centre must project inside both views", 0.0, 1.0)
    near_m: float = _f(0.05, "near clipping distance for rasterisers", 0.001, 10.0)
    far_m: float = _f(10.0, "far clipping distance for rasterisers", 0.1, 1000.0)


@dataclass(frozen=True)
class SceneConfig:
    """The tabletop and how objects are placed on it."""

    objects_min: int = _f(3, "fewest objects per scene", 1, 64)
    objects_max: int = _f(12, "most objects per scene", 1, 64)
    frames_per_scene: int = _f(4, "stereo pairs rendered per scene (rig poses)", 1, 1000)
    table_size_m: tuple[float, float] = _f((0.8, 1.6), "range of the table's longer side", 0.2, 10.0)
    table_aspect: tuple[float, float] = _f((0.5, 1.0), "range of shorter side / longer side", 0.1, 1.0)
    table_thickness_m: float = _f(0.03, "table top thickness", 0.001, 0.5)
    placement_radius_m: float = _f(0.22, "objects' centres lie within this radius of the table centre", 0.01, 5.0)
    min_gap_m: float = _f(0.005, "smallest horizontal gap between two objects' footprints", 0.0, 0.5)
    max_placement_tries: int = _f(60, "placement attempts per object before it is dropped", 1, 10000)
    max_camera_tries: int = _f(50, "rig pose attempts per frame before the best is kept", 1, 10000)


@dataclass(frozen=True)
class ObjectsConfig:
    """Which object catalogue to draw from."""

    catalogue: str = _f("procedural", "object source; combined: the sources listed in objects.sources",
                        choices=SOURCES.choices(last=("combined",)))
    catalogue_seed: int = _f(0, "seed of the procedural catalogue (an instance is a pure function of it)", 0, SEED_MAX)
    instances_per_category: int = _f(8, "procedural instances per category", 1, 1000)
    categories: tuple[str, ...] = _f((), "categories to use; empty means all")
    sources: tuple[str, ...] = _f((), "catalogue=combined: the sources, in obj_id order",
                                  choices=SOURCES.choices())
    category_table: str = _f("", "YAML file: GSO model names / keywords -> categories, size ranges; "
                                 "merged over the bundled table")
    max_faces: int = _f(200000, "face budget of a scanned asset for rendering: larger ones are decimated, "
                                "texture kept (0: never)", 0, 100000000)
    missing_texture: str = _f("untextured", "a scan whose texture file is missing: rendered untextured, or skipped",
                              choices=("untextured", "skip"))
    cache_dir: str = _f("", "cache of prepared scanned assets, keyed by content hash "
                            "(empty: $LVS6D_CACHE_DIR/assets, default ~/.cache/lvs6d/assets)")
    transparent_fraction: float = _f(0.0, "share of objects rendered as glass or clear plastic (Cycles transmission; "
                                          "pyrender: alpha blended), drawn per object", 0.0, 1.0)
    metal_fraction: float = _f(0.0, "share of objects rendered as polished or brushed metal", 0.0, 1.0)
    glossy_fraction: float = _f(0.0, "share of objects rendered as glazed (clear-coated) ceramic", 0.0, 1.0)
    material_categories: bool = _f(False, "procedural: add the glass, plastic and metal categories (drinking_glass, "
                                          "wine_glass, glass_jar, plastic_bottle, frying_pan, saucepan), each "
                                          "rendered in its own material")
    source_options: PluginSections = plugin_sections(SOURCES)   # objects.<source>: dir, unit, ...

    MOVED: ClassVar[dict[str, str]] = {f"{s}_{k}": f"{s}.{k}" for s in ("gso", "omni", "folder")
                                       for k in ("dir", "unit")}

    def __getattr__(self, name: str) -> Any:      # objects.gso -> its options section
        return plugin_getattr(self, name)

    def source(self, name: str) -> Any:
        """The options section of source ``name`` (``objects.<name>``)."""
        return self.source_options[name]

    @classmethod
    def of(cls, **values: Any) -> ObjectsConfig:
        """Built and validated from keys as in a config file: ``ObjectsConfig.of(catalogue="gso",
        gso={"dir": "/data/gso"})``."""
        return build(cls, values, "objects")


@dataclass(frozen=True)
class RenderConfig:
    """How RGB is produced."""

    renderer: str = _f("auto", "RGB backend (auto: Blender when bpy is importable, else pyrender)",
                       choices=RENDERERS.choices("auto"))
    gl: str = _f("auto", "OpenGL platform of the pyrender backend and of the ground-truth pass",
                 choices=("auto", "osmesa", "egl"))
    environment: str = _f("procedural", "background and world light: the procedural sky, or HDRIs from render.hdri_dir",
                          choices=("procedural", "hdri"))
    hdri_dir: str = _f("", "environment=hdri: folder of equirectangular .hdr / .exr files (searched recursively)")
    hdri_strength: tuple[float, float] = _f((0.7, 1.3), "environment=hdri: range of the strength, relative to "
                                            "the map's exposure normalisation", 0.0, 100.0)
    backends: PluginSections = plugin_sections(RENDERERS)   # render.<renderer>: its own settings

    MOVED: ClassVar[dict[str, str]] = {
        **{k: f"blender.{k}" for k in ("samples", "adaptive_threshold", "denoise", "max_bounces", "diffuse_bounces",
                                       "glossy_bounces", "min_samples", "caustics", "denoise_prefilter",
                                       "denoise_quality", "sampling_pattern", "device")},
        **{f"blender_{k}": f"blender.{k}" for k in ("threads", "restart_every", "persistent_data", "tile_px",
                                                    "filter_px", "timeout_s")}}

    def __getattr__(self, name: str) -> Any:      # render.blender -> its options section
        return plugin_getattr(self, name)

    def backend(self, name: str) -> Any:
        """The options section of renderer ``name`` (``render.<name>``), or None when it has none."""
        return self.backends.get(name)

    @classmethod
    def of(cls, **values: Any) -> RenderConfig:
        """Built and validated from keys as in a config file: ``RenderConfig.of(renderer="blender",
        blender={"samples": 16})``."""
        return build(cls, values, "render")


@dataclass(frozen=True)
class OutputConfig:
    """How the dataset folder is written."""

    split: str = _f("train", "split folder the scenes are written to", choices=("train", "val", "test"))
    depth_scale: float = _f(0.1, "BOP depth_scale: stored uint16 value * depth_scale = mm", 0.001, 10.0)
    png_compression: int = _f(1, "zlib level of PNG files (1: fastest that still compresses well)", 0, 9)
    stereo_gt: bool = _f(False, "write disparity maps (16-bit PNG, value / disparity_scale = pixels) and "
                                "occlusion masks of both views")
    disparity_scale: float = _f(64.0, "stored disparity PNG value / disparity_scale = pixels (64: up to 1023.98 px, "
                                      "steps of 1/64 px)", 1.0, 65535.0)
    layout: str = _f("folder", "how the scenes are stored: the BOP folder layout, or tar shards in the webdataset "
                               "layout written as scenes finish (DIR/shards/, docs/format.md; each scene staged in "
                               "DIR/SPLIT/ until its shard is written, then removed)", choices=("folder", "webdataset"))
    shard_size: int = _f(1000, "layout webdataset: stereo pairs per shard at most", 1, 10**9)
    max_shard_bytes: int = _f(2**30, "layout webdataset: bytes per shard at most (a pair larger than that gets a "
                                     "shard of its own); 0: no limit", 0, 2**62)


@dataclass(frozen=True)
class EffectsConfig:
    """A real camera's flaws applied to the rendered images, drawn per image and recorded
    (``lvs6d/render/camera_effects.py``); off by default. Ground truth stays exact."""

    enabled: bool = _f(False, "apply the camera effects below to every rendered image")
    exposure_ev: tuple[float, float] = _f((-0.5, 0.5), "range of the exposure offset, stops", -5.0, 5.0)
    white_balance: float = _f(0.08, "largest relative change of the red and blue gains", 0.0, 0.5)
    shot_noise: tuple[float, float] = _f((0.0005, 0.004), "range of the shot-noise variance per unit linear "
                                         "signal", 0.0, 0.1)
    read_noise: tuple[float, float] = _f((0.001, 0.004), "range of the read-noise std. dev., linear units", 0.0, 0.1)
    vignetting: tuple[float, float] = _f((0.05, 0.35), "range of the relative fall-off at the farthest corner",
                                         0.0, 0.9)
    defocus_sigma_px: tuple[float, float] = _f((0.0, 0.8), "range of the Gaussian defocus blur's std. dev., pixels",
                                               0.0, 10.0)
    jpeg_quality: tuple[int, int] = _f((0, 0), "range of the JPEG quality of each image (encoded, decoded, stored "
                                               "as PNG); 0, 0: no JPEG", 0, 100)
    rectification_dy_px: float = _f(0.0, "largest vertical offset of the right view (imperfect rectification), "
                                         "pixels", 0.0, 10.0)
    rectification_rotation_deg: float = _f(0.0, "largest in-plane rotation of the right view about the principal "
                                                "point, degrees", 0.0, 5.0)


@dataclass(frozen=True)
class SplitsConfig:
    """Seen / unseen instances, train / test backgrounds, Easy / Medium / Hard categories."""

    unseen_fraction: float = _f(0.2, "share of each category's instances held out as unseen (test)", 0.0, 0.9)
    hdri_test_fraction: float = _f(0.2, "share of HDRI backgrounds held out for the test split", 0.0, 0.9)
    seed: int = _f(0, "seed of the instance and HDRI splits", 0, SEED_MAX)
    subset_method: str = _f("tertiles", "how the category scores become subsets", choices=("tertiles", "thresholds"))
    easy_max_score: float = _f(0.33, "thresholds method: score up to this is Easy", 0.0, 1.0)
    hard_min_score: float = _f(0.66, "thresholds method: score from this is Hard", 0.0, 1.0)
    score: str = _f("complexity", "what categories are scored on for Easy / Medium / Hard: measured shape complexity, "
                                  "or the shape VAE's reconstruction error on their unseen instances (docs/splits.md)",
                    choices=("complexity", "reconstruction"))
    reconstruction_metric: str = _f("chamfer", "score reconstruction: Chamfer distance of the reconstructed surface, "
                                               "or 1 - volume IoU", choices=("chamfer", "iou"))


@dataclass(frozen=True)
class Config:
    """The whole run configuration."""

    camera: CameraConfig = field(default_factory=CameraConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    objects: ObjectsConfig = field(default_factory=ObjectsConfig)
    render: RenderConfig = field(default_factory=RenderConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    splits: SplitsConfig = field(default_factory=SplitsConfig)
    effects: EffectsConfig = field(default_factory=EffectsConfig)

    def to_dict(self) -> dict:
        """Plain nested dict (tuples as lists), as written to ``dataset_info.json``."""
        return json.loads(json.dumps(to_dict(self)))

    def sha256(self) -> str:
        """Hash of the canonical JSON of the resolved configuration."""
        canon = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canon.encode()).hexdigest()


SECTIONS: dict[str, type] = {
    "camera": CameraConfig,
    "scene": SceneConfig,
    "objects": ObjectsConfig,
    "render": RenderConfig,
    "output": OutputConfig,
    "splits": SplitsConfig,
    "effects": EffectsConfig,
}


def config_from_dict(data: Mapping[str, Any]) -> Config:
    """Build and validate a :class:`Config` from a nested mapping (missing keys: defaults)."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"top level: expected a mapping of sections, got {type(data).__name__}")
    for k in data:
        if k not in SECTIONS:
            raise ConfigError(f"{k}: unknown section (known: {', '.join(SECTIONS)})")
    cfg = build(Config, {k: (v or {}) for k, v in data.items()})
    _check_cross_fields(cfg)
    return cfg


def _check_cross_fields(cfg: Config) -> None:
    if cfg.scene.objects_min > cfg.scene.objects_max:
        raise ConfigError(
            f"scene.objects_min: {cfg.scene.objects_min} exceeds scene.objects_max {cfg.scene.objects_max}")
    if cfg.splits.easy_max_score > cfg.splits.hard_min_score:
        raise ConfigError(f"splits.easy_max_score: {cfg.splits.easy_max_score} exceeds "
                          f"splits.hard_min_score {cfg.splits.hard_min_score}")
    o = cfg.objects
    if o.transparent_fraction + o.metal_fraction + o.glossy_fraction > 1.0 + 1e-9:
        raise ConfigError(f"objects.transparent_fraction: with objects.metal_fraction and objects.glossy_fraction "
                          f"it sums to {o.transparent_fraction + o.metal_fraction + o.glossy_fraction:g} "
                          "(at most 1: they are shares of the objects)")
    lo, hi = cfg.effects.jpeg_quality
    if (lo, hi) != (0, 0) and lo < 1:
        raise ConfigError(f"effects.jpeg_quality: [{lo}, {hi}]: qualities are 1..100 ([0, 0]: no JPEG)")
    if cfg.camera.near_m >= cfg.camera.far_m:
        raise ConfigError(f"camera.near_m: {cfg.camera.near_m} must be below camera.far_m {cfg.camera.far_m}")
    # Sources named but not located: fail before a run writes anything.
    o = cfg.objects
    used = tuple(o.sources) if o.catalogue == "combined" else (o.catalogue,)
    if o.catalogue == "combined" and not used:
        raise ConfigError("objects.sources: catalogue=combined needs at least one source")
    for src in used:
        if not is_scanned(SOURCES.get(src)):
            continue
        root = o.source(src).dir
        if not root:
            raise ConfigError(f"objects.{src}.dir: catalogue source {src!r} needs its folder (objects.{src}.dir)")
        if not Path(root).expanduser().is_dir():
            raise ConfigError(f"objects.{src}.dir: {root} is not a folder")
    if cfg.render.environment == "hdri":
        if not cfg.render.hdri_dir:
            raise ConfigError("render.hdri_dir: render.environment=hdri needs a folder of .hdr/.exr files")
        if not Path(cfg.render.hdri_dir).expanduser().is_dir():
            raise ConfigError(f"render.hdri_dir: {cfg.render.hdri_dir} is not a folder")


def load_config(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None) -> Config:
    """Load a YAML preset (``None``: embedded defaults) and apply ``overrides``."""
    data: dict[str, Any] = read_yaml_mapping(path) if path is not None else {}
    try:
        return config_from_dict(merge(data, overrides or {}))
    except ConfigError as e:
        where = f"{path}: " if path is not None else ""
        raise ConfigError(f"{where}{e}") from None


def field_docs() -> list[tuple[str, str, str, str]]:
    """(dotted key, default, range, doc) for every field, for the docs and ``--help``."""
    rows = []
    for name, cls in SECTIONS.items():
        rows += _field_docs(cls, name)
    return rows


def build_config(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None) -> Config:
    """Factory: the resolved configuration of a run."""
    return load_config(path, overrides)
