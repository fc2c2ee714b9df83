"""Checkpoints: one ``torch.save`` file holding the config, the weights and the training state.

A VAE checkpoint (``kind = "vae"``) holds the VAE; a detector checkpoint (``kind = "unipr"``)
holds the whole UniPR module, frozen VAE included, so that ``lvs6d predict`` needs that one
file; a box classifier checkpoint (``kind = "classifier"``, :mod:`lvs6d.model.nets.classifier`) holds
the classifier, frozen backbone included, with a plain-dict config (its own, checked on load by
:func:`lvs6d.model.nets.classifier.classifier_config`) and the category names in ``extra``. All carry
``config`` (:func:`lvs6d.model.config.config_to_dict`), ``step``, the optimiser and scheduler
states (for resume) and ``extra`` (e.g. the latent bank that names categories). Files are
written to a temporary name beside the target and renamed.

Loading never runs code from the file: ``torch.load(weights_only=True)`` unpickles tensors and
plain containers only, so a crafted checkpoint is refused with a message, not executed.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import pickle
from pathlib import Path

import numpy as np
import torch

from lvs6d.config import ConfigError
from lvs6d.model.config import ModelConfig, config_from_dict, config_to_dict
from lvs6d.model.nets.classifier import (
    arch_of,
    build_box_classifier,
    category_names_of,
    check_extent_prior,
    classifier_config,
)
from lvs6d.model.nets.pretrained import without_pretrained_weights
from lvs6d.model.nets.unipr import build_unipr
from lvs6d.model.nets.vae import build_shape_vae

FORMAT = "lvs6d-unipr-checkpoint"
KINDS = ("vae", "unipr", "classifier")
# Checkpoints written before the latent bank became tensors hold plain float32 / int64 numpy
# arrays: these rebuild an array and nothing else (object arrays still need refused globals).
_NUMPY_ARRAYS = [np.core.multiarray._reconstruct, np.ndarray, np.dtype,
                 np.dtypes.Float32DType, np.dtypes.Int64DType]


def save_checkpoint(path: str | Path, *, kind: str, cfg: ModelConfig | dict, model: torch.nn.Module, step: int,
                    optimizer=None, scheduler=None, extra: dict | None = None) -> Path:
    """Write a checkpoint atomically; returns its path. ``cfg``: a ModelConfig, or for
    ``kind = "classifier"`` the classifier's plain config dict."""
    if kind not in KINDS:
        raise ValueError(f"checkpoint kind must be one of {KINDS}, got {kind!r}")
    if (kind == "classifier") != isinstance(cfg, dict):
        raise ValueError(f"a {kind} checkpoint takes a {'dict' if kind == 'classifier' else 'ModelConfig'} config")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {"format": FORMAT, "kind": kind, "config": dict(cfg) if kind == "classifier" else config_to_dict(cfg),
             "step": int(step),
             "model": model.state_dict(),
             "optimizer": optimizer.state_dict() if optimizer is not None else None,
             "scheduler": scheduler.state_dict() if scheduler is not None else None,
             "extra": extra or {}}
    return _write_atomic(state, path)


def _write_atomic(state: dict, path: Path) -> Path:
    """``torch.save`` to a temporary name beside ``path``, then rename: never a half-written file."""
    tmp = path.with_name(f".{path.name}.part{os.getpid()}")
    try:
        torch.save(state, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def load_checkpoint(path: str | Path, *, kind: str | None = None, map_location="cpu") -> dict:
    """Read a checkpoint; ValueError naming the file if it is not one (of ``kind``)."""
    state = _read_state(Path(path), kind, map_location)
    if state["kind"] == "classifier":
        state["config"] = classifier_config(state["config"], str(path))
    else:
        state["config"] = checked_config(state["config"], path)
    return state


def checked_config(data, path) -> ModelConfig:
    """A checkpoint's model config, validated like the run config before anything is built from
    it (every size-like field has an upper bound): ConfigError naming the file and the dotted
    key, e.g. ``ck.pt: model config: mesh_resolution: 5000 is above the maximum 256``."""
    try:
        return config_from_dict(data)
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None


def _read_state(path: Path, kind: str | None = None, map_location="cpu") -> dict:
    """The checkpoint dict as stored (its config a plain dict), read safely; ValueError naming
    the file if it is not a checkpoint (of ``kind``)."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such checkpoint")
    try:
        # weights_only: a checkpoint is untrusted input (a download, a colleague's file). Only
        # tensors and plain data are unpickled; anything that would construct another Python
        # object, and so could run code, is refused before it is built.
        with torch.serialization.safe_globals(_NUMPY_ARRAYS):  # plain arrays of older checkpoints
            state = torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as e:
        text = str(e)
        if "Unsupported operand" in text or "Weights only load failed" not in text:
            raise ValueError(f"{path}: not a readable checkpoint (not a torch pickle)") from None
        why = next((ln.strip() for ln in text.splitlines() if "GLOBAL" in ln or "Can only build" in ln),
                   "an object the safe loader does not build")
        raise ValueError(f"{path}: refused: the file holds Python objects other than tensors and plain "
                         f"data, which could run code when loaded ({why[:200]})") from None
    except Exception as e:  # a truncated or foreign file
        raise ValueError(f"{path}: not a readable checkpoint ({type(e).__name__}: {e})") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise ValueError(f"{path}: not an lvs6d UniPR checkpoint")
    if state.get("kind") not in KINDS:
        raise ValueError(f"{path}: unknown checkpoint kind {str(state.get('kind'))[:40]!r} (one of {KINDS})")
    if kind is not None and state["kind"] != kind:
        raise ValueError(f"{path}: a {state['kind']} checkpoint, expected a {kind} one")
    return state


def update_checkpoint(path: str | Path, *, config: dict | None = None, extra: dict | None = None) -> Path:
    """Rewrite a checkpoint with some top-level ``config`` fields and ``extra`` entries replaced
    (e.g. the iso-level chosen after training); atomic like :func:`save_checkpoint`."""
    path = Path(path)
    state = _read_state(path)                  # refuses what is not a safe checkpoint
    state["config"] = {**state["config"], **(config or {})}
    state["extra"] = {**(state.get("extra") or {}), **(extra or {})}
    if state["kind"] != "classifier":
        checked_config(state["config"], path)  # a bad field fails here, before the file changes
    return _write_atomic(state, path)


# A packed checkpoint (:func:`pack_checkpoint`) leaves out the weights under this prefix: the
# frozen EfficientNet-Lite0, whose ImageNet weights come with `pip install` (the `model` extra).
PACKAGE_BACKBONE_PREFIX = "backbone."


def state_digest(weights: dict) -> str:
    """sha256 over the names, shapes, dtypes and bytes of a state dict's tensors, in name order."""
    h = hashlib.sha256()
    for k in sorted(weights):
        t = weights[k].detach().cpu().contiguous().reshape(-1)
        h.update(f"{k}|{tuple(t.shape)}|{t.dtype}|".encode())
        h.update(t.view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    return h.hexdigest()


def _omitted(state: dict) -> dict | None:
    """The ``omitted_weights`` record of a packed checkpoint (prefix, digest), or None."""
    rec = (state.get("extra") or {}).get("omitted_weights")
    return rec if isinstance(rec, dict) else None


def _weights_source(state: dict):
    """Build context of a checkpoint's model: no weights file read when the file holds every
    weight; the package's pretrained backbone read when it was left out (packed)."""
    return contextlib.nullcontext() if _omitted(state) else without_pretrained_weights()


def _load_weights(model: torch.nn.Module, state: dict, path) -> None:
    """Load ``state["model"]`` into ``model``; for a packed checkpoint, check that the backbone
    the package supplied is the one the model was trained with (its digest). ValueError naming
    the file when the weights do not fit."""
    weights = state["model"]
    if not isinstance(weights, dict) or not all(torch.is_tensor(v) for v in weights.values()):
        raise ValueError(f"{path}: the model entry is not a state dict")
    rec = _omitted(state)
    try:
        res = model.load_state_dict(weights, strict=rec is None)
    except RuntimeError as e:
        first = str(e).splitlines()[1].strip() if len(str(e).splitlines()) > 1 else str(e)
        raise ValueError(f"{path}: the weights do not fit the model config ({first[:200]})") from None
    if rec is None:
        return
    prefix = str(rec.get("prefix", ""))
    bad = [k for k in res.missing_keys if not k.startswith(prefix)] + list(res.unexpected_keys)
    if bad:
        raise ValueError(f"{path}: the weights do not fit the model config (e.g. {bad[0]!r})")
    supplied = {k: v for k, v in model.state_dict().items() if k.startswith(prefix)}
    if state_digest(supplied) != rec.get("digest"):
        raise ValueError(f"{path}: the installed pretrained backbone differs from the one this model was "
                         f"trained with (digest of the '{prefix}*' weights); reinstall the model extra "
                         f"at the versions of constraints.txt")


def pack_checkpoint(src: str | Path, dst: str | Path) -> Path:
    """A checkpoint for shipping: ``src`` without its optimiser and scheduler state and, when the
    frozen backbone is the package's EfficientNet-Lite0, without its weights (their digest kept,
    checked on load). What it predicts is what ``src`` predicts."""
    raw = _read_state(Path(src))
    raw["optimizer"] = raw["scheduler"] = None
    if raw["kind"] == "classifier":
        classifier_config(raw["config"], str(src))      # a bad config fails before anything is written
        det = None
    else:
        det = checked_config(raw["config"], src).detector
    from_package = (raw["kind"] == "classifier" or
                    (raw["kind"] == "unipr" and det.backbone == "efficientnet_lite0"
                     and det.backbone_frozen and not det.backbone_checkpoint))
    if from_package and not _omitted(raw):
        backbone = {k: v for k, v in raw["model"].items() if k.startswith(PACKAGE_BACKBONE_PREFIX)}
        raw["model"] = {k: v for k, v in raw["model"].items() if not k.startswith(PACKAGE_BACKBONE_PREFIX)}
        raw["extra"] = {**raw.get("extra", {}),
                        "omitted_weights": {"prefix": PACKAGE_BACKBONE_PREFIX, "digest": state_digest(backbone)}}
    dst = Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    return _write_atomic(raw, dst)


def load_vae(path: str | Path, map_location="cpu"):
    """(VAE in eval mode, its ModelConfig, the checkpoint dict) from a VAE or UniPR checkpoint."""
    state = load_checkpoint(path, map_location=map_location)
    if state["kind"] == "classifier":
        raise ValueError(f"{path}: a classifier checkpoint, expected a vae or unipr one")
    cfg = state["config"]
    vae = build_shape_vae(cfg.vae)
    weights = state["model"]
    if state["kind"] == "unipr":
        weights = {k[4:]: v for k, v in weights.items() if k.startswith("vae.")}
    vae.load_state_dict(weights)
    return vae.eval(), cfg, state


def load_unipr(path: str | Path, map_location="cpu"):
    """(UniPR in eval mode, its ModelConfig, the checkpoint dict) from a UniPR checkpoint."""
    state = load_checkpoint(path, kind="unipr", map_location=map_location)
    with _weights_source(state):  # every weight is in the file, or all but the package's frozen backbone
        model = build_unipr(state["config"])
    _load_weights(model, state, path)
    model.freeze_vae()
    return model.eval(), state["config"], state


def load_classifier(path: str | Path, map_location="cpu"):
    """(BoxClassifier in eval mode, its config dict, the checkpoint dict) from a classifier
    checkpoint; ValueError naming the file when its weights do not fit its config."""
    state = load_checkpoint(path, kind="classifier", map_location=map_location)
    cfg = state["config"]
    state["extra"]["category_names"] = category_names_of(state["extra"], cfg["n_classes"], str(path))
    if state["extra"].get("extent_prior") is not None:
        state["extra"]["extent_prior"] = check_extent_prior(state["extra"]["extent_prior"],
                                                            f"{path}: extra")
    with _weights_source(state):
        model = build_box_classifier(cfg["n_classes"], arch_of(cfg))
    _load_weights(model, state, path)
    return model.eval(), cfg, state
