"""UniPR: the stereo triplane detector with the frozen shape VAE.

images (left, right) -> shared backbone + neck -> triplane encoder (stereo cross-attention,
cross-plane self-attention) -> DETR decoder -> per query: confidence, (u, v, d) + log scale,
shape latent Gaussian (and optionally a 6D rotation). :meth:`UniPR.postprocess` turns a
prediction into metres in the left camera frame (z = fx B / d); the frozen VAE decodes the
latent into occupancy / a mesh in the unit ball, which ``centre + scale * p`` places in the
camera frame: metric and pose-aware, no rotation needed.

The VAE is frozen: no gradients, and always in eval mode, whatever ``train()`` is called with.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from lvs6d.model.nets.backbone import build_backbone, build_neck
from lvs6d.model.nets.decoder import build_decoder
from lvs6d.model.nets.dense_disparity import build_dense_disparity
from lvs6d.model.nets.heads import build_heads, rotation_from_6d
from lvs6d.model.nets.proposals import build_proposals
from lvs6d.model.nets.triplane import build_triplane_encoder
from lvs6d.model.nets.uvd import SCALE_REF_M, uvd_to_camera
from lvs6d.model.nets.vae import ShapeVAE, build_shape_vae


@dataclass(frozen=True)
class QueryDetections:
    """The network's predictions of one batch in metres, all queries, sorted by nothing (query
    order); what :mod:`lvs6d.model.infer.predict` turns into the post-processing pipeline's
    :class:`~lvs6d.model.infer.detections.Detections`.

    scores (B, Q) in [0, 1]; center_m (B, Q, 3) metres, left camera frame; scale_m (B, Q)
    bounding-sphere radius, metres; latent (B, Q, C_kl) latent means; R_cam_from_obj
    (B, Q, 3, 3) or None; uvd (B, Q, 3) normalised.
    """

    scores: torch.Tensor
    center_m: torch.Tensor
    scale_m: torch.Tensor
    latent: torch.Tensor
    R_cam_from_obj: torch.Tensor | None
    uvd: torch.Tensor


@dataclass(frozen=True, eq=False)
class DetectorParts:
    """The detector's trained modules, everything but the frozen VAE (see :func:`build_unipr`).

    backbone: images -> patch features; neck: -> ``dim`` channels; triplane: the stereo triplane
    encoder; decoder: the DETR decoder; heads: the per-query prediction heads; proposals: the
    dense UV-plane proposal head (query_init "proposals") or None; dense_disparity: the auxiliary
    disparity head or None.
    """

    backbone: nn.Module
    neck: nn.Module
    triplane: nn.Module
    decoder: nn.Module
    heads: nn.Module
    proposals: nn.Module | None = None
    dense_disparity: nn.Module | None = None


class UniPR(nn.Module):
    """The detector and its frozen VAE; see the module docstring.

    ``detector`` (a :class:`~lvs6d.model.config.DetectorConfig`) gives the input size
    (``input_hw``), the disparity axis's depth range (``z_min_m``, ``z_max_m``) and ``monocular``.
    """

    def __init__(self, *, parts: DetectorParts, vae: ShapeVAE, detector) -> None:
        super().__init__()
        # Registration order fixes the state dict's key order (checkpoints): keep it.
        self.proposals = parts.proposals
        self.dense_disparity = parts.dense_disparity
        self.backbone, self.neck, self.triplane = parts.backbone, parts.neck, parts.triplane
        self.decoder, self.heads = parts.decoder, parts.heads
        self.vae = vae
        self.input_hw = tuple(detector.input_hw)
        self.z_range_m = (detector.z_min_m, detector.z_max_m)
        self.monocular = detector.monocular
        self.freeze_vae()

    def freeze_vae(self) -> None:
        for p in self.vae.parameters():
            p.requires_grad_(False)
        self.vae.eval()

    def train(self, mode: bool = True):
        super().train(mode)
        self.vae.eval()  # frozen: no dropout / drop-path ever
        return self

    def detector_parameters(self):
        """The trainable parameters (everything but the VAE)."""
        return [p for n, p in self.named_parameters() if not n.startswith("vae.")]

    def forward(self, image_left: torch.Tensor, image_right: torch.Tensor, K: torch.Tensor,
                baseline_m: torch.Tensor) -> list[dict]:
        """image_* (B, 3, H, W) in [0, 1] at ``input_hw``; K (B, 3, 3) of those images; baseline (B,) m.

        Returns one dict per decoder layer (the last is the prediction): ``logits`` (B, Q),
        ``uvd`` (B, Q, 3) normalised, ``ref`` (B, Q, 3) the layer's reference points,
        ``log_scale`` (B, Q), ``latent_mean`` / ``latent_logvar`` (B, Q, C_kl), ``rot6d`` (B, Q, 6);
        with proposals, the last dict also has ``dense`` (:meth:`UVProposals.forward`'s outputs),
        with the dense disparity head and in training mode ``dense_disparity`` (B, tpv_v, tpv_u) normalised d.
        """
        B, _, H, W = image_left.shape
        if (H, W) != self.input_hw:
            raise ValueError(f"images are {H}x{W}; this model takes {self.input_hw[0]}x{self.input_hw[1]} "
                             "(resize them and K first: lvs6d.loaders.resize)")
        if self.monocular:
            feat_l, feat_r = self.neck(self.backbone(image_left)), None                 # (B, C, h, w)
        else:
            feats = self.neck(self.backbone(torch.cat([image_left, image_right])))      # (2B, C, h, w)
            feat_l, feat_r = feats[:B], feats[B:]
        tokens, pos = self.triplane(feat_l, feat_r, K, baseline_m, (H, W))             # (B, N, C)
        planes = self.triplane.planes(tokens)
        dense = init = None
        if self.proposals is not None:
            dense = self.proposals(planes[0])
            init = self.proposals.select(dense, planes[0])
        layers = self.decoder(tokens, pos, planes, self.heads.delta_uvd, init)
        out = [{**self.heads(layer["hidden"]), "uvd": layer["uvd"], "ref": layer["ref"]} for layer in layers]
        if dense is not None:
            out[-1]["dense"] = dense
        if self.dense_disparity is not None and self.training:  # a training signal only
            out[-1]["dense_disparity"] = self.dense_disparity(planes[0])
        return out

    @torch.no_grad()
    def postprocess(self, pred: dict, K: torch.Tensor, baseline_m: torch.Tensor) -> QueryDetections:
        """The last layer's dict -> :class:`QueryDetections` in metres (K, baseline of the input images)."""
        center = uvd_to_camera(pred["uvd"], K, baseline_m, self.input_hw, *self.z_range_m)
        R = rotation_from_6d(pred["rot6d"]) if "rot6d" in pred else None
        return QueryDetections(scores=pred["logits"].sigmoid(), center_m=center,
                          scale_m=pred["log_scale"].exp() * SCALE_REF_M, latent=pred["latent_mean"],
                          R_cam_from_obj=R, uvd=pred["uvd"])


def build_unipr(cfg, vae: ShapeVAE | None = None) -> UniPR:
    """Factory from a :class:`~lvs6d.model.config.ModelConfig`; ``vae``: a trained VAE to freeze
    (a fresh one of ``cfg.vae`` when None, e.g. before loading a checkpoint)."""
    d = cfg.detector
    backbone = build_backbone(d)
    # Built in this order (parameter initialisation draws from torch's global generator in turn).
    neck, triplane, decoder, heads = (build_neck(d, backbone.out_dim), build_triplane_encoder(d), build_decoder(d),
                                      build_heads(cfg))
    vae = vae if vae is not None else build_shape_vae(cfg.vae)
    parts = DetectorParts(backbone=backbone, neck=neck, triplane=triplane, decoder=decoder, heads=heads,
                          proposals=build_proposals(d), dense_disparity=build_dense_disparity(d))
    return UniPR(parts=parts, vae=vae, detector=d)
