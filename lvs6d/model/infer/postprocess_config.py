"""The options of prediction's post-processing pipeline (:mod:`lvs6d.model.infer.postprocess`):
one frozen :class:`PostprocessConfig`, one mode field per stage and the stage's parameters.

Torch-free, so that ``lvs6d predict`` checks ``--set postprocess.KEY=VALUE`` before torch or a
checkpoint is loaded. Fields are made and checked by the one config mechanism,
:mod:`lvs6d.config.fields` (``option``: doc and range or choices; ``build``; ``--set`` parsed by
``parse_overrides``, the run config's parser): a bad value raises
:class:`~lvs6d.config.ConfigError` naming the dotted key, e.g. ``postprocess.box_fit: 'plane' is
not one of auto, on, off``.

Every stage has a mode (:data:`MODES`): ``off`` never runs it; ``on`` runs it and is an error
(naming the option) when the checkpoint or namer lacks what it needs; ``auto`` (the default of
every stage) runs it when they have it and skips it otherwise. Three stages need anything:
the box correction (a classifier whose head regresses box deltas), the shape completion (a
shape-completion model) and the box fit (a classifier that carries its categories' proportions,
``extent_prior``); for the others ``auto`` is ``on``.
The defaults are what ``lvs6d predict`` does without options.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from lvs6d.config.fields import SEED_MAX, ConfigError, build, merge, parse_overrides, to_dict
from lvs6d.config.fields import option as _f
from lvs6d.model.config import MAX_MESH_RESOLUTION
from lvs6d.model.infer.boxfit import COMPLETED, BoxFitParams
from lvs6d.model.infer.complete import CompletionParams
from lvs6d.model.infer.detections import DUPLICATE_CENTRE_FRACTION
from lvs6d.model.infer.free_space import FreeSpaceParams
from lvs6d.model.infer.refine import RefineParams
from lvs6d.model.infer.segments import SegmentParams

# Prefix of every key: ``--set postprocess.KEY=VALUE``, and the errors name ``postprocess.KEY``.
SECTION = "postprocess"
MODES = ("auto", "on", "off")
# The stages in the order they run; each is also the name of its mode field.
STAGES = ("duplicates", "meshes", "box_refine", "refine", "free_space", "segments", "complete", "naming",
          "box_fit")

_BF, _RP, _FS, _CP, _SP = BoxFitParams(), RefineParams(), FreeSpaceParams(), CompletionParams(), SegmentParams()
NAMING_BOX_SCALES = (0.8, 1.0, 1.25)
"""The naming's box scales: three readings of each object's box, at 0.8, 1 and 1.25 x its radius
(chosen on the 100-pair development split, docs/model.md: the names of the predictions near an
object 0.731 -> 0.761 right, lvs6d AP50 0.201 -> 0.212)."""


@dataclass(frozen=True)
class PostprocessConfig:
    """Which post-processing stages run (``auto`` / ``on`` / ``off``) and with what parameters."""

    duplicates: str = _f("auto", "duplicate suppression: drop a detection whose centre lies within duplicate_fraction "
                                 "x the larger radius of a higher-scoring one", choices=MODES)
    duplicate_fraction: float = _f(DUPLICATE_CENTRE_FRACTION, "duplicate distance, in the larger of the two radii",
                                   0.0, 10.0)
    meshes: str = _f("auto", "mesh extraction: each object's latent decoded by the frozen VAE, marching cubes, placed "
                             "at its centre and scale (off: empty meshes, the radius from the scale)", choices=MODES)
    mesh_resolution: int = _f(0, "marching-cubes cells per axis (0: the checkpoint's mesh_resolution)",
                              0, MAX_MESH_RESOLUTION)
    box_refine: str = _f("auto", "box correction: a classifier head's box deltas move each object across the image and "
                                 "rescale it at its depth, duplicates then dropped again (needs a classifier with "
                                 "box deltas)", choices=MODES)
    refine: str = _f("auto", "stereo refinement: each object slid along its viewing ray onto the pair's block-matched "
                             "depth", choices=MODES)
    refine_min_pixels: int = _f(_RP.min_pixels, "agreeing pixels an object needs to move", 1, 10**8)
    refine_max_shift_radii: float = _f(_RP.max_shift_radii, "depth differences beyond this many radii do not count",
                                       0.0, 100.0)
    refine_scale_with_depth: bool = _f(_RP.scale_with_depth, "scale each object with its new depth (its projection "
                                                             "stays as predicted)")
    free_space: str = _f("auto", "free-space check: a detection is dropped when most of its image disk's block-matched "
                                 "depth lies well behind it (the pair sees through where it would be)", choices=MODES)
    free_space_max_fraction: float = _f(_FS.max_fraction, "largest share of a disk's matched pixels seen through",
                                        0.0, 1.0)
    free_space_margin_radii: float = _f(_FS.margin_radii, "a pixel deeper than the centre by this many radii is "
                                                          "seen through", 0.0, 100.0)
    free_space_disk_fraction: float = _f(_FS.disk_fraction, "the part of the projected disk looked at, in projected "
                                                            "radii", 0.01, 1.0)
    free_space_min_pixels: int = _f(_FS.min_pixels, "matched pixels a disk needs for a decision (fewer: kept)",
                                    1, 10**8)
    segments: str = _f("auto", "stereo segments: each detection that owns the pair's own connected component of "
                               "points above the support plane (or its share of one) takes its upright box and "
                               "its hull",
                       choices=MODES)
    segments_min_height_m: float = _f(_SP.min_height_m, "points nearer the support plane are the table's, metres",
                                      0.0, 1.0)
    segments_max_height_m: float = _f(_SP.max_height_m, "points higher above it are no tabletop object's, metres",
                                      0.001, 100.0)
    segments_voxel_m: float = _f(_SP.voxel_m, "voxel side of the connected components, metres", 1e-4, 1.0)
    segments_min_voxel_points: int = _f(_SP.min_voxel_points, "voxels with fewer points count as empty", 1, 10**6)
    segments_min_cluster_points: int = _f(_SP.min_cluster_points, "smallest component kept, points", 1, 10**8)
    segments_window_radii: float = _f(_SP.window_radii, "a detection's candidate points lie within this many radii "
                                                        "of its centre", 0.1, 10.0)
    segments_min_object_share: float = _f(_SP.min_object_share, "its component holds at least this share of its "
                                                                "candidate points", 0.0, 1.0)
    segments_min_cluster_share: float = _f(_SP.min_cluster_share, "and lies at least this share within its window",
                                           0.0, 1.0)
    segments_max_radius_change: float = _f(_SP.max_radius_change, "the component's radius is within this factor of "
                                                                  "the detection's", 1.0, 100.0)
    segments_max_shift_radii: float = _f(_SP.max_shift_radii, "the component's box centre lies within this many of "
                                                              "the detection's radii of its centre", 0.0, 100.0)
    segments_dominant_share: float = _f(_SP.dominant_share, "a component claimed by several detections goes to the "
                                                            "best-scoring one whose window holds this share of it",
                                        0.0, 1.0)
    segments_split_shared: bool = _f(_SP.split_shared, "a component several detections claim, none dominantly, is "
                                                       "split among them by nearest centre (in radii)")
    segments_new_score: float = _f(_SP.new_score, "score factor of the components no detection covers, added as new "
                                                  "detections (0: none added)", 0.0, 1.0)
    segments_new_max_share: float = _f(_SP.new_max_share, "a component is covered when a detection's window holds "
                                                          "this share of it", 0.0, 1.0)
    complete: str = _f("auto", "shape completion: each object's mesh, centre and radius from its own block-matched "
                               "points, completed by a shape VAE trained on single views (needs a shape-completion "
                               "model: the bundled tiny_shape.pt or --shape-checkpoint)", choices=MODES)
    complete_min_points: int = _f(_CP.min_points, "block-matched points an object needs for its completion", 1, 10**8)
    complete_window_radii: float = _f(_CP.window_radii, "an object's points lie within this many radii of its centre",
                                      0.1, 10.0)
    complete_max_points: int = _f(_CP.max_points, "at most this many points encoded per object", 1, 1 << 17)
    complete_passes: int = _f(_CP.passes, "completions per object, each in the previous one's sphere", 1, 10)
    complete_max_radius_change: float = _f(_CP.max_radius_change, "a completion whose radius is more than this factor "
                                                                   "off the detection's is not taken", 1.0, 100.0)
    complete_max_shift_radii: float = _f(_CP.max_shift_radii, "nor one whose centre moved more than this many radii",
                                         0.0, 100.0)
    naming: str = _f("auto", "naming: each object's category from the namer (the latent bank, CLIP or the classifier; "
                             "off: 'object')", choices=MODES)
    class_scores: bool = _f(True, "with a namer that gives probabilities (the classifier): the score is objectness x "
                                  "the category's probability (false: objectness alone)")
    naming_box_scales: tuple[float, ...] = _f(NAMING_BOX_SCALES, "a namer that reads each object's box (the "
                                              "classifier) averages its probabilities over the box's radius scaled "
                                              "by each of these factors ([1.0]: the box as it is)", 0.1, 10.0)
    box_fit: str = _f("auto", "support-plane box fit: each named object's box from the support plane, its "
                              "block-matched points and its category's proportions, the mesh mapped onto it (needs a "
                              "classifier with an extent prior)", choices=MODES)
    box_fit_plane_inlier_m: float = _f(_BF.plane_inlier_m, "RANSAC inlier distance of the support plane, metres",
                                       1e-5, 1.0)
    box_fit_plane_iterations: int = _f(_BF.plane_iterations, "RANSAC draws per plane", 1, 100000)
    box_fit_plane_samples: int = _f(_BF.plane_samples, "block-matched points the plane is drawn from", 3, 10**8)
    box_fit_plane_attempts: int = _f(_BF.plane_attempts, "planes tried before the frame keeps the network's boxes",
                                     1, 100)
    box_fit_max_normal_down: float = _f(_BF.max_normal_down, "largest image-down component of a support plane's "
                                                             "normal", -1.0, 1.0)
    box_fit_min_height_m: float = _f(_BF.min_height_m, "points closer to the plane are the plane's, metres", 0.0, 1.0)
    box_fit_min_points: int = _f(_BF.min_points, "points an object needs for its box", 3, 10**8)
    box_fit_prior_weight: float = _f(_BF.prior_weight, "share of the category's proportions in the geometric blend "
                                                       "with the measured extents", 0.0, 1.0)
    box_fit_max_lift_radii: float = _f(_BF.max_lift_radii, "largest move onto the plane, in radii", 0.0, 100.0)
    box_fit_seed: int = _f(_BF.seed, "seed of the RANSAC draws (per pair)", 0, SEED_MAX)
    box_fit_completed: str = _f(_BF.completed, "what the box fit does with the completed objects: points (the box of "
                                               "their points above the plane, their meshes kept), mesh (leave them, "
                                               "boxed by their meshes' smallest boxes), fit (fit them as the "
                                               "detector's objects, meshes mapped onto the boxes)", choices=COMPLETED)
    box_fit_completed_prior_weight: float = _f(_BF.completed_prior_weight, "share of the category's proportions in "
                                                                           "the completed objects' boxes (points)",
                                               0.0, 1.0)
    stereo_max_width_px: int = _f(_RP.max_width_px, "block-match a pair wider than this at an integer fraction of its "
                                                    "size no wider than it (0: at its own size)", 0, 100000)
    stereo_z_min_m: float = _f(_RP.z_min_m, "nearest depth block matching searches, metres", 0.001, 1000.0)
    stereo_z_max_m: float = _f(_RP.z_max_m, "farthest depth block matching searches, metres", 0.001, 1000.0)
    stereo_focus_margin: float = _f(_RP.focus_margin, "block-match only the detections' depths: from (1 - this) x their spheres' "
                                         "nearest point to (1 + this) x their farthest, within stereo_z_min_m .. "
                                         "stereo_z_max_m (0: that whole range)", 0.0, 10.0)

    def mode(self, stage: str) -> str:
        """The mode of ``stage`` (one of :data:`STAGES`)."""
        if stage not in STAGES:
            raise KeyError(f"no post-processing stage {stage!r} (one of {', '.join(STAGES)})")
        return getattr(self, stage)

    def refine_params(self) -> RefineParams:
        """The stereo refinement's and the block matching's parameters."""
        return RefineParams(min_pixels=self.refine_min_pixels, max_shift_radii=self.refine_max_shift_radii,
                            scale_with_depth=self.refine_scale_with_depth, z_min_m=self.stereo_z_min_m,
                            z_max_m=self.stereo_z_max_m, max_width_px=self.stereo_max_width_px,
                            focus_margin=self.stereo_focus_margin)

    def free_space_params(self) -> FreeSpaceParams:
        """The free-space check's parameters."""
        return FreeSpaceParams(disk_fraction=self.free_space_disk_fraction, margin_radii=self.free_space_margin_radii,
                               max_fraction=self.free_space_max_fraction, min_pixels=self.free_space_min_pixels)

    def segment_params(self) -> SegmentParams:
        """The stereo segments' parameters: each ``SegmentParams`` field ``X`` is option ``segments_X``."""
        return SegmentParams(**{f.name: getattr(self, f"segments_{f.name}") for f in dataclasses.fields(SegmentParams)})

    def completion_params(self) -> CompletionParams:
        """The shape completion's parameters."""
        return CompletionParams(min_points=self.complete_min_points, window_radii=self.complete_window_radii,
                                max_points=self.complete_max_points, passes=self.complete_passes,
                                max_radius_change=self.complete_max_radius_change,
                                max_shift_radii=self.complete_max_shift_radii)

    def box_fit_params(self) -> BoxFitParams:
        """The box fit's parameters."""
        return BoxFitParams(plane_inlier_m=self.box_fit_plane_inlier_m, plane_iterations=self.box_fit_plane_iterations,
                            plane_samples=self.box_fit_plane_samples, min_height_m=self.box_fit_min_height_m,
                            min_points=self.box_fit_min_points, prior_weight=self.box_fit_prior_weight,
                            max_lift_radii=self.box_fit_max_lift_radii, seed=self.box_fit_seed,
                            max_normal_down=self.box_fit_max_normal_down, plane_attempts=self.box_fit_plane_attempts,
                            completed=self.box_fit_completed,
                            completed_prior_weight=self.box_fit_completed_prior_weight)


def _check_cross_fields(cfg: PostprocessConfig) -> None:
    if cfg.mesh_resolution == 1:
        raise ConfigError(f"{SECTION}.mesh_resolution: 1 cell per axis holds no surface; give 2 to "
                          f"{MAX_MESH_RESOLUTION}, or 0 for the checkpoint's")
    if not cfg.naming_box_scales:
        raise ConfigError(f"{SECTION}.naming_box_scales: give at least one factor ([1.0]: the box as it is)")
    if not cfg.segments_min_height_m < cfg.segments_max_height_m:
        raise ConfigError(f"{SECTION}.segments_min_height_m: {cfg.segments_min_height_m} must be below "
                          f"{SECTION}.segments_max_height_m {cfg.segments_max_height_m}")
    if not cfg.stereo_z_min_m < cfg.stereo_z_max_m:
        raise ConfigError(f"{SECTION}.stereo_z_min_m: {cfg.stereo_z_min_m} must be below "
                          f"{SECTION}.stereo_z_max_m {cfg.stereo_z_max_m}")


def postprocess_config(values: Mapping[str, Any], base: PostprocessConfig = PostprocessConfig()) -> PostprocessConfig:
    """``base`` with ``values`` (keys without the ``postprocess.`` prefix; strings as given on a
    command line, or typed values) converted and checked: :class:`~lvs6d.config.ConfigError`
    naming ``postprocess.KEY`` for an unknown key, a wrong type or a value out of range."""
    if not isinstance(values, Mapping):
        raise ConfigError(f"{SECTION}: expected a mapping of options, got {type(values).__name__}")
    cfg = build(PostprocessConfig, merge(to_dict(base), values), SECTION)
    _check_cross_fields(cfg)
    return cfg


def parse_postprocess_sets(items: Sequence[str], flag: str = "--set") -> dict[str, Any]:
    """``["postprocess.KEY=VALUE", ...]`` -> ``{KEY: value}`` (values parsed as YAML, as every
    ``--set`` is: :func:`lvs6d.config.fields.parse_overrides`); ConfigError naming the item when it
    is not of that form."""
    for item in items:
        if not item.partition("=")[0].strip().startswith(f"{SECTION}."):
            raise ConfigError(f"{flag} {item!r}: expected {SECTION}.KEY=VALUE (the post-processing options: "
                              f"{', '.join(f.name for f in dataclasses.fields(PostprocessConfig))})")
    return dict(parse_overrides(items, flag).get(SECTION, {}))


def build_postprocess_config(sets: Sequence[str] = (), values: Mapping[str, Any] | None = None,
                             base: PostprocessConfig = PostprocessConfig()) -> PostprocessConfig:
    """Factory: ``base`` with ``values`` and then the ``--set postprocess.KEY=VALUE`` items applied."""
    cfg = postprocess_config(values or {}, base)
    return postprocess_config(parse_postprocess_sets(sets), cfg) if sets else cfg
