"""Per-object training targets of the detector, from a :func:`lvs6d.loaders.collate_stereo` batch.

For each object: normalised (u, v, d) of its centre and its log scale (what the matcher and the
L1 losses compare), the ground-truth latent Gaussian (the frozen VAE encoder on its surface
points in the *shape frame*) and occupancy queries with their stored labels in that frame.

The shape frame is the one the VAE was trained in:

- pose-aware (UniPR): the spherical voxel space rotated by ``R_cam_from_obj`` (the dataset's
  ``shape_points`` as they come); canonical (ablation): not rotated;
- "sphere": unit bounding sphere; "cube" (ablation): the frame's AABB into the unit cube,
  ``p_item = s (p - offset)``.

A shape-frame point p maps to the left camera as ``center + scale * Rc p``, with Rc = I
(pose-aware) or ``R_cam_from_obj`` (canonical); for "cube" the target centre and scale absorb
the similarity: ``center_t = center_m + r Rc offset``, ``scale_t = r / s``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from lvs6d.dataset.shape_samples import load_shape_arrays, shape_path
from lvs6d.model.nets.uvd import SCALE_REF_M, camera_to_uvd
from lvs6d.shapes.normalise import cube_similarity


class ShapeQueryBank:
    """The stored occupancy queries of a dataset's models (``shapes/obj_OBJID.npz``), per process."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self._cache: dict[int, tuple[np.ndarray, np.ndarray, int]] = {}

    def _load(self, obj_id: int):
        if obj_id not in self._cache:
            s = load_shape_arrays(shape_path(self.root, obj_id), ("query_points", "occupancy", "n_uniform"))
            self._cache[obj_id] = (s["query_points"].astype(np.float32), s["occupancy"].astype(np.float32),
                                   int(s["n_uniform"]))
        return self._cache[obj_id]

    def draw(self, obj_id: int, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(n, 3) float32 canonical query points (half uniform, half near-surface) and (n,) labels."""
        q, occ, n_uni = self._load(obj_id)
        i_u = rng.integers(0, n_uni, n // 2)
        i_n = rng.integers(n_uni, len(q), n - n // 2) if len(q) > n_uni else rng.integers(0, n_uni, n - n // 2)
        i = np.concatenate([i_u, i_n])
        return q[i], occ[i]


def shape_frame(points_posed: np.ndarray, R: np.ndarray, *, pose_aware: bool, normalisation: str):
    """Posed unit-sphere points (P, 3) -> (rotation into the frame (3, 3), offset (3,), scale s).

    The frame point of a canonical point p is ``s (Rf p - offset)``, Rf = R (pose-aware) or I.
    """
    Rf = R if pose_aware else np.eye(3)
    if normalisation == "cube":
        canon = points_posed @ R  # R^T p per row: canonical points
        offset, s = cube_similarity(canon @ Rf.T)
    else:
        offset, s = np.zeros(3), 1.0
    return Rf, np.asarray(offset, np.float64), float(s)


class LatentCache:
    """Ground-truth latent Gaussians already encoded, keyed by (scene_id, im_id, gt_id).

    Exact with farthest-point subsampling (the default): an object's surface points in a frame
    are deterministic (the dataset's stored prefix, rotated by the frame's pose), so is the
    subsample (farthest-point from index 0) and the VAE is frozen, so the encoder would give the
    same (mean, logvar) every epoch. (With ``subsample="random"`` it keeps the first draw.)
    Valid for one dataset split and one VAE.
    """

    def __init__(self) -> None:
        self._store: dict[tuple[int, int, int], tuple[torch.Tensor, torch.Tensor]] = {}

    def __len__(self) -> int:
        return len(self._store)

    def get(self, key: tuple[int, int, int]):
        return self._store.get(key)

    def put(self, key: tuple[int, int, int], mean: torch.Tensor, logvar: torch.Tensor) -> None:
        self._store[key] = (mean.detach().clone(), logvar.detach().clone())


@torch.no_grad()
def encode_latents(vae, points: list[np.ndarray], keys: list[tuple[int, int, int]] | None,
                   cache: LatentCache | None, device) -> tuple[torch.Tensor, torch.Tensor]:
    """The frozen encoder on objects' shape-frame points [(P, 3), ...] -> (mean, logvar), each (M, C_kl).

    One batched call for the objects not in ``cache`` (``keys`` name them); the others are read back.
    """
    C = vae.latent_dim
    mean = torch.zeros(len(points), C, device=device)
    logvar = torch.zeros(len(points), C, device=device)
    todo = []
    for i in range(len(points)):
        hit = cache.get(keys[i]) if cache is not None else None
        if hit is None:
            todo.append(i)
        else:
            mean[i], logvar[i] = hit
    if todo:
        pts = torch.as_tensor(np.stack([points[i] for i in todo]), dtype=torch.float32, device=device)
        m, lv = vae.encode(pts)
        mean[todo], logvar[todo] = m, lv
        if cache is not None:
            for j, i in enumerate(todo):
                cache.put(keys[i], m[j], lv[j])
    return mean, logvar


@dataclass(frozen=True)
class TargetSpec:
    """What the targets are expressed in: the model input ``image_hw`` (height_px, width_px) and
    the disparity axis's depths ``z_min_m`` .. ``z_max_m`` (metres) for (u, v, d); the shape frame
    (``pose_aware``, ``normalisation`` "sphere" or "cube"); ``n_occ_queries`` per object."""

    image_hw: tuple[int, int]
    z_min_m: float
    z_max_m: float
    pose_aware: bool
    normalisation: str
    n_occ_queries: int

    @classmethod
    def of(cls, cfg) -> "TargetSpec":
        """The spec a :class:`~lvs6d.model.config.ModelConfig` trains with."""
        d = cfg.detector
        return cls(image_hw=d.input_hw, z_min_m=d.z_min_m, z_max_m=d.z_max_m, pose_aware=cfg.vae.pose_aware,
                   normalisation=cfg.vae.normalisation, n_occ_queries=cfg.loss.n_occ_queries)


@torch.no_grad()
def build_targets(batch: dict, spec: TargetSpec, *, vae, bank: ShapeQueryBank | None, rng: np.random.Generator,
                  latent_cache: LatentCache | None = None) -> list[dict]:
    """One dict per image (in ``spec``'s frames): ``uvd`` (N, 3), ``log_scale`` (N,), ``center_m`` (N, 3) and ``scale_m``
    (N,) (the shape-frame targets, metres, left camera), ``latent_mean`` / ``latent_logvar``
    (N, C_kl), ``occ_points`` (N, n_occ, 3) shape frame, ``occ_labels`` (N, n_occ) float,
    ``R_cam_from_obj`` (N, 3, 3), ``category_id`` (N,), ``K`` (3, 3) and ``baseline_m`` () of the image, and
    ``depth_m`` (1, H, W) its left depth when the batch has ``depth_left``. Needs ``shape_points`` in the batch;
    ``bank`` None gives no occupancy queries (zero-size tensors). The ground-truth latents of all
    the batch's objects come from one encoder call, or from ``latent_cache`` (keyed by the
    batch's ``scene_id``, ``im_id`` and the objects' ``gt_id``) where they were encoded before."""
    image_hw, z_min_m, z_max_m = spec.image_hw, spec.z_min_m, spec.z_max_m
    pose_aware, normalisation, n_occ_queries = spec.pose_aware, spec.normalisation, spec.n_occ_queries
    device = batch["K"].device
    out = []
    all_pts: list[np.ndarray] = []
    all_keys: list[tuple[int, int, int]] = []
    for b, obj in enumerate(batch["objects"]):
        n = len(obj["obj_id"])
        pts = obj["shape_points"].cpu().numpy().astype(np.float64)            # (N, P, 3) posed unit sphere
        Rs = obj["R_cam_from_obj"].cpu().numpy().astype(np.float64)
        center = obj["center_m"].cpu().numpy().astype(np.float64)
        radius = obj["scale_m"].cpu().numpy().astype(np.float64)
        frame_pts = np.zeros_like(pts)
        c_t, s_t = center.copy(), radius.copy()
        occ_p = np.zeros((n, n_occ_queries if bank else 0, 3), np.float32)
        occ_l = np.zeros((n, n_occ_queries if bank else 0), np.float32)
        for k in range(n):
            Rf, off, s = shape_frame(pts[k], Rs[k], pose_aware=pose_aware, normalisation=normalisation)
            canon = pts[k] @ Rs[k]
            frame_pts[k] = s * (canon @ Rf.T - off)
            Rc = np.eye(3) if pose_aware else Rs[k]
            c_t[k] = center[k] + radius[k] * (Rc @ off)
            s_t[k] = radius[k] / s
            if bank is not None:
                q, lab = bank.draw(int(obj["obj_id"][k]), n_occ_queries, rng)
                occ_p[k] = s * (q.astype(np.float64) @ Rf.T - off)
                occ_l[k] = lab
        t = {"center_m": torch.as_tensor(c_t, dtype=torch.float32, device=device),
             "scale_m": torch.as_tensor(s_t, dtype=torch.float32, device=device),
             "occ_points": torch.as_tensor(occ_p, device=device), "occ_labels": torch.as_tensor(occ_l, device=device),
             "R_cam_from_obj": obj["R_cam_from_obj"].to(device).float(), "category_id": obj["category_id"].to(device),
             "obj_id": obj["obj_id"].to(device), "K": batch["K"][b].float(),
             "baseline_m": batch["baseline_m"][b].float()}
        if "depth_left" in batch:
            t["depth_m"] = batch["depth_left"][b].float()
        t["uvd"] = camera_to_uvd(t["center_m"][None], batch["K"][b:b + 1].float(), batch["baseline_m"][b:b + 1].float(),
                                 image_hw, z_min_m, z_max_m)[0]
        t["log_scale"] = torch.log(t["scale_m"] / SCALE_REF_M)
        all_pts.extend(frame_pts.astype(np.float32))
        if latent_cache is not None:
            sid, iid = int(batch["scene_id"][b]), int(batch["im_id"][b])
            all_keys.extend((sid, iid, int(g)) for g in obj["gt_id"].tolist())
        out.append(t)
    mean, logvar = encode_latents(vae, all_pts, all_keys if latent_cache is not None else None, latent_cache, device)
    start = 0
    for t in out:
        n = len(t["uvd"])
        t["latent_mean"], t["latent_logvar"] = mean[start:start + n], logvar[start:start + n]
        start += n
    return out


def build_target_builder(cfg, vae, bank: ShapeQueryBank | None, latent_cache: LatentCache | None = None):
    """Factory: ``f(batch, rng) -> targets`` for a :class:`~lvs6d.model.config.ModelConfig`
    (``latent_cache``: reuse the ground-truth latents of frames seen before; one split, one VAE)."""
    spec = TargetSpec.of(cfg)

    def f(batch, rng):
        return build_targets(batch, spec, vae=vae, bank=bank, rng=rng, latent_cache=latent_cache)
    return f


