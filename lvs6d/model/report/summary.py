"""What a model configuration builds: parts with trainable / frozen parameter counts, and every
setting that decides training (input size, matcher costs, loss weights, optimiser).

The model is built on the ``meta`` device (shapes only: no memory, no weights read, so the
``paper`` preset's DINOv2 ViT-B/14 needs no checkpoint file here). A part is *frozen* when its
parameters get no gradient in detector training: the VAE (always), and the backbone with
``detector.backbone_frozen``. The report also lists prediction's post-processing pipeline, its
stages in the order they run with their mode (``auto`` / ``on`` / ``off``), what ``auto`` waits
for and their parameters (:func:`lvs6d.model.infer.postprocess.describe_postprocess`). ``lvs6d
describe`` prints this as tables and as JSON.
"""

from __future__ import annotations

from typing import Any

import torch

from lvs6d.model.config import ModelConfig, config_to_dict
from lvs6d.model.infer.postprocess import describe_postprocess
from lvs6d.model.infer.postprocess_config import PostprocessConfig
from lvs6d.model.nets.unipr import build_unipr

# The top-level parts of UniPR, in build order (absent optional parts are left out).
PARTS = ("backbone", "neck", "triplane", "decoder", "heads", "proposals", "dense_disparity", "vae")


def part_parameters(cfg: ModelConfig) -> dict[str, dict[str, int]]:
    """Per part of :func:`~lvs6d.model.nets.unipr.build_unipr`: ``{"trainable": n, "frozen": n}``
    parameter counts in detector training."""
    with torch.device("meta"):
        model = build_unipr(cfg)
    out = {}
    for name in PARTS:
        part = getattr(model, name, None)
        if part is None:
            continue
        trainable = frozen = 0
        for p in part.parameters():
            if p.requires_grad and name != "vae":
                trainable += p.numel()
            else:
                frozen += p.numel()
        out[name] = {"trainable": trainable, "frozen": frozen}
    return out


def describe_config(cfg: ModelConfig, *, parameters: bool = True,
                    postprocess: PostprocessConfig = PostprocessConfig()) -> dict[str, Any]:
    """A flat, JSON-ready summary of ``cfg`` (see the module docstring) and, under
    ``"postprocess"``, the stages of the pipeline ``postprocess`` builds, in order; ``parameters``
    False skips building the model."""
    d, L, tr = cfg.detector, cfg.loss, cfg.train
    out: dict[str, Any] = {
        "preset": cfg.name,
        "input_hw": list(d.input_hw),
        "backbone": d.backbone + (f"_{d.dinov2_arch}" + (f"_reg{d.dinov2_registers}" if d.dinov2_registers else "")
                                  if d.backbone == "dinov2" else ""),
        "backbone_frozen": bool(d.backbone_frozen),
        "backbone_layers": list(d.backbone_layers),
        "feature_levels": max(1, len(d.backbone_layers)),
        "dim": d.dim, "heads": d.heads,
        "tpv_uvd": [d.tpv_u, d.tpv_v, d.tpv_d],
        "pillar_points": list(d.pillar_points_planes) or [d.pillar_points] * 3,
        "sample_points": d.sample_points,
        "tpv_self_attention": d.tpv_self_attention,
        "encoder_ffn_dim": d.ffn_dim,
        "encoder_layers": d.encoder_layers,
        "decoder_layers": d.decoder_layers,
        "decoder_cross": d.decoder_cross,
        "decoder_ffn_dim": d.decoder_ffn_dim or d.ffn_dim,
        "decoder_refine": bool(d.decoder_refine),
        "num_queries": d.n_queries,
        "depth_range_m": [d.z_min_m, d.z_max_m],
        "dropout": d.dropout,
        "grid_mask": d.grid_mask,
        "latent_dim": cfg.vae.latent_dim,
        "vae_width": cfg.vae.width, "vae_blocks": cfg.vae.decoder_depth, "vae_latent_tokens": cfg.vae.n_latent_tokens,
        "cost_class": L.cost_class, "cost_l1": L.cost_l1, "box_space": L.box_space,
        "w_cls": L.w_class, "w_l1": L.w_uvd, "w_scale": L.w_scale, "w_kl": L.w_kl, "w_occ": L.w_occ,
        "focal_alpha": L.focal_alpha, "focal_gamma": L.focal_gamma, "aux_loss": bool(L.aux_loss),
        "other_loss_weights": {k: getattr(L, k) for k in ("w_rot", "w_heat", "w_offset", "w_disp", "w_depth")},
        "optimizer": "AdamW",
        "lr": tr.lr, "weight_decay": tr.weight_decay, "grad_clip": tr.grad_clip, "epochs": tr.epochs,
        "steps": tr.steps, "batch_size": tr.batch_size, "warmup_steps": tr.warmup_steps,
        "min_lr_ratio": tr.min_lr_ratio, "schedule": "linear warm-up, cosine",
        "vae_train": {k: v for k, v in config_to_dict(cfg)["train_vae"].items()
                      if k in ("steps", "batch_size", "lr", "weight_decay", "grad_clip")},
        "mesh_resolution": cfg.mesh_resolution, "mesh_iso_logit": cfg.mesh_iso_logit,
        "score_threshold": cfg.score_threshold,
        "postprocess": describe_postprocess(postprocess),
    }
    if parameters:
        parts = part_parameters(cfg)
        out["parts"] = parts
        det = [v for k, v in parts.items() if k != "vae"]
        out["detector_trainable"] = sum(v["trainable"] for v in det)
        out["detector_frozen"] = sum(v["frozen"] for v in det)
        out["vae_parameters"] = parts["vae"]["frozen"]
    return out
