"""Training losses of the detector (DETR's ``SetCriterion``), on every decoder layer.

After Hungarian matching: ``loss_focal`` (sigmoid focal loss on the confidence of all
queries), ``loss_uvd`` and ``loss_scale`` (L1 on normalised (u, v, d) and log scale),
``loss_kl`` (KL from the predicted latent Gaussian to the ground-truth one, which the frozen
VAE encoder gives from the object's surface points), ``loss_occ`` (BCE of the frozen VAE
decoder's occupancy at the predicted latent against the object's stored labels) and, with a
rotation head, ``loss_rot`` (L1 between rotation matrices). Sums are normalised by the number of
ground-truth objects of the batch (at least 1). Layer i < last adds the same terms with suffix
``_i``. With proposals (``detector.query_init = "proposals"``), ``loss_heat``, ``loss_offset`` and
``loss_disp`` train the dense UV head once per step (:mod:`lvs6d.model.nets.proposals`); with
``detector.dense_disparity``, ``loss_depth`` trains the UV plane's dense disparity head
(:mod:`lvs6d.model.nets.dense_disparity`; the targets need ``depth_m``). The total ``loss`` weighs
each term by its full name in a ``weight_dict`` (loss name -> weight, as DETR's), which
:func:`loss_weights` builds from the config.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from lvs6d.model.nets.dense_disparity import dense_disparity_loss, dense_disparity_targets
from lvs6d.model.nets.heads import rotation_from_6d
from lvs6d.model.nets.proposals import proposal_losses, proposal_targets
from lvs6d.model.nets.vae import ShapeVAE, gaussian_kl
from lvs6d.model.train.matcher import HungarianMatcher, box_scales, build_matcher

# The terms every decoder layer has (the auxiliary layers' copies carry a suffix "_i"), and the
# LossConfig weight of each term.
LAYER_TERMS = {"loss_focal": "w_class", "loss_uvd": "w_uvd", "loss_scale": "w_scale", "loss_kl": "w_kl",
               "loss_occ": "w_occ", "loss_rot": "w_rot"}
# The terms computed once per step, on the last layer's dense outputs.
DENSE_TERMS = {"loss_heat": "w_heat", "loss_offset": "w_offset", "loss_disp": "w_disp", "loss_depth": "w_depth"}


def loss_weights(loss_cfg, decoder_layers: int) -> dict[str, float]:
    """DETR's ``weight_dict``: every loss name the criterion can return -> its weight, from a
    :class:`~lvs6d.model.config.LossConfig`; with ``aux_loss``, the copies ``NAME_i`` of the layer
    terms for the auxiliary decoder layers i = 0 .. ``decoder_layers`` - 2 weigh the same."""
    base = {name: float(getattr(loss_cfg, w)) for name, w in LAYER_TERMS.items()}
    weights = dict(base)
    if loss_cfg.aux_loss:
        for i in range(decoder_layers - 1):
            weights.update({f"{name}_{i}": w for name, w in base.items()})
    weights.update({name: float(getattr(loss_cfg, w)) for name, w in DENSE_TERMS.items()})
    return weights


def sigmoid_focal_loss(logits: torch.Tensor, targets: torch.Tensor, alpha: float, gamma: float) -> torch.Tensor:
    """Elementwise focal loss (Lin et al. 2017): logits, targets (...) -> (...)."""
    p = logits.sigmoid()
    ce = F.binary_cross_entropy_with_logits(logits, targets, reduction="none")
    p_t = p * targets + (1 - p) * (1 - targets)
    loss = ce * (1 - p_t) ** gamma
    return (alpha * targets + (1 - alpha) * (1 - targets)) * loss


class SetCriterion(nn.Module):
    """DETR's set criterion; ``loss`` (focal_alpha, focal_gamma, aux_loss) and ``detector``
    (input_hw, z_min_m, z_max_m, proposal_radius) are the model config's sections."""

    def __init__(self, *, matcher: HungarianMatcher, vae: ShapeVAE, weight_dict: dict[str, float], loss,
                 detector) -> None:
        super().__init__()
        self.proposal_radius = detector.proposal_radius
        # the disparity axis's depth range: dense disparity targets need it
        self.z_range_m = (detector.z_min_m, detector.z_max_m)
        self.image_hw = tuple(detector.input_hw)  # the model input (H, W): proposal targets need it
        self.matcher = matcher
        self.vae = vae  # frozen (UniPR freezes it); gradients flow through it to the latent only
        self.weight_dict = dict(weight_dict)
        self.alpha, self.gamma = loss.focal_alpha, loss.focal_gamma
        self.aux_loss = loss.aux_loss
        self.box_space = getattr(loss, "box_space", "normalised")

    def layer_losses(self, pred: dict, targets: list[dict], num: float,
                     generator: torch.Generator | None) -> dict[str, torch.Tensor]:
        indices = self.matcher(pred, targets)
        B, Q = pred["logits"].shape
        b_idx = torch.cat([torch.full_like(i, b) for b, (i, _) in enumerate(indices)])
        q_idx = torch.cat([i for i, _ in indices])
        cls_t = torch.zeros_like(pred["logits"])
        cls_t[b_idx, q_idx] = 1.0
        losses = {"loss_focal": sigmoid_focal_loss(pred["logits"], cls_t, self.alpha, self.gamma).sum() / num}
        zero = pred["uvd"].sum() * 0.0
        if len(q_idx) == 0:
            for k in ("loss_uvd", "loss_scale", "loss_kl", "loss_occ") + (("loss_rot",) if "rot6d" in pred else ()):
                losses[k] = zero
            return losses

        def tgt(key):
            return torch.cat([t[key][j] for t, (_, j) in zip(targets, indices)])

        if self.box_space == "normalised":
            losses["loss_uvd"] = F.l1_loss(pred["uvd"][b_idx, q_idx], tgt("uvd"), reduction="sum") / num
        else:  # pixels: (u, v, d) scaled per image (lvs6d.model.train.matcher.box_scales)
            sc = box_scales(targets, self.box_space, self.image_hw, self.z_range_m).to(pred["uvd"].device)[b_idx, :3]
            losses["loss_uvd"] = F.l1_loss(pred["uvd"][b_idx, q_idx] * sc, tgt("uvd") * sc, reduction="sum") / num
        losses["loss_scale"] = F.l1_loss(pred["log_scale"][b_idx, q_idx], tgt("log_scale"), reduction="sum") / num
        mean, logvar = pred["latent_mean"][b_idx, q_idx], pred["latent_logvar"][b_idx, q_idx]   # (M, C)
        # Per latent dimension, as in the VAE's own KL term.
        losses["loss_kl"] = gaussian_kl(mean, logvar, tgt("latent_mean"), tgt("latent_logvar"), reduce="mean").sum() / num
        z = ShapeVAE.sample(mean, logvar, generator)
        logits = self.vae.decode(z, tgt("occ_points"))                                          # (M, Qo)
        losses["loss_occ"] = F.binary_cross_entropy_with_logits(logits, tgt("occ_labels"), reduction="none").mean(1).sum() / num
        if "rot6d" in pred:
            R = rotation_from_6d(pred["rot6d"][b_idx, q_idx])
            losses["loss_rot"] = (R - tgt("R_cam_from_obj")).abs().sum((-1, -2)).sum() / num
        return losses

    def depth_loss(self, pred: torch.Tensor, targets: list[dict]) -> torch.Tensor:
        """The dense disparity L1 of ``pred`` (B, nv, nu) against the targets' ``depth_m``."""
        if any("depth_m" not in t for t in targets):
            raise ValueError("detector.dense_disparity needs the left depth maps in the batch "
                             "(StereoSceneDataset(contents=ItemContents(with_depth=True)))")
        depth = torch.stack([t["depth_m"] for t in targets])
        K = torch.stack([t["K"] for t in targets])
        base = torch.stack([t["baseline_m"] for t in targets])
        disp, valid = dense_disparity_targets(depth, K, base, *pred.shape[-2:], *self.z_range_m)
        return dense_disparity_loss(pred, disp, valid)

    def forward(self, layers: list[dict], targets: list[dict], generator: torch.Generator | None = None) -> dict:
        """layers: :meth:`UniPR.forward`'s list; targets: :func:`lvs6d.model.train.targets.build_targets`.

        Returns every loss term and ``loss`` (the weighted total).
        """
        num = max(float(sum(len(t["uvd"]) for t in targets)), 1.0)
        out = self.layer_losses(layers[-1], targets, num, generator)
        if self.aux_loss:
            for i, pred in enumerate(layers[:-1]):
                out.update({f"{k}_{i}": v for k, v in self.layer_losses(pred, targets, num, generator).items()})
        if "dense" in layers[-1]:
            dense = layers[-1]["dense"]
            nv, nu = dense["heat_logits"].shape[-2:]
            tgt = proposal_targets(targets, self.image_hw, nv, nu, self.proposal_radius)
            out.update(proposal_losses(dense, tgt, num))
        if "dense_disparity" in layers[-1]:
            out["loss_depth"] = self.depth_loss(layers[-1]["dense_disparity"], targets)
        unweighted = [k for k in out if k not in self.weight_dict]
        if unweighted:
            raise KeyError(f"SetCriterion: no weight for {', '.join(unweighted)} in weight_dict")
        out["loss"] = sum(self.weight_dict[k] * v for k, v in out.items())
        return out


def build_criterion(cfg, vae: ShapeVAE) -> SetCriterion:
    """Factory from a :class:`~lvs6d.model.config.ModelConfig` and the frozen VAE."""
    return SetCriterion(matcher=build_matcher(cfg.loss, cfg.detector), vae=vae,
                        weight_dict=loss_weights(cfg.loss, cfg.detector.decoder_layers), loss=cfg.loss,
                        detector=cfg.detector)
