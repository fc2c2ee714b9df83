"""Training the box classifier (:mod:`lvs6d.model.nets.classifier`): features of every training object
once, then the head alone.

The backbone is frozen, so each object's features are computed once (``copies`` times: the
object's true sphere box, then boxes jittered the way a detector misplaces them) and cached as
float16; the head is then fitted on the cache with AdamW and a one-cycle schedule. Its loss is
the cross-entropy of the category (label smoothing 0.1) plus, for a head with box deltas, the
smooth-L1 distance of the predicted deltas to the ones that move the jittered box back onto the
true one (:func:`lvs6d.model.nets.classifier.box_deltas`).

The jitter: the centre moves by ``JITTER_CENTRE`` x the projected radius (normal, per image
axis) and the radius scales by exp(``JITTER_LOG_RADIUS`` x normal). These are about the bundled
detector's own errors on the development split after its stereo refinement (the centre's
projection off by 0.27 / 0.30 radii (std, u / v), the radius's log by 0.33); drawn from an explicit
``np.random.Generator`` seeded by ``seed``, so the same call gives the same classifier.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from lvs6d.loaders import ItemContents, StereoSceneDataset
from lvs6d.model.infer.boxfit import extent_prior_of
from lvs6d.model.io.checkpoint import save_checkpoint
from lvs6d.model.nets.classifier import BoxClassifier, ClassifierArch, apply_box_deltas, box_deltas, sphere_box_xyxy

JITTER_CENTRE = 0.25
JITTER_LOG_RADIUS = 0.25
BATCH = 128
LABEL_SMOOTHING = 0.1
DELTA_WEIGHT = 1.0
SMOOTH_L1_BETA = 0.1


@dataclass(frozen=True)
class ClassifierResult:
    """A trained classifier and how it did on the evaluation split.

    ``accuracy``: on the objects' true sphere boxes; ``accuracy_jittered``: on jittered ones
    (what a detector gives); ``majority``: the share of the most frequent category;
    ``centre_error_before`` / ``_after``: mean distance of the jittered boxes' centres from the
    true ones, in projected radii, before and after the head's deltas (None without deltas).
    All None (and ``n_test`` 0) when there was no evaluation split.
    """

    model: BoxClassifier
    accuracy: float | None
    majority: float | None
    n_train: int
    n_test: int
    category_names: dict
    input_hw: tuple[int, int] = (210, 336)
    """(H, W) pixels the images were resized to (with their K) before the backbone."""
    epochs: int = 0
    accuracy_jittered: float | None = None
    centre_error_before: float | None = None
    centre_error_after: float | None = None
    extent_prior: dict | None = None
    """Category -> sorted extents in bounding-sphere radii of the training instances
    (:func:`lvs6d.model.infer.boxfit.extent_prior_of`), for the box fit."""


def jitter_boxes(boxes: torch.Tensor, rng: np.random.Generator) -> torch.Tensor:
    """``boxes`` (N, 4) pixels moved and scaled as a detector would misplace them (module doc)."""
    n = len(boxes)
    d = np.stack([rng.normal(0.0, JITTER_CENTRE, n), rng.normal(0.0, JITTER_CENTRE, n),
                  rng.normal(0.0, JITTER_LOG_RADIUS, n)], axis=-1)
    return apply_box_deltas(boxes, torch.as_tensor(d, dtype=boxes.dtype))


@dataclass(frozen=True)
class ObjectFeatures:
    """The cache of one split: x (M, D) float16 head inputs, y (M,) int64 category ids,
    deltas (M, 3) float32 from each box to its object's true one, exact (M,) bool (the true box)."""

    x: torch.Tensor
    y: torch.Tensor
    deltas: torch.Tensor
    exact: torch.Tensor


@torch.no_grad()
def object_features(model: BoxClassifier, dataset, rng: np.random.Generator, copies: int = 1,
                    min_visible_px: int = 200, progress=None) -> ObjectFeatures:
    """Every object of ``dataset`` (a ``StereoSceneDataset``) with at least ``min_visible_px``
    visible left pixels, ``copies`` times: its true sphere box, then ``copies - 1`` jittered ones."""
    xs, ys, ds, ex = [], [], [], []
    for i in range(len(dataset)):
        item = dataset[i]
        o = item["objects"]
        keep = o["px_count_visib_left"] >= min_visible_px
        if not bool(keep.any()):
            continue
        true = sphere_box_xyxy(o["center_m"][keep], o["scale_m"][keep], item["K"])
        for k in range(copies):
            boxes = true if k == 0 else jitter_boxes(true, rng)
            xs.append(model.pooled(item["image_left"][None], boxes).flatten(1).half())
            ys.append(o["category_id"][keep])
            ds.append(box_deltas(boxes, true).float())
            ex.append(torch.full((len(boxes),), k == 0))
        if progress is not None and (i + 1) % 500 == 0:
            progress(f"features: {i + 1}/{len(dataset)} images")
    if not xs:
        raise ValueError("no objects with enough visible pixels to classify")
    return ObjectFeatures(torch.cat(xs), torch.cat(ys), torch.cat(ds), torch.cat(ex))


def _loss(model: BoxClassifier, out: torch.Tensor, y: torch.Tensor, deltas: torch.Tensor) -> torch.Tensor:
    logits, pred = model.split(out)
    loss = F.cross_entropy(logits, y, label_smoothing=LABEL_SMOOTHING)
    if pred is not None:
        loss = loss + DELTA_WEIGHT * F.smooth_l1_loss(pred, deltas, beta=SMOOTH_L1_BETA)
    return loss


@torch.no_grad()
def _evaluate(model: BoxClassifier, f: ObjectFeatures) -> dict:
    logits, pred = model.split(model.head(f.x.float()))
    named = logits.argmax(-1)
    right = named == f.y
    # (true, named) category ids of the true boxes' mistakes -> count
    confusions = Counter((int(a), int(b)) for a, b in zip(f.y[f.exact & ~right], named[f.exact & ~right]))
    out = {"accuracy": float(right[f.exact].float().mean()),
           "accuracy_jittered": float(right[~f.exact].float().mean()) if bool((~f.exact).any()) else None,
           "majority": float(torch.bincount(f.y[f.exact]).max()) / int(f.exact.sum()),
           "n": int(f.exact.sum()), "confusions": dict(confusions)}
    if pred is not None and bool((~f.exact).any()):
        d = f.deltas[~f.exact]
        out["centre_error_before"] = float(d[:, :2].norm(dim=1).mean())
        out["centre_error_after"] = float((d - pred[~f.exact])[:, :2].norm(dim=1).mean())
    return out


@torch.no_grad()
def split_accuracy(model: BoxClassifier, dataset_dir, split: str, input_hw: tuple[int, int], *,
                   copies: int = 2, seed: int = 1) -> dict:
    """How ``model`` names the objects (>= 200 visible left pixels) of ``dataset_dir/split``, the
    images resized to ``input_hw`` (H, W) pixels as in training: ``accuracy`` on their true sphere
    boxes, ``accuracy_jittered`` on ``copies - 1`` jittered boxes each (drawn from ``seed``),
    ``majority`` (the most frequent category's share), ``n`` objects, and for a head with box
    deltas ``centre_error_before`` / ``_after`` (projected radii). ``confusions``: (true, named)
    category ids -> count on the true boxes. The dataset's category ids must be the model's."""
    ds = StereoSceneDataset(dataset_dir, split=split, resize=(int(input_hw[0]), int(input_hw[1])), min_visible_px=0,
                            contents=ItemContents(with_shape_points=False))
    f = object_features(model, ds, np.random.default_rng(seed), max(int(copies), 1))
    return _evaluate(model, f)


@dataclass(frozen=True)
class ClassifierTraining:
    """How :func:`train_box_classifier` fits the head: ``epochs`` over the cached features, the
    peak learning rate ``lr``, the ``seed`` of the jitter, the shuffles and the head's
    initialisation, ``copies`` boxes per training object (its true one, then jittered ones), and
    ``input_hw`` (H, W) pixels the images are resized to (with their K) before the boxes are read."""

    epochs: int = 30
    lr: float = 1e-3
    seed: int = 0
    copies: int = 3
    input_hw: tuple[int, int] = (300, 480)


def train_box_classifier(dataset_dir, *, train_split: str = "train", test_split: str | None = "test",
                         training: ClassifierTraining = ClassifierTraining(), arch: ClassifierArch | None = None,
                         progress=None) -> ClassifierResult:
    """Fit a :class:`BoxClassifier`'s head on ``train_split``'s objects (``training``); accuracy on
    ``test_split``'s (None, or a split folder the dataset lacks: no evaluation). ``arch``: the
    classifier's shape (default :data:`DEFAULT_ARCH`: crops, block 10, 4 x 4, box deltas).
    ``progress``: ``f(str)`` or None."""
    epochs, lr, seed, copies, input_hw = (training.epochs, training.lr, training.seed, training.copies,
                                          training.input_hw)
    if epochs < 1:
        raise ValueError(f"epochs must be >= 1, got {epochs}")
    if copies < 1:
        raise ValueError(f"copies must be >= 1, got {copies}")
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    hw = (int(input_hw[0]), int(input_hw[1]))
    no_points = ItemContents(with_shape_points=False)
    train = StereoSceneDataset(dataset_dir, split=train_split, resize=hw, min_visible_px=0, contents=no_points)
    evaluate = test_split is not None and (Path(dataset_dir) / test_split).is_dir()
    names = {int(i): str(n) for n, i in train.meta.category_ids.items()}
    if not names:
        raise ValueError(f"{dataset_dir}: the dataset names no categories")
    model = BoxClassifier(n_classes=max(names) + 1, arch=DEFAULT_ARCH if arch is None else arch)
    tr = object_features(model, train, rng, copies, progress=progress)
    opt = torch.optim.AdamW(model.head.parameters(), lr=lr, weight_decay=5e-2)
    n_batches = max(1, len(tr.y) // BATCH)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, lr, total_steps=epochs * n_batches)
    model.head.train()
    for epoch in range(epochs):
        for idx in np.array_split(rng.permutation(len(tr.y)), n_batches):
            i = torch.as_tensor(idx)
            loss = _loss(model, model.head(tr.x[i].float()), tr.y[i], tr.deltas[i])
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
        if progress is not None and (epoch + 1) % max(1, epochs // 10) == 0:
            progress(f"epoch {epoch + 1}/{epochs} loss {loss.item():.4f}")
    model.eval()
    m = split_accuracy(model, dataset_dir, str(test_split), hw, copies=max(copies, 2), seed=seed + 1) if evaluate else {}
    return ClassifierResult(model=model, accuracy=m.get("accuracy"), majority=m.get("majority"),
                            n_train=int(tr.exact.sum()), n_test=int(m.get("n", 0)),
                            category_names=names, input_hw=hw, epochs=epochs,
                            accuracy_jittered=m.get("accuracy_jittered"),
                            centre_error_before=m.get("centre_error_before"),
                            centre_error_after=m.get("centre_error_after"),
                            extent_prior=extent_prior_of(dataset_dir, "train"))


def save_box_classifier(path, result) -> Path:
    """Write ``result``'s classifier (a :class:`ClassifierResult`) as
    a ``kind = "classifier"`` checkpoint (atomically); its path."""
    cfg = dict(result.model.arch, input_hw=list(result.input_hw), min_visible_px=200)
    extra = {"category_names": {int(k): str(v) for k, v in result.category_names.items()},
             "accuracy": result.accuracy, "majority": result.majority, "n_train": int(result.n_train),
             "n_test": int(result.n_test), "accuracy_jittered": result.accuracy_jittered,
             "centre_error_before": result.centre_error_before, "centre_error_after": result.centre_error_after}
    if result.extent_prior:
        extra["extent_prior"] = {str(c): [float(x) for x in e] for c, e in result.extent_prior.items()}
    return save_checkpoint(path, kind="classifier", cfg=cfg, model=result.model, step=result.epochs, extra=extra)


# What train-classifier builds unless told otherwise (docs/model.md, "Naming the objects").
DEFAULT_ARCH = ClassifierArch(mode="crop", layer=10, pool=4, hidden=512, dropout=0.3, crop_px=112, context=1.3,
                              box_deltas=True)
# The earlier classifier: block 10 of the whole image, 4 x 4 RoI pool, names only.
ROI_ARCH = ClassifierArch()
