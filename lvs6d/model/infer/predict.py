"""Prediction with a trained UniPR checkpoint: objects, meshes in the left camera, an overlay.

A stereo pair of any size (e.g. a 1920 x 1200 JPEG pair) is resized to the model's input size
with its K (:mod:`lvs6d.data.resize`, consistent pixel centres); the detections are turned into
metres in the left camera frame; each kept object's latent is decoded by the frozen VAE into a
unit-ball mesh (marching cubes) and placed with ``center + scale * p`` (pose-aware latents need
no rotation; canonical ones use the predicted rotation when there is one). Categories: the
category of the nearest latent of the training set (the checkpoint's latent bank), CLIP on
the projected box when a local open_clip checkpoint is given, or the closed-set box classifier
(:class:`lvs6d.model.nets.classifier.ClassifierNamer`) on each object's projected bounding sphere.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from lvs6d.data.resize import resize_image, resize_K
from lvs6d.model.infer.boxfit import build_box_fitter
from lvs6d.model.infer.mesh import extract_meshes
from lvs6d.model.infer.refine import RefineParams, build_refiner, measured_depth_m
from lvs6d.model.nets.classifier import ClassifierNamer
from lvs6d.optional import optional_import

# A detection whose centre lies within this fraction of the larger of the two radii of a
# higher-scoring one is taken for a duplicate. A trained DETR rarely needs it; a briefly
# trained one (tiny after 25 CPU minutes) puts two or three queries on one large object, with
# radii too small for the smaller radius to reach between them. Two real objects do not
# interpenetrate, so their centres are rarely within half the larger radius.
DUPLICATE_CENTRE_FRACTION = 0.5


def suppress_duplicates(centres_m: np.ndarray, scales_m: np.ndarray, order: list[int], max_objects: int,
                        fraction: float = DUPLICATE_CENTRE_FRACTION) -> list[int]:
    """Greedy, class-agnostic duplicate removal: centres (Q, 3) m, radii (Q,) m, ``order`` the
    candidates by descending score -> the kept indices (at most ``max_objects``), in that order."""
    kept: list[int] = []
    for i in order:
        if len(kept) >= max_objects:
            break
        if all(np.linalg.norm(centres_m[i] - centres_m[j]) > fraction * max(scales_m[i], scales_m[j]) for j in kept):
            kept.append(i)
    return kept


@dataclass(frozen=True)
class PredictedObject:
    """One detected object, left camera frame (OpenCV), metres.

    score float in [0, 1]; category str; center_m (3,) float64; scale_m float (bounding-sphere
    radius); R_cam_from_obj (3, 3) float64 or None; latent (C,) float32; vertices_m (V, 3)
    float64 and faces (F, 3) int64: the mesh, empty when the occupancy has no surface;
    R_cam_from_box (3, 3) float64 and size_m (3,) float64 metres: the object's box when fitted
    (:mod:`lvs6d.model.infer.boxfit`; None: the box is the mesh's smallest box).
    """

    score: float
    category: str
    center_m: np.ndarray
    scale_m: float
    R_cam_from_obj: np.ndarray | None
    latent: np.ndarray
    vertices_m: np.ndarray
    faces: np.ndarray
    R_cam_from_box: np.ndarray | None = None
    size_m: np.ndarray | None = None

    def moved_to(self, center_m: np.ndarray, scale_m: float) -> PredictedObject:
        """This object with its centre at ``center_m`` (3,) m and its radius ``scale_m`` m, its mesh
        moved and scaled with it (a fitted box too)."""
        c, k = np.asarray(self.center_m, float), float(scale_m) / float(self.scale_m)
        new_c = np.asarray(center_m, float)
        size = None if self.size_m is None else k * np.asarray(self.size_m, float)
        return replace(self, center_m=new_c, scale_m=float(scale_m), vertices_m=new_c + k * (self.vertices_m - c),
                       size_m=size)


class CategoryNamer:
    """Names a latent by the category of its nearest training latent (Euclidean)."""

    def __init__(self, extra: dict) -> None:
        bank = extra.get("latent_bank")
        self.names = {int(k): str(v) for k, v in (extra.get("category_names") or {}).items()}
        self.latent = None if bank is None else torch.as_tensor(np.asarray(bank["latent"]), dtype=torch.float32)
        self.category = None if bank is None else np.asarray(bank["category_id"])

    def __call__(self, latent: torch.Tensor) -> str:
        if self.latent is None or len(self.latent) == 0:
            return "object"
        i = int(torch.cdist(latent[None].float().cpu(), self.latent)[0].argmin())
        return self.names.get(int(self.category[i]), str(int(self.category[i])))


def clip_namer(checkpoint: str, model_name: str, categories: list[str]):
    """``f(crop_rgb) -> category`` with an open_clip model from a local checkpoint (zero-shot)."""
    open_clip = optional_import("open_clip", purpose="--clip-checkpoint", pip="open_clip_torch")
    from PIL import Image

    model, _, preprocess = open_clip.create_model_and_transforms(model_name, pretrained=checkpoint)
    tok = open_clip.get_tokenizer(model_name)
    with torch.no_grad():
        text = model.encode_text(tok([f"a photo of a {c.replace('_', ' ')}" for c in categories]))
        text = text / text.norm(dim=-1, keepdim=True)

    def f(crop: np.ndarray) -> str:
        with torch.no_grad():
            im = model.encode_image(preprocess(Image.fromarray(crop))[None])
            im = im / im.norm(dim=-1, keepdim=True)
        return categories[int((im @ text.T).argmax())]
    return f


def project(points_m: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(N, 3) metres, camera frame -> (N, 2) pixels (OpenCV centres)."""
    z = np.clip(points_m[:, 2:3], 1e-6, None)
    return (points_m[:, :2] / z) @ K[:2, :2].T + K[:2, 2]


@dataclass(frozen=True, eq=False)
class StereoPair:
    """One rectified stereo pair to predict on.

    left_rgb, right_rgb (H, W, 3) uint8 of the same size; K (3, 3) float intrinsics of those
    images (pixels, OpenCV centres); baseline_m metres (the right camera at +baseline_m along
    the left camera's x axis).
    """

    left_rgb: np.ndarray
    right_rgb: np.ndarray
    K: np.ndarray
    baseline_m: float


@dataclass(frozen=True)
class PredictOptions:
    """How :func:`predict_pair` filters and reconstructs the detections."""

    score_threshold: float | None = None
    """Detections below this confidence are dropped (None: the config's ``score_threshold``)."""
    max_objects: int = 100
    """At most this many objects, the highest scores first (after duplicate removal)."""
    mesh_resolution: int | None = None
    """Marching-cubes cells per axis (None: the config's ``mesh_resolution``)."""
    with_meshes: bool = True
    """Extract each object's mesh (False: empty meshes, the radius from the scale)."""
    namer: Callable | None = None
    """``f(crop_rgb) -> category`` (e.g. :func:`clip_namer`), a
    :class:`~lvs6d.model.nets.classifier.ClassifierNamer` (all objects of the pair at once, from their
    ``center_m`` / ``scale_m`` spheres in the left image); None: the nearest training latent."""
    device: str = "cpu"
    """Torch device the model runs on."""
    class_scores: bool = True
    """With a :class:`~lvs6d.model.nets.classifier.ClassifierNamer`: report objectness x the named
    category's probability as the score (False: objectness alone); the threshold applies to
    the reported score."""
    refine: str = "none"
    """"stereo": move each object along its ray onto the pair's block-matched depth
    (:mod:`lvs6d.model.infer.refine`); "none": the network's own placement."""
    box_refine: bool = True
    """With a :class:`~lvs6d.model.nets.classifier.ClassifierNamer` whose head regresses box
    corrections: move each object's centre across the image and scale its radius by them (at its
    depth), before the stereo refinement and the naming (False: the detector's spheres)."""
    box_fit: str = "plane"
    """"plane": fit each named object's box on the pair's support plane, its block-matched points
    and its category's proportions, and map its mesh onto that box (:mod:`lvs6d.model.infer.boxfit`;
    needs a :class:`~lvs6d.model.nets.classifier.ClassifierNamer` with an ``extent_prior``, else
    nothing is fitted); "none": the box is the mesh's."""
    stereo_max_width_px: int = 0
    """Block-match a pair wider than this at an integer fraction of its size no wider than it
    (:attr:`lvs6d.model.infer.refine.RefineParams.max_width_px`); 0: at its own size."""


@torch.no_grad()
def predict_pair(model, cfg, pair: StereoPair, options: PredictOptions = PredictOptions(), *,
                 extra: dict | None = None, timings: dict[str, float] | None = None) -> list[PredictedObject]:
    """Detect and reconstruct the objects of one rectified :class:`StereoPair`.

    ``extra``: the checkpoint's extra dict (its latent bank names the categories unless
    ``options.namer`` does). Objects come sorted by descending score. ``timings``: a dict that
    receives the wall seconds of each stage (network, meshes, box_refine, depth, refine, naming,
    box_fit; ``benchmarks/predict_speed.py``).
    """
    stage = _stage_timer(timings)
    left_rgb, right_rgb, K, baseline_m = pair.left_rgb, pair.right_rgb, pair.K, pair.baseline_m
    score_threshold, max_objects, namer, device = (options.score_threshold, options.max_objects, options.namer,
                                                   options.device)
    if left_rgb.shape != right_rgb.shape:
        raise ValueError(f"left {left_rgb.shape[:2]} and right {right_rgb.shape[:2]} images differ in size")
    H, W = left_rgb.shape[:2]
    h, w = model.input_hw
    Kr = resize_K(K, (H, W), (h, w))

    def tensor(img):
        return torch.from_numpy(resize_image(img, (h, w))).permute(2, 0, 1).float().div(255.0)[None].to(device)

    Kt = torch.as_tensor(Kr, dtype=torch.float32, device=device)[None]
    bt = torch.tensor([baseline_m], dtype=torch.float32, device=device)
    model.eval()
    with stage("network"):
        det = model.postprocess(model(tensor(left_rgb), tensor(right_rgb), Kt, bt)[-1], Kt, bt)
    thr = cfg.score_threshold if score_threshold is None else score_threshold
    scores = det.scores[0].cpu()
    order = [int(i) for i in torch.argsort(scores, descending=True) if scores[i] >= thr]
    centres, scales = det.center_m[0].cpu().numpy().astype(np.float64), det.scale_m[0].cpu().numpy().astype(np.float64)
    kept = suppress_duplicates(centres, scales, order, max_objects)
    namer = namer or CategoryNamer(extra or {})
    prior = namer.extent_prior if isinstance(namer, ClassifierNamer) else {}
    fit_kind = options.box_fit if prior else "none"   # no proportions: nothing to fit
    pose_aware, cube = cfg.vae.pose_aware, cfg.vae.normalisation == "cube"
    res = options.mesh_resolution or cfg.mesh_resolution
    with stage("meshes"):   # every kept object's field decoded in one batch, coarse to fine
        meshes = (extract_meshes(model.vae, det.latent[0, kept], res, float(cfg.mesh_iso_logit))
                  if options.with_meshes and kept else [])
    out = []
    for n, i in enumerate(kept):
        R = None if det.R_cam_from_obj is None else det.R_cam_from_obj[0, i].cpu().numpy().astype(np.float64)
        c, s = centres[i], float(scales[i])
        if options.with_meshes:
            m = meshes[n]
            Rc = np.eye(3) if pose_aware or R is None else R
            verts = c + s * (m.vertices @ Rc.T)
            faces = m.faces
        else:
            verts, faces = np.zeros((0, 3)), np.zeros((0, 3), np.int64)
        radius = float(np.linalg.norm(verts - c, axis=1).max()) if cube and len(verts) else s
        if isinstance(namer, ClassifierNamer):
            category = ""  # named below, all objects of the image in one pass
        elif isinstance(namer, CategoryNamer):
            category = namer(det.latent[0, i])
        else:
            category = namer(_crop(left_rgb, verts, c, s, K))
        out.append(PredictedObject(score=float(scores[i]), category=category, center_m=c, scale_m=radius,
                                   R_cam_from_obj=R, latent=det.latent[0, i].cpu().numpy(), vertices_m=verts,
                                   faces=faces))
    if isinstance(namer, ClassifierNamer) and namer.has_box_deltas and options.box_refine and out:
        with stage("box_refine"):
            c2, s2 = namer.refined_spheres(left_rgb, K, np.stack([o.center_m for o in out]),
                                           np.array([o.scale_m for o in out]))
        # moved, two detections of one object can meet: duplicates again, dropped as before
        keep = suppress_duplicates(c2, s2, list(range(len(out))), max_objects)
        out = [out[i].moved_to(c2[i], s2[i]) for i in keep]
    fit = build_box_fitter(fit_kind)
    measured = None
    # (Not overlapped with the meshes in a thread: OpenCV's and torch's thread pools on the same
    # cores made both slower, 2.8 -> 4.2 s per 1920 x 1200 pair on 2 cores.)
    if out and (options.refine != "none" or fit_kind != "none"):
        with stage("depth"):
            measured = measured_depth_m(left_rgb, right_rgb, np.asarray(K, float), float(baseline_m),
                                        RefineParams(max_width_px=int(options.stereo_max_width_px)))
    with stage("refine"):
        out = build_refiner(options.refine)(out, measured, np.asarray(K, float))
    if isinstance(namer, ClassifierNamer) and out:
        with stage("naming"):
            named = namer.named(left_rgb, K, np.stack([o.center_m for o in out]), np.array([o.scale_m for o in out]))
        # The score of a named object: objectness x the probability of its category (DETR's
        # class score), so that within a category the likelier ones rank first.
        out = [replace(o, category=n, score=o.score * (p if options.class_scores else 1.0))
               for o, (n, p) in zip(out, named)]
        out = sorted((o for o in out if o.score >= thr), key=lambda o: -o.score)   # the threshold holds for what is reported
    with stage("box_fit"):
        return fit(out, measured, np.asarray(K, float), prior)


def _stage_timer(timings: dict[str, float] | None):
    """``stage(name)``: a context manager adding its wall seconds to ``timings[name]`` (a no-op for None)."""
    @contextlib.contextmanager
    def stage(name: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            if timings is not None:
                timings[name] = timings.get(name, 0.0) + time.perf_counter() - t0
    return stage


def _crop(rgb: np.ndarray, verts: np.ndarray, c: np.ndarray, s: float, K: np.ndarray) -> np.ndarray:
    """The projected 2D box of an object (its mesh, or its sphere), clipped to the image."""
    pts = verts if len(verts) else c + s * np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    uv = project(pts, K)
    H, W = rgb.shape[:2]
    x0, y0 = np.clip(np.floor(uv.min(0)).astype(int), 0, [W - 1, H - 1])
    x1, y1 = np.clip(np.ceil(uv.max(0)).astype(int) + 1, 1, [W, H])
    return rgb[y0:max(y1, y0 + 1), x0:max(x1, x0 + 1)]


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


def build_predictor(checkpoint: str | Path, device: str = "cpu"):
    """Factory: ``f(pair, options=PredictOptions()) -> [PredictedObject]`` from a UniPR checkpoint
    (run on ``device``, whatever ``options.device`` says)."""
    from lvs6d.model.io.checkpoint import load_unipr

    model, cfg, state = load_unipr(checkpoint)
    model.to(device)
    return lambda pair, options=PredictOptions(): predict_pair(model, cfg, pair, replace(options, device=device),
                                                               extra=state["extra"])
