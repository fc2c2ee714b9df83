"""How hard a category is to reconstruct: the shape VAE's error on the category's unseen instances.

The paper's subsets follow reconstruction difficulty. This score measures it directly: a shape
VAE (the bundled UniPR one, a given checkpoint, or one trained briefly on the *seen* instances;
:mod:`lvs6d.model.report.split_vae`) encodes each *unseen* instance's surface points in a few random
poses and decodes its occupancy; the error of that reconstruction, averaged over the
category's unseen instances, is its difficulty. Two errors are measured for every shape:

- ``chamfer``: the Chamfer distance 0.5 (mean_p min_g |p - g| + mean_g min_p |g - p|) between
  points on the reconstructed surface (marching cubes of the decoded field at the VAE's
  iso-level) and the true surface points, in units of the bounding-sphere radius. It is the
  paper's per-subset reconstruction metric (ACD rises from Easy to Hard in its Table 2) and it
  sees a misplaced surface the same on a solid and on a thin wall.
- ``iou``: the volume IoU of the decoded occupancy and the true one at uniform points of the
  unit ball (what ``lvs6d train-vae`` reports); the difficulty is 1 - IoU. It is harsh on thin
  walls and slender parts, whose few inside points a surface a grid step off misses
  (``lvs6d.model.report.vae_report``).

``splits.reconstruction_metric`` picks which one is the difficulty; both are reported. The
category's score is its difficulty min-max rescaled over the categories scored together (0:
easiest, 1: hardest), cut into subsets like the complexity score (:mod:`lvs6d.splits.assign`).
A category without unseen instances (one instance, or ``unseen_fraction`` 0) is scored on its
seen ones. This module prepares the shapes and turns per-shape errors into scores; the network
work is a callable from :mod:`lvs6d.model.report.split_vae` (``splits`` sits below ``model``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from lvs6d.dataset.shape_samples import ShapeSamples
from lvs6d.shapes.generate import prepare_shape, sample_prepared
from lvs6d.splits.complexity import CategoryComplexity, measure_rng, rank_normalise

METRICS = ("chamfer", "iou")
SCORES = ("complexity", "reconstruction")
# Shape samples per instance: surface points the encoder reads and the Chamfer distance is
# taken to, uniform queries of the IoU, near-surface queries per level (training only).
N_SURFACE = 2048
N_UNIFORM = 4096
N_NEAR_PER_LEVEL = 1024
# Reported per category; the difficulty is the chosen metric's value (chamfer, or 1 - iou).
MEASURE_NAMES = ("chamfer", "iou", "n_scored", "scored_on_seen")


@dataclass(frozen=True, eq=False)
class ShapeItem:
    """One instance made ready for the VAE.

    name : stable name ("source/category/instance" or "obj_000001"), seeds its samples and poses
    category : str
    seen : bool, a seen (train) instance
    samples : ShapeSamples in the spherical voxel space (canonical orientation)
    """

    name: str
    category: str
    seen: bool
    samples: ShapeSamples


@dataclass(frozen=True)
class ItemError:
    """The reconstruction error of one instance, mean over its poses.

    chamfer : float, units of the bounding-sphere radius
    iou : float in [0, 1]
    """

    name: str
    category: str
    seen: bool
    chamfer: float
    iou: float


# items -> their errors (any order of the items; one ItemError per item given)
Reconstructor = Callable[[Sequence[ShapeItem]], list[ItemError]]


def shape_item(name: str, category: str, seen: bool, mesh_m, *, seed: int) -> ShapeItem:
    """The shape samples of one mesh (metres, model frame) for the VAE, from
    ``measure_rng(seed, "recon/" + name)``: :data:`N_SURFACE` surface points, :data:`N_UNIFORM`
    uniform queries, 2 x :data:`N_NEAR_PER_LEVEL` near-surface ones (``lvs6d.shapes``)."""

    try:
        prepared = prepare_shape(mesh_m)
    except ValueError as e:
        raise ValueError(f"{name}: {e}") from None
    samples = sample_prepared(prepared, measure_rng(seed, f"recon/{name}"), n_surface=N_SURFACE,
                              n_uniform=N_UNIFORM, n_near_per_level=N_NEAR_PER_LEVEL)
    return ShapeItem(name=name, category=category, seen=bool(seen), samples=samples)


def items_to_score(items: Iterable[ShapeItem]) -> list[ShapeItem]:
    """The items a category is scored on: its unseen ones, or its seen ones when it has none."""
    items = list(items)
    with_unseen = {it.category for it in items if not it.seen}
    return [it for it in items if (not it.seen) or it.category not in with_unseen]


def score_reconstruction(errors: Sequence[ItemError], *, metric: str = "chamfer") -> dict[str, CategoryComplexity]:
    """One score per category from the errors of the shapes it is scored on.

    Parameters
    ----------
    errors : sequence of ItemError
        For each category, its unseen instances' errors (or, lacking any, its seen ones').
    metric : {"chamfer", "iou"}
        The difficulty: mean Chamfer distance, or 1 - mean IoU.

    Returns
    -------
    dict category -> CategoryComplexity (sorted by name): ``measures`` chamfer, iou (means),
    n_scored, scored_on_seen (1.0 when no unseen instance was there); ``normalised`` the
    rank-normalised difficulty under each metric; ``score`` the chosen difficulty min-max
    rescaled over the categories (0.5 for all when they are indistinguishable).
    """
    if metric not in METRICS:
        raise ValueError(f"reconstruction metric must be one of {METRICS}, got {metric!r}")
    per: dict[str, list[ItemError]] = {}
    for e in errors:
        per.setdefault(e.category, []).append(e)
    cats = sorted(per)
    if not cats:
        raise ValueError("no reconstruction errors to score")
    unseen_cats = {e.category for e in errors if not e.seen}
    raw = {c: {"chamfer": float(np.mean([e.chamfer for e in per[c]])),
               "iou": float(np.mean([e.iou for e in per[c]])),
               "n_scored": float(len(per[c])), "scored_on_seen": 0.0 if c in unseen_cats else 1.0}
           for c in cats}
    difficulty = {"chamfer": np.array([raw[c]["chamfer"] for c in cats]),
                  "iou": np.array([1.0 - raw[c]["iou"] for c in cats])}
    norm = {m: rank_normalise(d) for m, d in difficulty.items()}
    d = difficulty[metric]
    lo, hi = float(d.min()), float(d.max())
    score = (d - lo) / (hi - lo) if hi - lo > 1e-12 else np.full(len(cats), 0.5)
    return {c: CategoryComplexity(category=c, n_instances=int(raw[c]["n_scored"]), measures=raw[c],
                                  normalised={m: float(norm[m][i]) for m in METRICS}, score=float(score[i]))
            for i, c in enumerate(cats)}


def catalogue_items(catalogue, split: Mapping, *, seed: int) -> list[ShapeItem]:
    """The :class:`ShapeItem` of every instance of a catalogue; ``split``: ObjectKey ->
    "train" | "test" (:func:`lvs6d.splits.instances.instance_split`)."""
    return [shape_item(str(key), key.category, split[key] == "train", catalogue.load(key).mesh, seed=seed)
            for key in catalogue.keys()]


def score_catalogue_reconstruction(catalogue, reconstruct: Reconstructor, *, seed: int,
                                   unseen_fraction: float, split_seed: int,
                                   metric: str = "chamfer") -> dict[str, CategoryComplexity]:
    """Factory: the reconstruction difficulty of every category of a catalogue.

    The instances are split as ``lvs6d render`` / ``lvs6d split`` split them
    (``unseen_fraction``, ``split_seed``); ``reconstruct`` gets every item (the seen ones train
    or calibrate the VAE) and must return the errors of :func:`items_to_score`'s items.
    """
    from lvs6d.splits.instances import instance_split

    split = instance_split(catalogue.keys(), unseen_fraction=unseen_fraction, seed=split_seed)
    return score_reconstruction(reconstruct(catalogue_items(catalogue, split, seed=seed)), metric=metric)
