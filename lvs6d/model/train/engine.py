"""Training loops: the shape VAE on ``ShapeSampleDataset``, the detector on ``StereoSceneDataset``.

Both use AdamW with a linear warm-up and a cosine decay (per step), gradient-norm clipping,
a CSV loss log (``OUT/log.csv``, appended on resume), a progress line every ``log_every``
steps, and a checkpoint (``OUT/checkpoint.pt``, config inside) every ``checkpoint_every`` steps
and at the end; ``resume=True`` continues from ``OUT/checkpoint.pt`` (weights, optimiser,
scheduler, step). The detector's VAE comes from a VAE checkpoint and stays frozen in eval mode.
A run holds an exclusive ``flock`` on ``OUT/.lvs6d-train.lock`` while it trains: a second run
into the same folder (a resumed one included) is refused before it writes anything, and the
kernel drops the lock when a run dies, ``kill -9`` included.
"""

from __future__ import annotations

import csv
import fcntl
import math
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from lvs6d.dataset.runlock import try_flock
from lvs6d.loaders import ItemContents, StereoSceneDataset, collate_stereo
from lvs6d.loaders.shape_dataset import ShapeSampleDataset, shape_sample_paths
from lvs6d.model.config import ModelConfig, TrainConfig
from lvs6d.model.io.checkpoint import load_checkpoint, load_vae, save_checkpoint
from lvs6d.model.nets.unipr import build_unipr
from lvs6d.model.nets.vae import build_shape_vae
from lvs6d.model.train.criterion import build_criterion
from lvs6d.model.train.targets import LatentCache, ShapeQueryBank, build_target_builder
from lvs6d.shapes.partial import PartialViews

CHECKPOINT = "checkpoint.pt"
LOG = "log.csv"
LOCK = ".lvs6d-train.lock"
# Latent means (with their categories) a detector checkpoint keeps to name predictions.
LATENT_BANK_SIZE = 4096
# Loss terms shown on the progress line (all of them go to the CSV log).
PROGRESS_KEYS = ("loss", "loss_focal", "loss_uvd", "loss_scale", "loss_kl", "loss_occ", "loss_rot", "loss_depth",
                 "bce_uniform", "bce_near", "kl")


def warmup_cosine(step: int, *, warmup: int, total: int, min_ratio: float) -> float:
    """Learning-rate factor at ``step``: linear 0 -> 1 over ``warmup``, cosine 1 -> ``min_ratio`` to ``total``."""
    if step < warmup:
        return (step + 1) / warmup
    t = min(1.0, (step - warmup) / max(1, total - warmup))
    return min_ratio + (1 - min_ratio) * 0.5 * (1 + math.cos(math.pi * t))


def make_optimizer(params, tc: TrainConfig):
    opt = torch.optim.AdamW(params, lr=tc.lr, weight_decay=tc.weight_decay)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: warmup_cosine(s, warmup=tc.warmup_steps, total=tc.steps, min_ratio=tc.min_lr_ratio))
    return opt, sched


@dataclass(frozen=True)
class TrainRun:
    """How this process runs a training (the same for the VAE and the detector).

    Attributes
    ----------
    resume : bool
        Continue from ``OUT/checkpoint.pt`` when it exists (else start at step 0).
    device : str
        Torch device of the model and batches ("cpu", "cuda", ...).
    progress : callable or None
        Called with one line of text per logged step (None: silent). Printing is the caller's.
    """

    resume: bool = False
    device: str = "cpu"
    progress: Callable[[str], None] | None = print


@dataclass(frozen=True)
class _Trainee:
    """What one optimisation loop trains: the model, its trained parameters, the checkpoint kind,
    the batch stream, the loss of a batch (``step_fn(batch, step) -> {"loss": ..., ...}``) and
    the checkpoint's extra entries (``extra_fn() -> dict``)."""

    model: torch.nn.Module
    params: list
    kind: str
    batches: object
    step_fn: Callable
    extra_fn: Callable[[], dict] = dict


@dataclass(frozen=True)
class TrainResult:
    """Where a run left its files and how it ended."""

    checkpoint: Path
    log: Path
    steps: int
    last_losses: dict
    seconds: float


class CSVLog:
    """Appends one row per logged step; the header is the first row's keys."""

    def __init__(self, path: Path, fresh: bool) -> None:
        self.path = path
        if fresh and path.exists():
            path.unlink()
        self.fields: list[str] | None = None
        if path.exists():
            with open(path, newline="") as f:
                self.fields = next(csv.reader(f), None)

    def write(self, row: dict) -> None:
        if self.fields is None:
            self.fields = list(row)
            with open(self.path, "w", newline="") as f:
                csv.writer(f).writerow(self.fields)
        with open(self.path, "a", newline="") as f:
            csv.writer(f).writerow([f"{row.get(k, float('nan')):.6g}" if isinstance(row.get(k), float)
                                    else row.get(k, "") for k in self.fields])


def _forever(loader, set_epoch: Callable[[int], None] | None):
    epoch = 0
    while True:
        if set_epoch:
            set_epoch(epoch)
        for batch in loader:
            yield batch
        epoch += 1


@contextmanager
def training_lock(out_dir: Path):
    """Hold the exclusive lock of the run folder ``out_dir`` (module doc); RuntimeError naming the
    folder when another live run holds it."""

    path = out_dir / LOCK
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        if not try_flock(fd, fcntl.LOCK_EX, path, 0.0):
            raise RuntimeError(f"{out_dir}: another training run is writing this folder (it holds {path}); "
                               f"wait for it to end, or train into another --out")
        yield
    finally:
        os.close(fd)          # closing the descriptor releases the lock


def _loop(trainee: _Trainee, *, cfg: ModelConfig, tc: TrainConfig, out_dir: Path, run: TrainRun) -> TrainResult:
    out_dir.mkdir(parents=True, exist_ok=True)
    with training_lock(out_dir):
        return _locked_loop(trainee, cfg=cfg, tc=tc, out_dir=out_dir, run=run)


def _locked_loop(trainee: _Trainee, *, cfg: ModelConfig, tc: TrainConfig, out_dir: Path, run: TrainRun) -> TrainResult:
    model, params, kind, batches = trainee.model, trainee.params, trainee.kind, trainee.batches
    step_fn, extra_fn, resume, progress = trainee.step_fn, trainee.extra_fn, run.resume, run.progress
    ckpt = out_dir / CHECKPOINT
    opt, sched = make_optimizer(params, tc)
    step = 0
    if resume and ckpt.is_file():
        state = load_checkpoint(ckpt, kind=kind)
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        step = state["step"]
        if progress:
            progress(f"resumed {ckpt} at step {step}")
    log = CSVLog(out_dir / LOG, fresh=step == 0)
    t0, last, losses = time.time(), time.time(), {}
    model.train()
    while step < tc.steps:
        batch = next(batches)
        losses = step_fn(batch, step)
        opt.zero_grad(set_to_none=True)
        losses["loss"].backward()
        gnorm = torch.nn.utils.clip_grad_norm_(params, tc.grad_clip) if tc.grad_clip > 0 else torch.tensor(0.0)
        opt.step()
        sched.step()
        step += 1
        row = {"step": step, "lr": float(sched.get_last_lr()[0]), "grad_norm": float(gnorm),
               **{k: float(v.detach()) for k, v in losses.items()}, "seconds": float(time.time() - t0)}
        log.write(row)
        if progress and (step % tc.log_every == 0 or step == tc.steps):
            rate = tc.log_every / max(time.time() - last, 1e-9)
            last = time.time()
            main = " ".join(f"{k} {row[k]:.4f}" for k in PROGRESS_KEYS if k in row)
            progress(f"step {step}/{tc.steps} {main} lr {row['lr']:.2e} {rate:.2f} steps/s "
                     f"eta {(tc.steps - step) / max(rate, 1e-9) / 60:.1f} min")
        if step % tc.checkpoint_every == 0 or step == tc.steps:
            save_checkpoint(ckpt, kind=kind, cfg=cfg, model=model, step=step, optimizer=opt, scheduler=sched,
                            extra=extra_fn())
    model.eval()
    return TrainResult(checkpoint=ckpt, log=out_dir / LOG, steps=step,
                       last_losses={k: float(v.detach()) for k, v in losses.items()}, seconds=time.time() - t0)


def train_vae(dataset_dir: str | Path, out_dir: str | Path, cfg: ModelConfig, *, run: TrainRun = TrainRun(),
              paths: list | None = None, objects: str = "train") -> TrainResult:
    """Train the shape VAE on ``DATASET/shapes``: the shapes of the seen instances (``objects``
    "train", the default), the unseen ones ("test") or all; ``paths``: explicit npz files instead.
    ``run``: resume, device and progress (:class:`TrainRun`)."""
    tc, v, device = cfg.train_vae, cfg.vae, run.device
    torch.manual_seed(tc.seed)
    kw = dict(seed=tc.seed, n_surface=v.n_surface, n_query=v.n_query, pose_aware=v.pose_aware,
              normalisation=v.normalisation, samples_per_model=max(1, tc.batch_size),
              partial=PartialViews(fraction=v.partial_fraction, margin=v.partial_margin))
    ds = ShapeSampleDataset(paths or shape_sample_paths(dataset_dir, objects), **kw)
    loader = torch.utils.data.DataLoader(ds, batch_size=tc.batch_size, shuffle=True, drop_last=len(ds) >= tc.batch_size,
                                         num_workers=tc.num_workers, generator=torch.Generator().manual_seed(tc.seed))
    model = build_shape_vae(v).to(device)
    gen = torch.Generator().manual_seed(tc.seed)
    n_uni = v.n_query // 2

    def step_fn(batch, step):
        out = model(batch["surface_points"].to(device), batch["query_points"].to(device), gen)
        L = model.loss(out, batch["occupancy"].to(device), n_uni)
        return {"loss": L.total, "bce_uniform": L.bce_uniform, "bce_near": L.bce_near, "kl": L.kl}

    trainee = _Trainee(model=model, params=list(model.parameters()), kind="vae",
                       batches=_forever(loader, ds.set_epoch), step_fn=step_fn)
    return _loop(trainee, cfg=cfg, tc=tc, out_dir=Path(out_dir), run=run)


def train_detector(dataset_dir: str | Path, out_dir: str | Path, cfg: ModelConfig, *, vae_checkpoint: str | Path,
                   split: str = "train", max_frames: int | None = None, run: TrainRun = TrainRun()) -> TrainResult:
    """Train the detector on ``DATASET/SPLIT`` with the frozen VAE of ``vae_checkpoint``; ``max_frames``:
    only the first frames of the split; ``run``: resume, device and progress (:class:`TrainRun`).

    The model's VAE section comes from the VAE checkpoint (it must match what it was trained with),
    and so does ``mesh_iso_logit`` when ``lvs6d train-vae`` chose one from the data.
    """
    vae, vae_cfg, vae_state = load_vae(vae_checkpoint)
    cfg = replace(cfg, vae=vae_cfg.vae)
    if "iso_logit_from_data" in vae_state["extra"]:  # the level `lvs6d train-vae` chose for this VAE
        cfg = replace(cfg, mesh_iso_logit=float(vae_state["extra"]["iso_logit_from_data"]))
    tc, d, device = cfg.train, cfg.detector, run.device
    torch.manual_seed(tc.seed)
    ds = StereoSceneDataset(dataset_dir, split=split, resize=d.input_hw, n_shape_points=cfg.vae.n_surface,
                            contents=ItemContents(with_depth=d.dense_disparity))
    if max_frames is not None:
        ds = torch.utils.data.Subset(ds, list(range(min(max_frames, len(ds)))))
    if len(ds) == 0:
        raise ValueError(f"{dataset_dir}/{split}: no frames to train on")
    meta = (ds.dataset if max_frames is not None else ds).meta
    names = {int(i): str(n) for n, i in meta.category_ids.items()}
    loader = torch.utils.data.DataLoader(ds, batch_size=tc.batch_size, shuffle=True, collate_fn=collate_stereo,
                                         num_workers=tc.num_workers, drop_last=len(ds) >= tc.batch_size,
                                         generator=torch.Generator().manual_seed(tc.seed))
    if tc.epochs > 0:  # train.epochs over the split replaces train.steps
        tc = replace(tc, steps=tc.epochs * len(loader))
        cfg = replace(cfg, train=tc)
    model = build_unipr(cfg, vae=vae).to(device)
    criterion = build_criterion(cfg, model.vae)
    targets_of = build_target_builder(cfg, model.vae, ShapeQueryBank(dataset_dir), LatentCache())
    rng = np.random.default_rng(tc.seed)
    gen = torch.Generator().manual_seed(tc.seed)
    bank: list[tuple] = []  # (latent mean (C,), category_id): names predictions by the nearest one
    ckpt = Path(out_dir) / CHECKPOINT
    if run.resume and ckpt.is_file():
        lb = load_checkpoint(ckpt, kind="unipr")["extra"].get("latent_bank")
        if lb is not None:
            bank.extend(zip(lb["latent"], lb["category_id"].tolist()))

    def step_fn(batch, step):
        batch = {k: (v.to(device) if torch.is_tensor(v) else v) for k, v in batch.items()}
        targets = targets_of(batch, rng)
        for t in targets:
            for z, c in zip(t["latent_mean"].cpu().numpy(), t["category_id"].cpu().tolist()):
                if len(bank) < LATENT_BANK_SIZE:
                    bank.append((z, int(c)))
        layers = model(batch["image_left"], batch["image_right"], batch["K"], batch["baseline_m"])
        return criterion(layers, targets, gen)

    def extra():
        if not bank:
            return {"latent_bank": None, "category_names": names}
        # Tensors, not numpy arrays: checkpoints are read with torch.load(weights_only=True).
        z = torch.from_numpy(np.stack([np.asarray(v[0]) for v in bank]).astype(np.float32))
        c = torch.tensor([v[1] for v in bank], dtype=torch.int64)
        return {"latent_bank": {"latent": z, "category_id": c}, "category_names": names}

    trainee = _Trainee(model=model, params=model.detector_parameters(), kind="unipr",
                       batches=_forever(loader, None), step_fn=step_fn, extra_fn=extra)
    return _loop(trainee, cfg=cfg, tc=tc, out_dir=Path(out_dir), run=run)
