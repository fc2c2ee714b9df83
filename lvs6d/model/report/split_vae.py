"""The shape VAE behind ``lvs6d split``'s reconstruction score (:mod:`lvs6d.splits.reconstruction`).

Either a checkpoint (``--vae PATH``: a ``vae`` or ``unipr`` checkpoint, read with the safe
loader, ``weights_only``; ``--vae bundled``: the packaged ``tiny`` model's VAE), used at its own
iso-level, or a small VAE (:func:`split_vae_config`) trained here on the *seen* instances for
``steps`` steps with a fixed seed, its iso-level then chosen on those seen instances as
``lvs6d train-vae`` chooses it (the level of :data:`lvs6d.model.report.vae_report.ISO_LEVELS` with
the best mean IoU). Each shape scored is encoded from its surface points in
:data:`N_POSES` random poses (pose-aware VAEs; canonical ones see it as stored) and decoded
at its uniform query points (IoU) and on the full :data:`MESH_RESOLUTION`^3 grid, whose
marching-cubes surface gives the Chamfer distance to the true surface points (units of the radius).

Everything draws from generators seeded by (seed, the shape's name) and from
``torch.manual_seed(seed)`` inside a forked RNG state (the caller's torch RNG is untouched): the
same items and seed give the same scores on one machine (torch runs on one thread here,
whatever the caller's setting).
"""

from __future__ import annotations

import contextlib
import hashlib
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from lvs6d.eval.shape import directed_distances_m
from lvs6d.model.config import ShapeVAEConfig
from lvs6d.model.infer.mesh import fallback_level, occupancy_grid
from lvs6d.model.io.bundled import bundled_checkpoint
from lvs6d.model.io.checkpoint import load_vae
from lvs6d.model.nets.vae import build_shape_vae
from lvs6d.model.report.vae_report import ISO_LEVELS
from lvs6d.optional import optional_import
from lvs6d.shapes.sampling import sample_rotation, sample_surface
from lvs6d.splits.complexity import measure_rng
from lvs6d.splits.reconstruction import ItemError, ShapeItem, items_to_score

# The VAE trained in-process: the smallest widths of the model tests (a step takes ~0.1-0.3 s
# on one shared core), one latent per object as UniPR's.
SPLIT_VAE = {"width": 32, "heads": 2, "n_fourier": 8, "n_surface": 512, "n_subsample": 64,
             "n_query": 512, "latent_dim": 32, "n_latent_tokens": 16, "decoder_depth": 1}
VAE_STEPS = 300
BATCH_SIZE = 16
LR = 1e-3
N_POSES = 3
MESH_RESOLUTION = 32
N_CHAMFER_POINTS = 2048
EMPTY_CHAMFER = 1.0      # a reconstruction with no surface at all: the radius of the ball
BUNDLED = "bundled"


@contextlib.contextmanager
def one_thread() -> Iterator[None]:
    """Run torch on one thread inside the block (restored after): the scores then do not depend
    on the thread count, and on a shared machine one thread is several times faster than two
    (0.14 against 0.8 s per training step measured with other jobs beside it)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def split_vae_config(**overrides):
    """The :class:`~lvs6d.model.config.ShapeVAEConfig` of the in-process VAE (:data:`SPLIT_VAE`)."""
    return ShapeVAEConfig(**{**SPLIT_VAE, **overrides})


def _rotations(cfg, name: str, seed: int, n: int) -> np.ndarray:
    """(n, 3, 3) float64: the poses a shape is scored in (identity for a canonical VAE)."""

    rng = measure_rng(seed, f"pose/{name}")
    return np.stack([sample_rotation(rng) if cfg.pose_aware else np.eye(3) for _ in range(n)])


def _surface(samples, n: int) -> np.ndarray:
    """(n, 3) float64 surface points: the first n stored ones (uniform by area), or all repeated."""
    p = samples.surface_points.astype(np.float64)
    return p[np.arange(n) % len(p)]


def train_split_vae(items: Sequence[ShapeItem], *, seed: int, steps: int = VAE_STEPS, cfg=None,
                    batch_size: int = BATCH_SIZE, lr: float = LR):
    """A :class:`~lvs6d.model.nets.vae.ShapeVAE` trained on ``items`` (their seen ones; all when none
    is seen) for ``steps`` AdamW steps; returned in eval mode.

    Each step draws ``batch_size`` shapes, a uniform rotation each (pose-aware config), a subset
    of their surface points and ``n_query`` queries (half uniform, half near the surface) from
    ``numpy.random.default_rng([seed, step])``.
    """

    cfg = cfg or split_vae_config()
    train = [it for it in items if it.seen] or list(items)
    if not train:
        raise ValueError("no shapes to train the split VAE on")
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    n_uni = cfg.n_query // 2
    with one_thread(), torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        vae = build_shape_vae(cfg)
        gen = torch.Generator().manual_seed(seed)
        opt = torch.optim.AdamW(vae.parameters(), lr=lr, weight_decay=1e-4)
        vae.train()
        for step in range(steps):
            rng = np.random.default_rng([int(seed), step])
            pick = rng.choice(len(train), size=batch_size, replace=len(train) < batch_size)
            surf, query, occ = [], [], []
            for j in pick:
                s = train[j].samples
                R = sample_rotation(rng) if cfg.pose_aware else np.eye(3)
                n_s = len(s.surface_points)
                i_s = rng.choice(n_s, size=cfg.n_surface, replace=n_s < cfg.n_surface)
                i_u = rng.choice(s.n_uniform, size=n_uni, replace=s.n_uniform < n_uni)
                n_near = len(s.query_points) - s.n_uniform
                i_n = s.n_uniform + rng.choice(n_near, size=cfg.n_query - n_uni, replace=n_near < cfg.n_query - n_uni)
                i_q = np.concatenate([i_u, i_n])
                surf.append(s.surface_points[i_s].astype(np.float64) @ R.T)
                query.append(s.query_points[i_q].astype(np.float64) @ R.T)
                occ.append(s.occupancy[i_q])
            out = vae(torch.from_numpy(np.stack(surf).astype(np.float32)),
                      torch.from_numpy(np.stack(query).astype(np.float32)), gen)
            loss = vae.loss(out, torch.from_numpy(np.stack(occ).astype(np.float32)), n_uni).total
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(vae.parameters(), 1.0)
            opt.step()
    return vae.eval()


@torch.no_grad()
def _encode(vae, cfg, item: ShapeItem, rotations: np.ndarray) -> tuple[torch.Tensor, np.ndarray]:
    """(latent means (P, C), surface points (N, 3) float64 canonical) of one item in P poses."""
    pts = _surface(item.samples, cfg.n_surface)
    surf = np.einsum("pij,nj->pni", rotations, pts).astype(np.float32)            # (P, N, 3)
    mean, _ = vae.encode(torch.from_numpy(surf))
    return mean, pts


@torch.no_grad()
def _ious(vae, mean: torch.Tensor, rotations: np.ndarray, samples, levels: Sequence[float]) -> np.ndarray:
    """(len(levels),) mean IoU over the poses at each logit level, at the uniform query points."""
    q = samples.query_points[:samples.n_uniform].astype(np.float64)
    labels = samples.occupancy[:samples.n_uniform] > 0
    logits = vae.decode(mean, torch.from_numpy(np.einsum("pij,nj->pni", rotations, q).astype(np.float32))).numpy()
    return np.array([np.mean([(p & labels).sum() / max(1, (p | labels).sum()) for p in logits > t])
                     for t in levels], dtype=np.float64)


def item_ious(vae, cfg, item: ShapeItem, *, seed: int, n_poses: int, levels: Sequence[float]) -> np.ndarray:
    """(len(levels),) mean IoU over the poses of one item at each logit level."""
    R = _rotations(cfg, item.name, seed, n_poses)
    mean, _ = _encode(vae, cfg, item, R)
    return _ious(vae, mean, R, item.samples, levels)


def choose_iso_logit(vae, cfg, items: Sequence[ShapeItem], *, seed: int, n_poses: int = N_POSES) -> float:
    """The level of ``ISO_LEVELS`` with the best mean IoU over ``items`` (ties: nearer 0), the
    rule of :func:`lvs6d.model.report.vae_report.evaluate_vae`."""
    if not items:
        raise ValueError("no shapes to choose the iso-level on")
    with one_thread():
        mean_iou = np.mean([item_ious(vae, cfg, it, seed=seed, n_poses=n_poses, levels=ISO_LEVELS) for it in items],
                           axis=0)
    return float(max(zip(ISO_LEVELS, mean_iou), key=lambda tv: (tv[1], -abs(tv[0])))[0])


@torch.no_grad()
def item_errors(vae, cfg, items: Sequence[ShapeItem], *, seed: int, iso_logit: float,
                n_poses: int = N_POSES, resolution: int = MESH_RESOLUTION) -> list[ItemError]:
    """The :class:`~lvs6d.splits.reconstruction.ItemError` of each item, means over its poses
    (torch on one thread)."""
    with one_thread():
        return _item_errors(vae, cfg, items, seed=seed, iso_logit=iso_logit, n_poses=n_poses,
                            resolution=resolution)


def surface_mesh(vae, latent: torch.Tensor, resolution: int, iso_logit: float):
    """(vertices (V, 3) float64 unit-ball frame, faces (F, 3) int64) of the marching-cubes surface
    of ``latent`` (C,) on the full :func:`lvs6d.model.infer.mesh.occupancy_grid` (every in-ball point
    decoded, so nothing thinner than a coarse cell is skipped), at ``iso_logit`` lowered by
    :func:`lvs6d.model.infer.mesh.fallback_level` for a nearly empty field; None when the field has no
    crossing at all."""
    grid = occupancy_grid(vae, latent, resolution)
    level = fallback_level(grid, iso_logit)
    if grid.max() <= level or grid.min() >= level:
        return None
    mcubes = optional_import("mcubes", purpose="reconstruction scores (mesh extraction)", package="PyMCubes",
                             extra="model", pip="pymcubes")
    v, f = mcubes.marching_cubes(np.pad(grid, 1, constant_values=-20.0).astype(np.float64), float(level))
    return (np.asarray(v) - 1.0) * (2.0 / (resolution - 1)) - 1.0, np.asarray(f, dtype=np.int64)


def _item_errors(vae, cfg, items, *, seed, iso_logit, n_poses, resolution) -> list[ItemError]:

    out = []
    for it in items:
        R = _rotations(cfg, it.name, seed, n_poses)
        mean, pts = _encode(vae, cfg, it, R)
        iou = float(_ious(vae, mean, R, it.samples, (iso_logit,))[0])
        gt = pts[:N_CHAMFER_POINTS]
        rng = measure_rng(seed, f"chamfer/{it.name}")
        cds = []
        for p in range(n_poses):
            mesh = surface_mesh(vae, mean[p], resolution, iso_logit)
            if mesh is None or len(mesh[1]) == 0:
                cds.append(EMPTY_CHAMFER)
                continue
            pred = sample_surface(mesh[0], mesh[1], N_CHAMFER_POINTS, rng).points @ R[p]  # back to canonical
            cds.append(0.5 * (float(directed_distances_m(pred, gt).mean())
                              + float(directed_distances_m(gt, pred).mean())))
        out.append(ItemError(name=it.name, category=it.category, seen=it.seen, chamfer=float(np.mean(cds)), iou=iou))
    return out


@dataclass
class VAEReconstructor:
    """A :data:`~lvs6d.splits.reconstruction.Reconstructor`: items in, errors of the items a
    category is scored on out. ``checkpoint`` None trains the split VAE on the seen items at each
    call; otherwise that checkpoint's VAE is used. ``info`` describes the last call (JSON-ready)."""

    seed: int = 0
    steps: int = VAE_STEPS
    checkpoint: str | None = None
    n_poses: int = N_POSES
    resolution: int = MESH_RESOLUTION
    info: dict = field(default_factory=dict)

    def __call__(self, items: Sequence[ShapeItem]) -> list[ItemError]:
        t0 = time.perf_counter()
        if self.checkpoint is None:
            cfg = split_vae_config()
            vae = train_split_vae(items, seed=self.seed, steps=self.steps, cfg=cfg)
            t_train = time.perf_counter() - t0
            seen = [it for it in items if it.seen] or list(items)
            iso = choose_iso_logit(vae, cfg, seen, seed=self.seed, n_poses=self.n_poses)
            source = {"vae": "trained", "steps": int(self.steps), "batch_size": BATCH_SIZE, "lr": LR,
                      "config": dict(SPLIT_VAE), "iso_logit_from": "seen instances", "train_seconds": t_train}
        else:
            vae, cfg, iso, source = load_split_vae(self.checkpoint)
        scored = items_to_score(items)
        errors = item_errors(vae, cfg, scored, seed=self.seed, iso_logit=iso, n_poses=self.n_poses,
                             resolution=self.resolution)
        self.info = {**source, "iso_logit": float(iso), "n_poses": int(self.n_poses),
                     "mesh_resolution": int(self.resolution), "seed": int(self.seed),
                     "seconds": time.perf_counter() - t0}
        return errors


def load_split_vae(path: str | Path):
    """(VAE in eval mode, its ShapeVAEConfig, its iso-level, a JSON-ready description) from a
    ``vae`` or ``unipr`` checkpoint (the safe loader: tensors and plain data only), or the
    packaged model's for ``"bundled"``."""
    name = str(path)
    if name == BUNDLED:
        found = bundled_checkpoint("detector")
        if found is None:
            raise FileNotFoundError("--vae bundled: this install ships no bundled model")
        path = found
    path = Path(path)
    vae, cfg, _ = load_vae(path)
    if cfg.vae.normalisation != "sphere":
        raise ValueError(f"{path}: a {cfg.vae.normalisation!r}-normalised VAE; the split scores shapes "
                         "in the spherical voxel space")
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return vae, cfg.vae, float(cfg.mesh_iso_logit), {"vae": name if name == BUNDLED else path.name,
                                                      "sha256": digest, "iso_logit_from": "checkpoint"}


def build_reconstructor(*, seed: int = 0, steps: int = VAE_STEPS, checkpoint: str | None = None,
                        n_poses: int = N_POSES) -> VAEReconstructor:
    """Factory: the reconstructor ``lvs6d split --score reconstruction`` uses."""
    return VAEReconstructor(seed=int(seed), steps=int(steps), checkpoint=checkpoint, n_poses=int(n_poses))
