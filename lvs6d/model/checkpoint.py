"""Checkpoints: one ``torch.save`` file holding the config, the weights and the training state.

A VAE checkpoint (``kind = "vae"``) holds the VAE; a detector checkpoint (``kind = "unipr"``)
holds the whole UniPR module, frozen VAE included, so that ``lvs6d predict`` needs that one
file. Both carry ``config`` (:func:`lvs6d.model.config.config_to_dict`), ``step``, the
optimiser and scheduler states (for resume) and ``extra`` (e.g. the latent bank that names
categories). Files are written to a temporary name beside the target and renamed.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from lvs6d.model.config import ModelConfig, config_from_dict, config_to_dict

FORMAT = "lvs6d-unipr-checkpoint"
KINDS = ("vae", "unipr")


def save_checkpoint(path: str | Path, *, kind: str, cfg: ModelConfig, model: torch.nn.Module, step: int,
                    optimizer=None, scheduler=None, extra: dict | None = None) -> Path:
    """Write a checkpoint atomically; returns its path."""
    if kind not in KINDS:
        raise ValueError(f"checkpoint kind must be one of {KINDS}, got {kind!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {"format": FORMAT, "kind": kind, "config": config_to_dict(cfg), "step": int(step),
             "model": model.state_dict(),
             "optimizer": optimizer.state_dict() if optimizer is not None else None,
             "scheduler": scheduler.state_dict() if scheduler is not None else None,
             "extra": extra or {}}
    tmp = path.with_name(f".{path.name}.part{os.getpid()}")
    try:
        torch.save(state, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def load_checkpoint(path: str | Path, *, kind: str | None = None, map_location="cpu") -> dict:
    """Read a checkpoint; ValueError naming the file if it is not one (of ``kind``)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such checkpoint")
    try:
        state = torch.load(path, map_location=map_location, weights_only=False)
    except Exception as e:  # a truncated or foreign file
        raise ValueError(f"{path}: not a readable checkpoint ({type(e).__name__}: {e})") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise ValueError(f"{path}: not an lvs6d UniPR checkpoint")
    if kind is not None and state["kind"] != kind:
        raise ValueError(f"{path}: a {state['kind']} checkpoint, expected a {kind} one")
    state["config"] = config_from_dict(state["config"])
    return state


def load_vae(path: str | Path, map_location="cpu"):
    """(VAE in eval mode, its ModelConfig, the checkpoint dict) from a VAE or UniPR checkpoint."""
    from lvs6d.model.vae import build_shape_vae

    state = load_checkpoint(path, map_location=map_location)
    cfg = state["config"]
    vae = build_shape_vae(cfg.vae)
    weights = state["model"]
    if state["kind"] == "unipr":
        weights = {k[4:]: v for k, v in weights.items() if k.startswith("vae.")}
    vae.load_state_dict(weights)
    return vae.eval(), cfg, state


def load_unipr(path: str | Path, map_location="cpu"):
    """(UniPR in eval mode, its ModelConfig, the checkpoint dict) from a UniPR checkpoint."""
    from lvs6d.model.unipr import build_unipr

    state = load_checkpoint(path, kind="unipr", map_location=map_location)
    model = build_unipr(state["config"])
    model.load_state_dict(state["model"])
    model.freeze_vae()
    return model.eval(), state["config"], state


def build_checkpoint_loader(kind: str):
    """Factory: the loader of checkpoints of ``kind`` ("vae" or "unipr")."""
    return {"vae": load_vae, "unipr": load_unipr}[kind]
