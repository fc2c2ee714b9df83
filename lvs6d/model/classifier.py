"""Closed-set category naming: a classifier on the pre-trained backbone's features in a box.

The alternative to CLIP naming (which stays optional): the frozen EfficientNet-Lite0
(:mod:`lvs6d.model.efficientnet`) reads the left image once; each object's projected 2D box is
pooled from its feature map by :func:`crop_pool` (RoIAlign's bilinear crop-and-average, in plain
PyTorch: torchvision is no dependency) into a ``pool`` x ``pool`` grid, and a small MLP maps it to the dataset's categories. The box of an object is
its bounding sphere projected (:func:`sphere_box_xyxy`), which a prediction has too
(``center_m``, ``scale_m``), so the classifier names predictions the way it was trained.

Because the backbone is frozen, training pools the features of every training object once and
then fits the head alone (:func:`train_box_classifier`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn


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


class BoxClassifier(nn.Module):
    """Frozen EfficientNet-Lite0 features in boxes -> category logits.

    ``forward(image, boxes)``: image (1, 3, H, W) in [0, 1], boxes (N, 4) pixels of that image
    -> logits (N, n_classes).
    """

    def __init__(self, *, n_classes: int, layer: int = 10, pool: int = 4, hidden: int = 256,
                 dropout: float = 0.2, checkpoint: str = "") -> None:
        super().__init__()
        from lvs6d.model.backbone import FrozenBackbone
        from lvs6d.model.efficientnet import EFFICIENTNET_LITE0_STRIDES, EfficientNetLite0Backbone

        self.backbone = FrozenBackbone(EfficientNetLite0Backbone(layers=(layer,), checkpoint=checkpoint))
        self.stride = float(EFFICIENTNET_LITE0_STRIDES[layer])
        self.pool = pool
        c = self.backbone.out_dim
        self.head = nn.Sequential(nn.Flatten(), nn.LayerNorm(c * pool * pool), nn.Linear(c * pool * pool, hidden),
                                  nn.GELU(), nn.Dropout(dropout), nn.Linear(hidden, n_classes))

    def pooled(self, image: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
        """(N, C, pool, pool) backbone features of ``boxes`` in ``image`` (1, 3, H, W)."""
        feat = self.backbone(image)[0]
        return crop_pool(feat, boxes, stride=self.stride, out=self.pool)

    def forward(self, image: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
        return self.head(self.pooled(image, boxes))


@dataclass(frozen=True)
class ClassifierResult:
    """A trained classifier and how it did: ``accuracy`` on the evaluation split, the share of
    its most frequent category (``majority``), the per-split object counts."""

    model: BoxClassifier
    accuracy: float
    majority: float
    n_train: int
    n_test: int
    category_names: dict


@torch.no_grad()
def pooled_objects(model: BoxClassifier, dataset, min_visible_px: int = 200) -> tuple[torch.Tensor, torch.Tensor]:
    """Every object of ``dataset`` (a ``StereoSceneDataset``) with at least ``min_visible_px``
    visible left pixels: (M, C, pool, pool) features of its sphere box, (M,) category ids."""
    feats, labels = [], []
    for i in range(len(dataset)):
        item = dataset[i]
        o = item["objects"]
        keep = o["px_count_visib_left"] >= min_visible_px
        if not bool(keep.any()):
            continue
        boxes = sphere_box_xyxy(o["center_m"][keep], o["scale_m"][keep], item["K"])
        feats.append(model.pooled(item["image_left"][None], boxes))
        labels.append(o["category_id"][keep])
    if not feats:
        raise ValueError("no objects with enough visible pixels to classify")
    return torch.cat(feats), torch.cat(labels)


def train_box_classifier(dataset_dir, *, train_split: str = "train", test_split: str = "test", input_hw=(210, 336),
                         epochs: int = 60, lr: float = 1e-3, seed: int = 0) -> ClassifierResult:
    """Fit a :class:`BoxClassifier`'s head on ``train_split``'s objects; accuracy on ``test_split``'s."""
    from lvs6d.data import StereoSceneDataset

    torch.manual_seed(seed)
    train = StereoSceneDataset(dataset_dir, split=train_split, resize=tuple(input_hw), min_visible_px=0)
    test = StereoSceneDataset(dataset_dir, split=test_split, resize=tuple(input_hw), min_visible_px=0)
    names = {int(i): str(n) for n, i in train.meta.category_ids.items()}
    model = BoxClassifier(n_classes=max(names) + 1)
    xtr, ytr = pooled_objects(model, train)
    xte, yte = pooled_objects(model, test)
    opt = torch.optim.AdamW(model.head.parameters(), lr=lr, weight_decay=1e-2)
    rng = np.random.default_rng(seed)
    model.head.train()
    for _ in range(epochs):
        for idx in np.array_split(rng.permutation(len(xtr)), max(1, len(xtr) // 32)):
            i = torch.as_tensor(idx)
            loss = F.cross_entropy(model.head(xtr[i]), ytr[i])
            opt.zero_grad()
            loss.backward()
            opt.step()
    model.eval()
    with torch.no_grad():
        acc = float((model.head(xte).argmax(-1) == yte).float().mean())
    majority = float(torch.bincount(yte).max()) / len(yte)
    return ClassifierResult(model=model, accuracy=acc, majority=majority, n_train=len(xtr), n_test=len(xte),
                            category_names=names)


def build_box_classifier(n_classes: int, **kw) -> BoxClassifier:
    """Factory of a :class:`BoxClassifier`."""
    return BoxClassifier(n_classes=n_classes, **kw)
