"""How well a trained shape VAE reconstructs: IoU per category, and the iso-level chosen from data.

A shape is encoded from its surface points in a fresh random pose (pose-aware mode; canonical
otherwise) and its occupancy logits are compared with the stored labels of its uniform query
points (the volume IoU of the reconstruction, at a given logit level). The report gives:

- ``iou_by_level``: the mean IoU over the shapes at each candidate iso-level (logits);
- ``iso_logit``: the level that maximises the mean IoU over the *seen* instances' shapes (the
  training shapes in poses the training never drew), the level meshes are extracted at. The
  authors extract at -2 (occupancy 0.12); a briefly trained VAE under-predicts occupancy near
  thin walls, so its best level sits below 0;
- per category (from ``objects.json``): the mean IoU at that level for the seen and the unseen
  instances, and the mean occupied fraction of the unit ball. Categories whose shapes fill less
  than :data:`THIN_FRACTION` of their ball are reported apart as *thin*: the thin-walled ones
  (cups, mugs, bowls, plates) and the flat or slender ones (cutlery, scissors, laptops,
  keyboards, bananas). Their volume IoU is a hard target for any level: a wall or a blade
  a few hundredths of the radius thick is lost by a surface a grid step off.

Everything is deterministic for a seed: the poses and subsets come from the dataset's
per-item generators.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from lvs6d.atomic import atomic_write_bytes
from lvs6d.dataset.files import load_objects
from lvs6d.model.io.checkpoint import load_vae, update_checkpoint

THIN_FRACTION = 0.10
ISO_LEVELS = (-4.0, -3.0, -2.5, -2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0)
N_UNIFORM = 4096


@dataclass(frozen=True)
class CategoryIoU:
    """One category: mean IoU of its seen / unseen shapes (NaN: none), its shapes' mean occupied
    fraction of the ball, and whether it counts as thin-walled."""

    category: str
    iou_seen: float
    iou_unseen: float
    n_seen: int
    n_unseen: int
    occupied_fraction: float
    thin: bool


@dataclass(frozen=True)
class VAEReport:
    """IoU of a VAE over shapes; ``iso_logit`` is the level chosen from the seen shapes."""

    iso_logit: float
    iou_by_level: dict
    categories: list = field(default_factory=list)

    def mean(self, which: str, thin: bool | None = None) -> float:
        """Mean over the shapes' categories of ``iou_seen`` / ``iou_unseen`` (``which`` "seen" or
        "unseen"); ``thin`` True / False: only the thin-walled / solid categories."""
        vals = [getattr(c, f"iou_{which}") for c in self.categories if thin is None or c.thin == thin]
        vals = [v for v in vals if np.isfinite(v)]
        return float(np.mean(vals)) if vals else float("nan")

    def to_json(self) -> dict:
        out = {"iso_logit": self.iso_logit, "iou_by_level": {f"{k:g}": v for k, v in self.iou_by_level.items()}}
        for which in ("seen", "unseen"):
            out[f"iou_{which}"] = self.mean(which)
            out[f"iou_{which}_solid"] = self.mean(which, thin=False)
            out[f"iou_{which}_thin"] = self.mean(which, thin=True)
        out["categories"] = [dict(c.__dict__) for c in self.categories]

        def clean(v):  # NaN (nothing to measure) is null in JSON
            if isinstance(v, float) and not np.isfinite(v):
                return None
            return {k: clean(x) for k, x in v.items()} if isinstance(v, dict) else (
                [clean(x) for x in v] if isinstance(v, list) else v)
        return clean(out)

    def table(self) -> str:
        """A Markdown table: one row per category, then the means."""
        def f(x):
            return "-" if not np.isfinite(x) else f"{x:.3f}"
        rows = ["| category | thin (< 10 % of the ball) | occupied fraction | IoU seen (shapes) | IoU unseen (shapes) |",
                "|---|---|---|---|---|"]
        for c in self.categories:
            rows.append(f"| {c.category} | {'yes' if c.thin else ''} | {c.occupied_fraction:.3f} | "
                        f"{f(c.iou_seen)} ({c.n_seen}) | {f(c.iou_unseen)} ({c.n_unseen}) |")
        for label, thin in (("solid categories", False), ("thin categories", True), ("all", None)):
            rows.append(f"| **{label}** | | | {f(self.mean('seen', thin))} | {f(self.mean('unseen', thin))} |")
        return "\n".join(rows) + f"\n\niso-level (logit) chosen on the seen shapes: {self.iso_logit:g}"


@torch.no_grad()
def shape_logits(vae, cfg_vae, paths: Sequence[Path], *, seed: int, samples_per_model: int = 2):
    """Per item: (logits (N_UNIFORM,) float32, labels (N_UNIFORM,) bool, obj_id) of ``paths`` in
    fresh poses (``seed``), ``samples_per_model`` poses each."""
    from lvs6d.loaders.shape_dataset import ShapeSampleDataset

    ds = ShapeSampleDataset(paths, seed=seed, n_surface=cfg_vae.n_surface, n_query=2 * N_UNIFORM,
                            pose_aware=cfg_vae.pose_aware, normalisation=cfg_vae.normalisation,
                            samples_per_model=samples_per_model)
    out = []
    for i in range(len(ds)):
        x = ds[i]
        logits = vae(x["surface_points"][None], x["query_points"][None, :N_UNIFORM])["logits"][0]
        out.append((logits.numpy(), x["occupancy"][:N_UNIFORM].numpy() > 0.5, int(x["obj_id"])))
    return out


def _iou(logits: np.ndarray, labels: np.ndarray, level: float) -> float:
    p = logits > level
    return float((p & labels).sum()) / max(1, int((p | labels).sum()))


def evaluate_vae(vae, cfg_vae, dataset_dir: str | Path, *, seed: int = 123, levels: Sequence[float] = ISO_LEVELS,
                 samples_per_model: int = 2, unseen_dir: str | Path | None = None) -> VAEReport:
    """The :class:`VAEReport` of ``vae`` over the shapes of ``dataset_dir`` (seen and, when their
    samples exist, unseen instances; ``unseen_dir``: take the unseen instances' shapes from that
    dataset folder instead, e.g. a test split rendered apart); the iso-level is chosen on the
    seen ones only."""
    from lvs6d.loaders.shape_dataset import shape_sample_paths

    # each split's categories from its own folder: the obj_ids of another dataset folder are its own
    objects = {"seen": load_objects(dataset_dir), "unseen": load_objects(unseen_dir or dataset_dir)}
    items = {}
    for which, split in (("seen", "train"), ("unseen", "test")):
        try:
            paths = shape_sample_paths(unseen_dir if which == "unseen" and unseen_dir else dataset_dir, split)
        except ValueError:  # no shapes of that split (a folder without a test split)
            paths = []
        items[which] = shape_logits(vae, cfg_vae, paths, seed=seed, samples_per_model=samples_per_model) if paths else []
    if not items["seen"]:
        raise ValueError(f"{dataset_dir}: no shape samples of seen (train) instances to choose the iso-level on")
    by_level = {float(t): float(np.mean([_iou(lg, lb, t) for lg, lb, _ in items["seen"]])) for t in levels}
    iso = max(by_level, key=lambda t: (by_level[t], -abs(t)))   # ties: the level nearer 0
    per_cat: dict[str, dict] = {}
    for which, rows in items.items():
        for lg, lb, obj_id in rows:
            info = objects[which].get(obj_id)
            cat = per_cat.setdefault(info.category if info else "?", {"seen": [], "unseen": [], "occ": []})
            cat[which].append(_iou(lg, lb, iso))
            cat["occ"].append(float(lb.mean()))
    cats = []
    for name in sorted(per_cat):
        c = per_cat[name]
        occ = float(np.mean(c["occ"]))
        cats.append(CategoryIoU(name, float(np.mean(c["seen"])) if c["seen"] else float("nan"),
                                float(np.mean(c["unseen"])) if c["unseen"] else float("nan"),
                                len(c["seen"]) // samples_per_model, len(c["unseen"]) // samples_per_model,
                                occ, occ < THIN_FRACTION))
    return VAEReport(iso_logit=float(iso), iou_by_level=by_level, categories=cats)


def report_and_choose_iso(dataset_dir: str | Path, checkpoint: str | Path,
                          unseen_dir: str | Path | None = None) -> VAEReport:
    """Measure the VAE of ``checkpoint`` (:func:`evaluate_vae`), write ``vae_report.json`` beside
    it and store the iso-level chosen from the seen shapes in its config (``mesh_iso_logit``,
    and ``extra["iso_logit_from_data"]``, which ``lvs6d train`` carries into the detector)."""
    vae, cfg, _ = load_vae(checkpoint)
    report = evaluate_vae(vae, cfg.vae, dataset_dir, unseen_dir=unseen_dir)
    atomic_write_bytes(Path(checkpoint).with_name("vae_report.json"),
                       (json.dumps(report.to_json(), indent=2) + "\n").encode())
    update_checkpoint(checkpoint, config={"mesh_iso_logit": report.iso_logit},
                      extra={"iso_logit_from_data": report.iso_logit})
    return report
