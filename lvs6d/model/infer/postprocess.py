"""Prediction's post-processing: an explicit, ordered pipeline of stages over one pair's detections.

After the network's forward pass (:func:`lvs6d.model.infer.predict.predict_pair`), the
detections above the score threshold, by descending score (:class:`~lvs6d.model.infer.detections.Detections`:
centres, radii, latents, no meshes yet, unnamed), go through these stages in this order, each
``stage(detections, context) -> detections``:

1. ``duplicates`` (:class:`DuplicateSuppression`): greedy, class-agnostic removal of a detection
   whose centre lies within ``duplicate_fraction`` x the larger radius of a higher-scoring one;
2. ``meshes`` (:class:`MeshExtraction`): every object's latent decoded by the frozen VAE in one
   batch (marching cubes, :mod:`lvs6d.model.infer.mesh`), placed with ``center + scale * p``
   (rotated by the predicted rotation for canonical latents); the radius of a cube-normalised
   model becomes its mesh's;
3. ``box_refine`` (:class:`BoxCorrection`): a classifier head's box deltas move each object across
   the image and rescale it at its own depth; moved, two detections of one object can meet, so
   duplicates are dropped again (when ``duplicates`` is not off);
4. ``refine`` (:class:`StereoRefinement`): each object slid along its viewing ray onto the pair's
   block-matched depth (:mod:`lvs6d.model.infer.refine`);
5. ``free_space`` (:class:`FreeSpaceCheck`): a detection is dropped where the pair's depth sees
   through its place (:mod:`lvs6d.model.infer.free_space`);
6. ``segments`` (:class:`StereoSegments`): each detection that owns the pair's own connected
   component of points above the support plane (or its share of one several detections claim)
   takes that component's upright box and hull (:mod:`lvs6d.model.infer.segments`); the
   completion and the box fit leave it so;
7. ``complete`` (:class:`ShapeCompletion`): each object's mesh, centre and radius from its own
   block-matched points, completed by a shape VAE trained on single views
   (:mod:`lvs6d.model.infer.complete`);
8. ``naming`` (:class:`Naming`): each object's category from the namer
   (:mod:`lvs6d.model.infer.naming`; a namer that reads the object's box, the classifier, reads it
   at each of ``naming_box_scales`` x its radius and averages the probabilities); a namer's
   probability multiplies the score
   (``class_scores``), the threshold then applies to the new score and the objects are sorted again;
9. ``box_fit`` (:class:`SupportPlaneBoxFit`): each named object's box on the pair's support plane
   (:mod:`lvs6d.model.infer.boxfit`), its mesh mapped onto it.

Which stages run is the config's (:class:`~lvs6d.model.infer.postprocess_config.PostprocessConfig`,
``auto`` / ``on`` / ``off`` per stage), not what a checkpoint happens to carry: a stage whose
requirement the namer lacks (:meth:`Stage.missing`) is skipped under ``auto`` and an error naming
the option under ``on`` (:meth:`PostProcess.plan`). The pair's block-matched depth is computed
once, before the first stage that reads it runs on a non-empty list. After every stage (run or
skipped) at most ``max_objects`` objects go on, the highest scores first.

``timings`` (a dict in the context) receives the wall seconds of each stage that ran, under its
name, and of the block matching under ``depth`` (``benchmarks/predict_speed.py``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from abc import ABC, abstractmethod
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np
import torch

from lvs6d.config import ConfigError
from lvs6d.model.config import ModelConfig
from lvs6d.model.infer.boxfit import BoxFitParams, fit_boxes
from lvs6d.model.infer.complete import CompletionParams, ShapeCompleter, complete_objects
from lvs6d.model.infer.detections import Detections, StereoPair, suppress_duplicates
from lvs6d.model.infer.free_space import FreeSpaceParams, drop_see_through
from lvs6d.model.infer.mesh import extract_meshes
from lvs6d.model.infer.naming import Namer
from lvs6d.model.infer.postprocess_config import SECTION, PostprocessConfig
from lvs6d.model.infer.refine import RefineParams, focus_range_m, measured_depth_m, refine_objects
from lvs6d.model.infer.segments import SegmentParams, segment_objects


@contextlib.contextmanager
def _timed(timings: dict[str, float] | None, name: str) -> Iterator[None]:
    t0 = time.perf_counter()
    try:
        yield
    finally:
        if timings is not None:
            timings[name] = timings.get(name, 0.0) + time.perf_counter() - t0


def stage_timer(timings: dict[str, float] | None):
    """``stage(name)``: a context manager adding its wall seconds to ``timings[name]`` (a no-op for None)."""
    return lambda name: _timed(timings, name)


@dataclass(eq=False)
class PostprocessContext:
    """What the stages read besides the detections, for one pair.

    ``pair``: the :class:`~lvs6d.model.infer.detections.StereoPair` as given (its own size and K);
    ``vae``: the frozen shape VAE (the mesh stage decodes with it); ``model_cfg``: the checkpoint's
    :class:`~lvs6d.model.config.ModelConfig` (mesh resolution and iso-level, the VAE's
    normalisation and pose-awareness); ``namer``: a :class:`~lvs6d.model.infer.naming.Namer`;
    ``score_threshold`` in [0, 1] and ``max_objects``: what is reported; ``device``: torch device of
    the VAE; ``timings``: receives wall seconds per stage (None: not timed). ``depth_m`` (H, W)
    float64 metres, NaN unknown: the left view's block-matched depth, filled by the pipeline.
    """

    pair: StereoPair
    vae: Any
    model_cfg: ModelConfig
    namer: Namer
    score_threshold: float = 0.0
    max_objects: int = 100
    device: str = "cpu"
    timings: dict[str, float] | None = None
    depth_m: np.ndarray | None = field(default=None, repr=False)

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 intrinsics of the pair's images, pixels."""
        return np.asarray(self.pair.K, float)


@dataclass(frozen=True)
class StageStatus:
    """Whether a stage runs with a given namer: ``name``, its ``mode`` and ``runs``; ``reason``
    says why not (``off``, or what ``auto`` found missing), empty when it runs."""

    name: str
    mode: str
    runs: bool
    reason: str = ""

    def __str__(self) -> str:
        if self.runs:
            return f"{self.name} ({self.mode})"
        return f"{self.name} skipped ({self.reason})"


class Stage(ABC):
    """One post-processing stage: ``stage(detections, context) -> detections``, one input and one
    output type (:class:`~lvs6d.model.infer.detections.Detections`).

    ``name`` is also its mode field of :class:`~lvs6d.model.infer.postprocess_config.PostprocessConfig`;
    ``doc`` one line for ``lvs6d describe``; ``needs`` what ``auto`` waits for ("" nothing);
    ``needs_depth``: it reads ``context.depth_m``. ``mode`` and the parameters are the instance's.
    """

    name: ClassVar[str]
    doc: ClassVar[str]
    needs: ClassVar[str] = ""
    needs_depth: ClassVar[bool] = False

    def __init__(self, mode: str = "auto") -> None:
        self.mode = mode

    def missing(self, namer: Namer) -> str | None:
        """What this stage needs and ``namer`` (the checkpoint) lacks, or None when it can run."""
        return None

    def params(self) -> dict[str, Any]:
        """The stage's parameters, JSON-ready (what ``lvs6d describe`` lists)."""
        return {}

    @abstractmethod
    def __call__(self, detections: Detections, context: PostprocessContext) -> Detections:
        """The detections after this stage."""


class DuplicateSuppression(Stage):
    name = "duplicates"
    doc = "drop a detection whose centre lies within duplicate_fraction x the larger radius of a higher-scoring one"

    def __init__(self, mode: str = "auto", fraction: float = 0.5) -> None:
        super().__init__(mode)
        self.fraction = float(fraction)

    def params(self) -> dict[str, Any]:
        return {"duplicate_fraction": self.fraction}

    def __call__(self, detections: Detections, context: PostprocessContext) -> Detections:
        kept = suppress_duplicates(detections.centres_m(), detections.radii_m(), list(range(len(detections))),
                                   context.max_objects, self.fraction)
        return detections.select(kept)


class MeshExtraction(Stage):
    name = "meshes"
    doc = "each latent decoded by the frozen VAE (marching cubes), placed at the object's centre and scale"

    def __init__(self, mode: str = "auto", resolution: int = 0) -> None:
        super().__init__(mode)
        self.resolution = int(resolution)

    def params(self) -> dict[str, Any]:
        return {"mesh_resolution": self.resolution}

    def __call__(self, detections: Detections, context: PostprocessContext) -> Detections:
        if not len(detections):
            return detections
        cfg = context.model_cfg
        res = self.resolution or cfg.mesh_resolution
        latents = torch.as_tensor(np.stack([o.latent for o in detections])).to(context.device)
        # every object's field decoded in one batch, coarse to fine
        meshes = extract_meshes(context.vae, latents, res, float(cfg.mesh_iso_logit))
        pose_aware, cube = cfg.vae.pose_aware, cfg.vae.normalisation == "cube"
        out = []
        for o, m in zip(detections, meshes):
            c, s = o.center_m, float(o.scale_m)
            Rc = np.eye(3) if pose_aware or o.R_cam_from_obj is None else o.R_cam_from_obj
            verts = c + s * (m.vertices @ Rc.T)
            radius = float(np.linalg.norm(verts - c, axis=1).max()) if cube and len(verts) else s
            out.append(replace(o, vertices_m=verts, faces=m.faces, scale_m=radius))
        return detections.with_objects(out)


class BoxCorrection(Stage):
    name = "box_refine"
    doc = "a classifier head's box deltas move each object across the image and rescale it at its depth"
    needs = "a classifier whose head regresses box deltas"

    def __init__(self, mode: str = "auto", duplicate_fraction: float | None = 0.5) -> None:
        super().__init__(mode)
        self.duplicate_fraction = duplicate_fraction

    def missing(self, namer: Namer) -> str | None:
        return None if namer.has_box_deltas else "the namer regresses no box deltas"

    def params(self) -> dict[str, Any]:
        return {"duplicate_fraction": self.duplicate_fraction}

    def __call__(self, detections: Detections, context: PostprocessContext) -> Detections:
        if not len(detections):
            return detections
        c2, s2 = context.namer.refined_spheres(context.pair.left_rgb, context.pair.K, detections.centres_m(),
                                               detections.radii_m())
        keep = list(range(len(detections)))
        if self.duplicate_fraction is not None:   # moved, two detections of one object can meet
            keep = suppress_duplicates(c2, s2, keep, context.max_objects, self.duplicate_fraction)
        return detections.with_objects([detections.objects[i].moved_to(c2[i], s2[i]) for i in keep])


class StereoRefinement(Stage):
    name = "refine"
    doc = "each object slid along its viewing ray onto the pair's block-matched depth"
    needs_depth = True

    def __init__(self, mode: str = "auto", params: RefineParams = RefineParams()) -> None:
        super().__init__(mode)
        self.refine_params = params

    def params(self) -> dict[str, Any]:
        p = self.refine_params
        return {"refine_min_pixels": p.min_pixels, "refine_max_shift_radii": p.max_shift_radii,
                "refine_scale_with_depth": p.scale_with_depth, **_depth_params(p)}

    def __call__(self, detections: Detections, context: PostprocessContext) -> Detections:
        if not len(detections):
            return detections
        return detections.with_objects(refine_objects(list(detections), context.depth_m, context.K,
                                                      self.refine_params))


class FreeSpaceCheck(Stage):
    name = "free_space"
    doc = "a detection is dropped where the pair's block-matched depth sees through its place"
    needs_depth = True

    def __init__(self, mode: str = "auto", params: FreeSpaceParams = FreeSpaceParams()) -> None:
        super().__init__(mode)
        self.free_space = params

    def params(self) -> dict[str, Any]:
        return {f"free_space_{k}": v for k, v in dataclasses.asdict(self.free_space).items()}

    def __call__(self, detections: Detections, context: PostprocessContext) -> Detections:
        if not len(detections):
            return detections
        return detections.with_objects(drop_see_through(list(detections), context.depth_m, context.K,
                                                        self.free_space))


class StereoSegments(Stage):
    name = "segments"
    doc = "each detection that owns the pair's own component of points above the table takes its box and hull"
    needs_depth = True

    def __init__(self, mode: str = "auto", params: SegmentParams = SegmentParams(),
                 plane: BoxFitParams = BoxFitParams()) -> None:
        super().__init__(mode)
        self.segment, self.plane = params, plane

    def params(self) -> dict[str, Any]:
        return {f"segments_{k}": v for k, v in dataclasses.asdict(self.segment).items()}

    def __call__(self, detections: Detections, context: PostprocessContext) -> Detections:
        if not len(detections):
            return detections
        return detections.with_objects(segment_objects(list(detections), context.depth_m, context.K, self.segment,
                                                       self.plane))


class ShapeCompletion(Stage):
    name = "complete"
    doc = "each object's mesh, centre and radius from its own block-matched points, completed by a single-view shape VAE"
    needs = "a shape-completion model (the bundled tiny_shape.pt, or --shape-checkpoint)"
    needs_depth = True

    def __init__(self, mode: str = "auto", params: CompletionParams = CompletionParams(),
                 completer: ShapeCompleter | None = None, plane: BoxFitParams = BoxFitParams()) -> None:
        super().__init__(mode)
        self.completion, self.completer, self.plane = params, completer, plane

    def missing(self, namer: Namer) -> str | None:
        return None if self.completer is not None else "no shape-completion model was given"

    def params(self) -> dict[str, Any]:
        return {f"complete_{k}": v for k, v in dataclasses.asdict(self.completion).items() if k != "seed"}

    def __call__(self, detections: Detections, context: PostprocessContext) -> Detections:
        if not len(detections) or self.completer is None:
            return detections
        return detections.with_objects(complete_objects(list(detections), context.depth_m, context.K, self.completer,
                                                        self.completion, self.plane))


class Naming(Stage):
    name = "naming"
    doc = "each object's category from the namer; a namer's probability multiplies the score, sorted again"

    def __init__(self, mode: str = "auto", class_scores: bool = True, box_scales: Sequence[float] = (1.0,)) -> None:
        super().__init__(mode)
        self.class_scores = bool(class_scores)
        self.box_scales = tuple(float(k) for k in box_scales)

    def params(self) -> dict[str, Any]:
        return {"class_scores": self.class_scores, "naming_box_scales": list(self.box_scales)}

    def __call__(self, detections: Detections, context: PostprocessContext) -> Detections:
        if not len(detections):
            return detections
        named = context.namer.name_over_scales(detections.objects, context.pair.left_rgb, context.pair.K,
                                               self.box_scales)
        # The score of an object with a category probability: objectness x that probability
        # (DETR's class score), so that within a category the likelier ones rank first.
        out = [replace(o, category=n, score=o.score if p is None else o.score * (p if self.class_scores else 1.0))
               for o, (n, p) in zip(detections, named)]
        # the threshold holds for what is reported
        return detections.with_objects(sorted((o for o in out if o.score >= context.score_threshold),
                                              key=lambda o: -o.score))


class SupportPlaneBoxFit(Stage):
    name = "box_fit"
    doc = "each named object's box from the support plane, its block-matched points and its category's proportions"
    needs = "a classifier that carries its categories' proportions (extent_prior)"
    needs_depth = True

    def __init__(self, mode: str = "auto", params: BoxFitParams = BoxFitParams(),
                 depth: RefineParams = RefineParams()) -> None:
        super().__init__(mode)
        self.fit_params, self.depth = params, depth

    def missing(self, namer: Namer) -> str | None:
        return None if namer.extent_prior else "the namer carries no extent prior"

    def params(self) -> dict[str, Any]:
        return {**{f"box_fit_{k}": v for k, v in dataclasses.asdict(self.fit_params).items()},
                **_depth_params(self.depth)}

    def __call__(self, detections: Detections, context: PostprocessContext) -> Detections:
        if not len(detections):
            return detections
        return detections.with_objects(fit_boxes(list(detections), context.depth_m, context.K,
                                                 dict(context.namer.extent_prior), self.fit_params))


def _depth_params(p: RefineParams) -> dict[str, Any]:
    return {"stereo_max_width_px": p.max_width_px, "stereo_z_min_m": p.z_min_m, "stereo_z_max_m": p.z_max_m,
            "stereo_focus_margin": p.focus_margin}


class PostProcess:
    """The ordered stages (all of them, each with its mode): ``pipeline(detections, context) ->
    detections``. ``depth``: the block matching's parameters (:func:`~lvs6d.model.infer.refine.measured_depth_m`)."""

    def __init__(self, stages: Sequence[Stage], depth: RefineParams = RefineParams()) -> None:
        self.stages = tuple(stages)
        self.depth = depth

    def plan(self, namer: Namer) -> tuple[StageStatus, ...]:
        """Which stages run with ``namer``; ConfigError naming ``postprocess.NAME`` for a stage that
        is ``on`` but whose requirement the namer lacks."""
        out = []
        for s in self.stages:
            why = None if s.mode == "off" else s.missing(namer)
            if s.mode == "on" and why is not None:
                raise ConfigError(f"{SECTION}.{s.name}=on: {why} (the stage needs {s.needs}); "
                                  f"give one, or set {SECTION}.{s.name}=auto or off")
            runs = s.mode != "off" and why is None
            out.append(StageStatus(s.name, s.mode, runs, "" if runs else "off" if s.mode == "off" else f"auto: {why}"))
        return tuple(out)

    def describe(self) -> list[dict[str, Any]]:
        """The stages in order: name, mode, what ``auto`` needs, what it does, its parameters (JSON-ready)."""
        return [{"stage": s.name, "mode": s.mode, "needs": s.needs or None, "doc": s.doc, "params": s.params()}
                for s in self.stages]

    def __call__(self, detections: Detections, context: PostprocessContext) -> Detections:
        stage = stage_timer(context.timings)
        for s, status in zip(self.stages, self.plan(context.namer)):
            if status.runs:
                if s.needs_depth and len(detections) and context.depth_m is None:
                    # (Not overlapped with the meshes in a thread: OpenCV's and torch's thread pools on
                    # the same cores made both slower, 2.8 -> 4.2 s per 1920 x 1200 pair on 2 cores.)
                    with stage("depth"):
                        p = context.pair
                        z_range = focus_range_m(detections.centres_m(), detections.radii_m(), self.depth)
                        context.depth_m = measured_depth_m(p.left_rgb, p.right_rgb, context.K, float(p.baseline_m),
                                                           self.depth, z_range)
                with stage(s.name):
                    detections = s(detections, context)
            detections = detections.limited(context.max_objects)
        return detections


def describe_postprocess(cfg: PostprocessConfig = PostprocessConfig()) -> list[dict[str, Any]]:
    """:meth:`PostProcess.describe` of the pipeline ``cfg`` builds (``lvs6d describe``)."""
    return build_postprocess(cfg).describe()


def build_postprocess(cfg: PostprocessConfig = PostprocessConfig(),
                      completer: ShapeCompleter | None = None) -> PostProcess:
    """Factory: the pipeline of :data:`~lvs6d.model.infer.postprocess_config.STAGES`, in that
    order, each with its mode and parameters from ``cfg``; ``completer``: the shape-completion
    model of the ``complete`` stage (None: that stage cannot run)."""
    depth = cfg.refine_params()
    return PostProcess([
        DuplicateSuppression(cfg.duplicates, cfg.duplicate_fraction),
        MeshExtraction(cfg.meshes, cfg.mesh_resolution),
        BoxCorrection(cfg.box_refine, None if cfg.duplicates == "off" else cfg.duplicate_fraction),
        StereoRefinement(cfg.refine, depth),
        FreeSpaceCheck(cfg.free_space, cfg.free_space_params()),
        StereoSegments(cfg.segments, cfg.segment_params(), cfg.box_fit_params()),
        ShapeCompletion(cfg.complete, cfg.completion_params(), completer, cfg.box_fit_params()),
        Naming(cfg.naming, cfg.class_scores, cfg.naming_box_scales),
        SupportPlaneBoxFit(cfg.box_fit, cfg.box_fit_params(), depth),
    ], depth)
