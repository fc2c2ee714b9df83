"""Prediction with a trained UniPR checkpoint: objects, meshes in the left camera, an overlay.

A stereo pair of any size (e.g. a 1920 x 1200 JPEG pair) is resized to the model's input size
with its K (:mod:`lvs6d.loaders.resize`, consistent pixel centres); the network's detections above
the score threshold, in metres in the left camera frame, then go through the post-processing
pipeline (:mod:`lvs6d.model.infer.postprocess`: duplicate suppression, meshes, box correction,
stereo refinement, naming, support-plane box fit), each stage switched by
:attr:`PredictOptions.postprocess` (:class:`~lvs6d.model.infer.postprocess_config.PostprocessConfig`).
Categories come from a :class:`~lvs6d.model.infer.naming.Namer`: the nearest latent of the
training set (the checkpoint's latent bank) by default, CLIP on the projected box, or the
closed-set box classifier.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch

from lvs6d.loaders.resize import resize_image, resize_K
from lvs6d.model.infer.complete import ShapeCompleter
from lvs6d.model.infer.detections import UNNAMED, Detections, PredictedObject, StereoPair, project
from lvs6d.model.infer.naming import Namer, build_namer
from lvs6d.model.infer.postprocess import PostprocessContext, build_postprocess, stage_timer
from lvs6d.model.infer.postprocess_config import PostprocessConfig


@dataclass(frozen=True)
class PredictOptions:
    """How :func:`predict_pair` filters the detections and post-processes them."""

    score_threshold: float | None = None
    """Detections below this confidence are dropped (None: the config's ``score_threshold``)."""
    max_objects: int = 100
    """At most this many objects, the highest scores first (after duplicate removal)."""
    namer: Namer | Callable | None = None
    """A :class:`~lvs6d.model.infer.naming.Namer` (e.g. a
    :class:`~lvs6d.model.infer.naming.ClassifierNamer`, :func:`~lvs6d.model.infer.naming.clip_namer`),
    or a plain ``f(crop_rgb) -> category``; None: the nearest training latent of the checkpoint."""
    device: str = "cpu"
    """Torch device the model runs on."""
    postprocess: PostprocessConfig = field(default_factory=PostprocessConfig)
    """Which post-processing stages run and with what parameters (the default: what ``lvs6d
    predict`` does)."""
    completer: ShapeCompleter | None = None
    """The shape-completion model of the ``complete`` stage (:class:`~lvs6d.model.infer.complete.ShapeCompleter`;
    None: the stage is skipped under ``auto``)."""


def query_detections(det, score_threshold: float) -> Detections:
    """The network's detections of the first image of ``det`` (:class:`~lvs6d.model.nets.unipr.QueryDetections`)
    with a score of at least ``score_threshold``, by descending score, as the pipeline's input:
    no meshes yet, unnamed."""
    scores = det.scores[0].cpu()
    order = [int(i) for i in torch.argsort(scores, descending=True) if scores[i] >= score_threshold]
    centres, scales = det.center_m[0].cpu().numpy().astype(np.float64), det.scale_m[0].cpu().numpy().astype(np.float64)
    objects = []
    for i in order:
        R = None if det.R_cam_from_obj is None else det.R_cam_from_obj[0, i].cpu().numpy().astype(np.float64)
        objects.append(PredictedObject(score=float(scores[i]), category=UNNAMED, center_m=centres[i],
                                       scale_m=float(scales[i]), R_cam_from_obj=R, latent=det.latent[0, i].cpu().numpy(),
                                       vertices_m=np.zeros((0, 3)), faces=np.zeros((0, 3), np.int64)))
    return Detections(tuple(objects))


@torch.no_grad()
def predict_pair(model, cfg, pair: StereoPair, options: PredictOptions = PredictOptions(), *,
                 extra: dict | None = None, timings: dict[str, float] | None = None) -> list[PredictedObject]:
    """Detect and reconstruct the objects of one rectified :class:`StereoPair`: the network's
    forward pass, then the post-processing pipeline of ``options.postprocess``.

    ``extra``: the checkpoint's extra dict (its latent bank names the categories unless
    ``options.namer`` does). Objects come sorted by descending score. ``timings``: a dict that
    receives the wall seconds of the network and of each stage that ran (network, duplicates,
    meshes, box_refine, depth, refine, free_space, naming, box_fit; ``benchmarks/predict_speed.py``).
    ConfigError when a stage is ``on`` and the namer lacks what it needs.
    """
    left_rgb, right_rgb, K, baseline_m = pair.left_rgb, pair.right_rgb, pair.K, pair.baseline_m
    device = options.device
    if left_rgb.shape != right_rgb.shape:
        raise ValueError(f"left {left_rgb.shape[:2]} and right {right_rgb.shape[:2]} images differ in size")
    pipeline = build_postprocess(options.postprocess, options.completer)
    namer = build_namer(options.namer, extra)
    pipeline.plan(namer)                # a stage switched on that cannot run fails before the network
    H, W = left_rgb.shape[:2]
    h, w = model.input_hw
    Kr = resize_K(K, (H, W), (h, w))

    def tensor(img):
        return torch.from_numpy(resize_image(img, (h, w))).permute(2, 0, 1).float().div(255.0)[None].to(device)

    Kt = torch.as_tensor(Kr, dtype=torch.float32, device=device)[None]
    bt = torch.tensor([baseline_m], dtype=torch.float32, device=device)
    model.eval()
    with stage_timer(timings)("network"):
        det = model.postprocess(model(tensor(left_rgb), tensor(right_rgb), Kt, bt)[-1], Kt, bt)
    thr = cfg.score_threshold if options.score_threshold is None else options.score_threshold
    context = PostprocessContext(pair=pair, vae=model.vae, model_cfg=cfg, namer=namer, score_threshold=thr,
                                 max_objects=options.max_objects, device=device, timings=timings)
    return list(pipeline(query_detections(det, thr), context))


def overlay(left_rgb: np.ndarray, objects: list[PredictedObject], K: np.ndarray, alpha: float = 0.5) -> np.ndarray:
    """(H, W, 3) uint8: the meshes projected over the left image (far to near), outlined, scored."""
    import cv2

    img = left_rgb.copy()
    rng = np.random.default_rng(0)  # fixed colours, not a sampler
    colours = rng.integers(60, 255, (max(len(objects), 1), 3))
    for k in sorted(range(len(objects)), key=lambda k: -objects[k].center_m[2]):
        o = objects[k]
        if len(o.faces) == 0 or np.any(o.vertices_m[:, 2] <= 1e-3):
            continue
        uv = np.round(project(o.vertices_m, K) * 4).astype(np.int32)  # 2 bits of sub-pixel precision
        mask = np.zeros(img.shape[:2], np.uint8)
        cv2.fillPoly(mask, list(uv[o.faces]), 1, lineType=cv2.LINE_8, shift=2)
        col = colours[k].astype(np.float64)
        sel = mask.astype(bool)
        img[sel] = ((1 - alpha) * img[sel] + alpha * col).astype(np.uint8)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(img, contours, -1, tuple(int(x) for x in col), 2)
        u, v = project(o.center_m[None], K)[0]
        cv2.putText(img, f"{o.category} {o.score:.2f}", (int(u), int(v)), cv2.FONT_HERSHEY_SIMPLEX,
                    max(0.4, img.shape[1] / 1600), (255, 255, 255), 1, cv2.LINE_AA)
    return img
