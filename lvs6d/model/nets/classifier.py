"""Closed-set category naming (and box correction): a classifier on the pre-trained backbone's
features in a box.

The alternative to CLIP naming (which stays optional). The box of an object is its bounding
sphere projected (:func:`sphere_box_xyxy`), which a prediction has too (``center_m``,
``scale_m``), so the classifier names predictions the way it was trained. Two ways to read a
box (:data:`MODES`), both with the frozen EfficientNet-Lite0 (:mod:`lvs6d.model.nets.efficientnet`):

- "roi": the left image goes through the backbone once; each box is pooled from its feature map
  by :func:`crop_pool` (RoIAlign's bilinear crop-and-average, in plain PyTorch: torchvision is
  no dependency) into a ``pool`` x ``pool`` grid;
- "crop" (what ``lvs6d train-classifier`` builds): each box is cut out of the image
  (:func:`crop_pool` on the pixels), resized to ``crop_px`` square and run through the backbone
  alone, so that a small object fills the backbone's input instead of a fraction of a cell.

A small MLP maps the features to the dataset's categories and, with ``box_deltas``, to the
correction that moves the box onto the object's true sphere box (:func:`box_deltas`: R-CNN's
box regression, centre offset in half-sizes and log scale). Training (and
``save_box_classifier``, the ``kind = "classifier"`` checkpoint) is in
:mod:`lvs6d.model.train.classifier_train`; naming and moving the objects of ``lvs6d predict
--classifier`` is :class:`lvs6d.model.infer.naming.ClassifierNamer`'s. The checks of a classifier
checkpoint's config and extras (:func:`classifier_config`, :func:`category_names_of`,
:func:`check_extent_prior`) live here, beside the module they describe, so that
:mod:`lvs6d.model.io.checkpoint` reads them without this module importing it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from lvs6d.config.fields import ConfigError, build, option
from lvs6d.model.nets.backbone import FrozenBackbone
from lvs6d.model.nets.efficientnet import (
    EFFICIENTNET_LITE0_CHANNELS,
    EFFICIENTNET_LITE0_STRIDES,
    EfficientNetLite0Backbone,
)


def sphere_box_xyxy(center_m: torch.Tensor, scale_m: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """Image box (N, 4) pixels (x0, y0, x1, y1) of spheres: centres (N, 3) metres in the camera
    frame, radii (N,) metres, K (3, 3); the extent fx r / z, fy r / z about the projected centre."""
    z = center_m[:, 2].clamp(min=1e-3)
    u = K[0, 0] * center_m[:, 0] / z + K[0, 2]
    v = K[1, 1] * center_m[:, 1] / z + K[1, 2]
    ru, rv = K[0, 0] * scale_m / z, K[1, 1] * scale_m / z
    return torch.stack([u - ru, v - rv, u + ru, v + rv], dim=-1)


def crop_pool(feat: torch.Tensor, boxes: torch.Tensor, *, stride: float, out: int, samples: int = 2) -> torch.Tensor:
    """RoIAlign in plain PyTorch: feat (C, h, w), boxes (N, 4) image pixels (x0, y0, x1, y1),
    ``stride`` image pixels per feature cell -> (N, C, out, out): each of the out x out bins the
    mean of ``samples`` x ``samples`` bilinear samples (zero outside the map), as
    ``torchvision.ops.roi_align(aligned=True, sampling_ratio=samples)``."""
    C, h, w = feat.shape
    N = len(boxes)
    if N == 0:
        return feat.new_zeros(0, C, out, out)
    b = boxes / stride                                                              # feature-cell units
    t = (torch.arange(out * samples, dtype=feat.dtype, device=feat.device) + 0.5) / (out * samples)
    xs = b[:, 0:1] + t * (b[:, 2:3] - b[:, 0:1])                                    # (N, S) cell coords
    ys = b[:, 1:2] + t * (b[:, 3:4] - b[:, 1:2])
    # cell coordinate c (pixel centres at i + 0.5) -> grid_sample's [-1, 1] with align_corners=False
    gx, gy = 2.0 * xs / w - 1.0, 2.0 * ys / h - 1.0
    grid = torch.stack([gx[:, None, :].expand(N, len(t), len(t)), gy[:, :, None].expand(N, len(t), len(t))], -1)
    s = F.grid_sample(feat[None].expand(N, C, h, w), grid, mode="bilinear", padding_mode="zeros",
                      align_corners=False)                                          # (N, C, S, S)
    return F.avg_pool2d(s, samples)


MODES = ("roi", "crop")
"""How a box's features are read: "roi" pools them from the feature map of the whole image
(one backbone pass per image); "crop" cuts the box (``context`` x its half-size about its centre)
out of the image, resizes it to ``crop_px`` square and runs the backbone on it (one pass per
object: small objects keep their detail, where a stride-16 map of a 300 x 480 image gives a
5 cm object at 1.5 m less than one cell)."""

# Crops through the backbone at once (memory, not results: each crop is independent).
CROP_BATCH = 64


def box_uvr(boxes: torch.Tensor) -> torch.Tensor:
    """(N, 4) pixel boxes (x0, y0, x1, y1) -> (N, 3) centre u, v and half-size r (pixels; the
    mean of the two half-sides)."""
    u, v = (boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2
    return torch.stack([u, v, (boxes[:, 2] - boxes[:, 0] + boxes[:, 3] - boxes[:, 1]) / 4], dim=-1)


def apply_box_deltas(boxes: torch.Tensor, deltas: torch.Tensor) -> torch.Tensor:
    """Boxes (N, 4) pixels moved by deltas (N, 3) = (du, dv, log s): the centre by (du, dv) x the
    box's half-size r, the half-size scaled by s (aspect kept). The inverse of :func:`box_deltas`."""
    uvr = box_uvr(boxes)
    hw = (boxes[:, 2] - boxes[:, 0]) / 2, (boxes[:, 3] - boxes[:, 1]) / 2
    u, v = uvr[:, 0] + deltas[:, 0] * uvr[:, 2], uvr[:, 1] + deltas[:, 1] * uvr[:, 2]
    k = torch.exp(deltas[:, 2])
    return torch.stack([u - k * hw[0], v - k * hw[1], u + k * hw[0], v + k * hw[1]], dim=-1)


def box_deltas(boxes: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(N, 3) deltas that move ``boxes`` (N, 4) onto ``target`` (N, 4): target centre minus box
    centre in box half-sizes, and the log of the half-size ratio (R-CNN's box regression target,
    one scale for a square sphere box)."""
    a, b = box_uvr(boxes), box_uvr(target)
    return torch.stack([(b[:, 0] - a[:, 0]) / a[:, 2], (b[:, 1] - a[:, 1]) / a[:, 2], torch.log(b[:, 2] / a[:, 2])], -1)


@dataclass(frozen=True)
class ClassifierArch:
    """A :class:`BoxClassifier`'s shape: ``mode`` (:data:`MODES`), the backbone block ``layer``
    (0-15) and its ``pool`` x ``pool`` pooling, the MLP's ``hidden`` units and ``dropout``; in
    crop mode the crop's side ``crop_px`` (pixels) and ``context`` (crop half-side / box
    half-size), and whether the head regresses ``box_deltas``. The default is the earlier RoI
    classifier (names only)."""

    mode: str = "roi"
    layer: int = 10
    pool: int = 4
    hidden: int = 256
    dropout: float = 0.2
    crop_px: int = 112
    context: float = 1.3
    box_deltas: bool = False


class BoxClassifier(nn.Module):
    """Frozen EfficientNet-Lite0 features in boxes -> category logits (and box corrections).

    ``forward(image, boxes)``: image (1, 3, H, W) in [0, 1], boxes (N, 4) pixels of that image
    -> logits (N, n_classes). With ``box_deltas`` the head also regresses, per box, the deltas
    (:func:`box_deltas`) that move it onto the object's true sphere box: :meth:`outputs`.
    """

    def __init__(self, *, n_classes: int, arch: ClassifierArch = ClassifierArch(), checkpoint: str = "") -> None:
        super().__init__()
        if arch.mode not in MODES:
            raise ValueError(f"classifier mode must be one of {MODES}, got {arch.mode!r}")
        layer, pool, hidden, dropout = arch.layer, arch.pool, arch.hidden, arch.dropout
        self.arch = {"n_classes": int(n_classes), **asdict(arch)}
        self.backbone = FrozenBackbone(EfficientNetLite0Backbone(layers=(layer,), checkpoint=checkpoint))
        self.stride = float(EFFICIENTNET_LITE0_STRIDES[layer])
        self.pool, self.mode, self.crop_px, self.context = pool, arch.mode, int(arch.crop_px), float(arch.context)
        self.n_classes, self.has_box_deltas = int(n_classes), bool(arch.box_deltas)
        c = self.backbone.out_dim
        self.head = nn.Sequential(nn.Flatten(), nn.LayerNorm(c * pool * pool), nn.Linear(c * pool * pool, hidden),
                                  nn.GELU(), nn.Dropout(dropout), nn.Linear(hidden, n_classes + 3 * self.has_box_deltas))

    def crops(self, image: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
        """(N, 3, crop_px, crop_px) bilinear crops of ``image`` (1, 3, H, W): each box's centre,
        ``context`` x its half-size each way (zero outside the image)."""
        uvr = box_uvr(boxes)
        h = self.context * uvr[:, 2:3]
        square = torch.cat([uvr[:, :2] - h, uvr[:, :2] + h], dim=-1)
        return crop_pool(image[0], square, stride=1.0, out=self.crop_px, samples=2)

    def pooled(self, image: torch.Tensor, boxes: torch.Tensor, mirrored: bool = False) -> torch.Tensor:
        """(N, C, pool, pool) backbone features of ``boxes`` in ``image`` (1, 3, H, W); ``mirrored``
        (crop mode): of the crops flipped left to right."""
        if self.mode == "roi":
            feat = self.backbone(image)[0]
            return crop_pool(feat, boxes, stride=self.stride, out=self.pool)
        crops = self.crops(image, boxes)
        if mirrored:
            crops = crops.flip(-1)
        if not len(crops):
            return crops.new_zeros(0, self.backbone.out_dim, self.pool, self.pool)
        return torch.cat([F.adaptive_avg_pool2d(self.backbone(crops[i:i + CROP_BATCH]), self.pool)
                          for i in range(0, len(crops), CROP_BATCH)])

    def split(self, out: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The head's output (N, n_classes [+ 3]) -> (logits (N, n_classes), deltas (N, 3) or None)."""
        return out[:, :self.n_classes], (out[:, self.n_classes:] if self.has_box_deltas else None)

    def outputs(self, image: torch.Tensor, boxes: torch.Tensor,
                mirror_average: bool = False) -> tuple[torch.Tensor, torch.Tensor | None]:
        """(logits (N, n_classes), box deltas (N, 3) or None without ``box_deltas``).
        ``mirror_average`` (crop mode): the mean of the outputs for each crop and its mirror image
        (the mirror's horizontal offset negated), a test-time average."""
        logits, deltas = self.split(self.head(self.pooled(image, boxes)))
        if not mirror_average or self.mode != "crop":
            return logits, deltas
        logits_m, deltas_m = self.split(self.head(self.pooled(image, boxes, mirrored=True)))
        logits = (logits + logits_m) / 2
        if deltas is not None:
            deltas = (deltas + deltas_m * deltas_m.new_tensor([-1.0, 1.0, 1.0])) / 2
        return logits, deltas

    def forward(self, image: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
        return self.outputs(image, boxes)[0]


# The config of a classifier checkpoint: the module's arguments and how its images are prepared.
CONFIG_KEYS = ("n_classes", "layer", "pool", "hidden", "dropout", "input_hw", "min_visible_px")
# Keys added with crop mode and box deltas; a checkpoint written before them reads as these.
OPTIONAL_KEYS = {k: getattr(ClassifierArch(), k) for k in ("mode", "crop_px", "context", "box_deltas")}


@dataclass(frozen=True)
class ClassifierConfig:
    """A classifier checkpoint's config: the module's arguments and how its images are prepared
    (fields of the one config mechanism, :mod:`lvs6d.config.fields`)."""

    n_classes: int = option(1, "categories the head names", 1, 100_000)
    layer: int = option(10, "EfficientNet-Lite0 block the features come from", 0, len(EFFICIENTNET_LITE0_CHANNELS) - 1)
    pool: int = option(4, "RoI pooling cells a side", 1, 32)
    hidden: int = option(256, "MLP hidden units", 1, 65_536)
    dropout: float = option(0.2, "MLP dropout", 0.0, 0.99)
    input_hw: tuple[int, int] = option((300, 480), "image size the classifier sees, (height, width) pixels", 16, 8192)
    min_visible_px: int = option(0, "training objects with fewer visible pixels were left out", 0, 10**9)
    mode: str = option("roi", "how a box's features are read", choices=MODES)
    crop_px: int = option(112, "crop mode: the crop's side, pixels", 16, 1024)
    context: float = option(1.3, "crop mode: crop half-side / box half-size", 0.5, 4.0)
    box_deltas: bool = option(False, "whether the head regresses box deltas")


def classifier_config(data, where: str) -> dict:
    """A classifier checkpoint's config (untrusted) checked: :data:`CONFIG_KEYS` present, no key
    outside them and :data:`OPTIONAL_KEYS` (missing optional ones take their defaults), types and
    ranges by :func:`lvs6d.config.fields.build`; a :class:`~lvs6d.config.ConfigError` naming
    ``where`` (the file) and the key otherwise."""
    if not isinstance(data, dict) or not set(CONFIG_KEYS) <= set(data):
        got = sorted(map(str, data)) if isinstance(data, dict) else type(data).__name__
        raise ConfigError(f"{where}: a classifier config needs the keys {list(CONFIG_KEYS)} (and may have "
                          f"{list(OPTIONAL_KEYS)}), got {got}")
    try:
        cfg = build(ClassifierConfig, data)
    except ConfigError as e:
        raise ConfigError(f"{where}: classifier config: {e}") from None
    return asdict(cfg)


def category_names_of(extra, n_classes: int, where: str) -> dict[int, str]:
    """A classifier checkpoint's ``extra["category_names"]`` checked: {id: name}, ids in
    [0, n_classes), at least one; ValueError naming ``where`` otherwise."""
    names = extra.get("category_names") if isinstance(extra, dict) else None
    if not isinstance(names, dict) or not names:
        raise ValueError(f"{where}: a classifier checkpoint needs extra.category_names, a non-empty {{id: name}}")
    bad = [k for k, v in names.items()
           if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < n_classes or not isinstance(v, str)]
    if bad:
        raise ValueError(f"{where}: extra.category_names: {bad[0]!r} is not an id in [0, {n_classes}) "
                         f"with a string name")
    return {int(k): str(v) for k, v in names.items()}


def check_extent_prior(data, where: str) -> dict[str, np.ndarray]:
    """A checkpoint's ``extent_prior`` (untrusted) checked: {category: three numbers in (0, 2.01],
    largest first}; ValueError naming ``where`` and the entry otherwise."""
    if not isinstance(data, dict):
        raise ValueError(f"{where}: extent_prior must be a {{category: [3 numbers]}} mapping, "
                         f"got {type(data).__name__}")
    out = {}
    for cat, v in data.items():
        ok = (isinstance(cat, str) and isinstance(v, (list, tuple)) and len(v) == 3
              and all(not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x)
                      and 0 < x <= 2.01 for x in v)
              and list(v) == sorted(v, reverse=True))
        if not ok:
            raise ValueError(f"{where}: extent_prior[{cat!r}] must be three numbers in (0, 2.01], largest first "
                             f"(extents in bounding-sphere radii), got {v!r}")
        out[cat] = np.asarray(v, float)
    return out


def arch_of(cfg: dict) -> ClassifierArch:
    """The :class:`ClassifierArch` of a checked classifier config (:func:`classifier_config`)."""
    return ClassifierArch(**{f.name: cfg[f.name] for f in fields(ClassifierArch)})


def build_box_classifier(n_classes: int, arch: ClassifierArch = ClassifierArch(), checkpoint: str = "") -> BoxClassifier:
    """Factory of a :class:`BoxClassifier`."""
    return BoxClassifier(n_classes=n_classes, arch=arch, checkpoint=checkpoint)
