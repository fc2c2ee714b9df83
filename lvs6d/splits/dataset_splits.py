"""The splits of a dataset folder: score its models, split its instances and HDRIs, write them.

Reads ``models/obj_OBJID.ply`` (mm), ``objects.json``, ``categories.json``, the splits
section of ``dataset_info.json["config"]`` and the environments of the done scenes; writes

- ``splits/categories.json``: per category its raw and normalised measures, score and subset,
  with the score (``splits.score``: complexity or reconstruction), method, thresholds and
  weights or VAE used;
- ``splits/instances.json``: {obj_id: "train" | "test"} (seen / unseen);
- ``splits/hdri.json``: {hdri name: "train" | "test"} (empty for procedural environments);
- the ``subset`` field of ``categories.json`` and the ``split`` field of ``objects.json``.

Every file is written atomically (through :mod:`lvs6d.dataset.files`), and the input
records are copied, never changed in place.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

from lvs6d import __version__
from lvs6d.catalogue.base import ObjectKey
from lvs6d.config import config_from_dict
from lvs6d.dataset import files as F
from lvs6d.dataset import layout as L
from lvs6d.dataset.bop_io import save_json
from lvs6d.dataset.records import ObjectInfo
from lvs6d.splits.assign import assign_subsets
from lvs6d.splits.complexity import (
    CURVATURE_RADIUS,
    N_SAMPLES,
    WEIGHTS,
    CategoryComplexity,
    ShapeMeasures,
    measure_rng,
    measure_shape,
    score_categories,
)
from lvs6d.splits.instances import hdri_split, instance_split
from lvs6d.splits.reconstruction import Reconstructor, ShapeItem, score_reconstruction, shape_item

SPLITS_DIR = "splits"
SPLIT_FILES = {"categories": "splits/categories.json", "instances": "splits/instances.json",
               "hdri": "splits/hdri.json"}


@dataclass(frozen=True)
class DatasetSplits:
    """Everything ``lvs6d split`` computes for one dataset folder.

    categories : dict name -> CategoryComplexity (sorted by name)
    subsets : dict name -> "easy" | "medium" | "hard"
    instances : dict obj_id -> "train" | "test"
    hdri : dict HDRI name -> "train" | "test"
    settings : the method, thresholds, fractions, seeds and weights used (JSON-ready)
    seconds : wall time of the measurements, s
    """

    categories: dict[str, CategoryComplexity]
    subsets: dict[str, str]
    instances: dict[int, str]
    hdri: dict[str, str]
    settings: dict = field(default_factory=dict)
    seconds: float = 0.0


def done_scenes(root: str | Path) -> list[tuple[str, int]]:
    """(split, scene_id) of every complete scene (with ``_DONE``), sorted."""
    root = Path(root)
    return [(split, scene_id) for split in F.split_folders(root) for scene_id in F.complete_scenes(root, split)]


def dataset_splits_config(root: str | Path):
    """The :class:`lvs6d.config.SplitsConfig` of a dataset (defaults for missing keys)."""

    info = F.load_dataset_info(root)
    section = (info.config or {}).get("splits") or {}
    return config_from_dict({"splits": section}).splits


def hdri_names(root: str | Path) -> list[str]:
    """File names of the HDRIs the done scenes use (``scene_info.json`` environment), sorted."""
    names = set()
    for split, scene_id in done_scenes(root):
        info = F.load_scene_info(L.scene_dir(Path(root), split, scene_id))
        path = (info.environment or {}).get("hdri_path")
        if path:
            names.add(Path(path).name)
    return sorted(names)


def measure_models(root: str | Path, objects: Mapping[int, ObjectInfo], *, seed: int,
                   n_samples: int = N_SAMPLES,
                   on_model: Callable[[int, int], None] | None = None) -> dict[str, list[ShapeMeasures]]:
    """Measure every model listed in ``objects`` (int obj_id -> objects.json entry); by category.

    The samples of model OBJID come from ``measure_rng(seed, "obj_OBJID")``.
    on_model(done, total) is called after each model.
    """
    per: dict[str, list[ShapeMeasures]] = {}
    ids = sorted(int(k) for k in objects)
    for i, obj_id in enumerate(ids):
        entry = objects[obj_id]
        mesh = F.load_model_m(root, obj_id).to_trimesh()
        try:
            m = measure_shape(mesh, measure_rng(seed, f"obj_{obj_id:06d}"), n_samples=n_samples)
        except ValueError as e:
            raise ValueError(f"obj {obj_id:06d}: {e}") from None
        per.setdefault(entry.category, []).append(m)
        if on_model:
            on_model(i + 1, len(ids))
    return per


def reconstruction_items(root: str | Path, objects: Mapping[int, ObjectInfo], instances: Mapping[int, str], *,
                         seed: int, on_model: Callable[[int, int], None] | None = None) -> list[ShapeItem]:
    """The shape samples of every model listed in ``objects`` for the reconstruction score,
    named ``source/category/instance`` (as the catalogue names them, so a catalogue and the
    dataset rendered from it get the same samples); ``instances``: obj_id -> "train" | "test"."""
    items = []
    ids = sorted(int(k) for k in objects)
    for i, obj_id in enumerate(ids):
        o = objects[obj_id]
        name = str(ObjectKey(o.source or "", o.category, str(o.instance)))
        try:
            items.append(shape_item(name, o.category, instances[obj_id] == "train",
                                    F.load_model_m(root, obj_id).to_trimesh(), seed=seed))
        except ValueError as e:
            raise ValueError(f"obj {obj_id:06d}: {e}") from None
        if on_model:
            on_model(i + 1, len(ids))
    return items


def compute_splits(root: str | Path, *, splits_cfg, seed: int = 0, n_samples: int = N_SAMPLES,
                   weights: Mapping[str, float] = WEIGHTS,
                   on_model: Callable[[int, int], None] | None = None,
                   reconstruct: Reconstructor | None = None) -> DatasetSplits:
    """Score the categories of a dataset and split its instances and HDRIs.

    Parameters
    ----------
    root : path
        Dataset folder.
    splits_cfg : lvs6d.config.SplitsConfig
        Score (complexity or reconstruction), subset method and thresholds, unseen / HDRI
        fractions, split seed.
    seed : int
        Seed of the surface samples of the measures (not of the splits).
    n_samples : int
        Surface samples per model (complexity score).
    reconstruct : Reconstructor, optional
        Needed by ``splits.score = "reconstruction"``: shape items in, reconstruction errors out
        (:func:`lvs6d.model.report.split_vae.build_reconstructor`); its ``info`` attribute, when it has
        one, goes into the settings.
    """
    root = Path(root)
    objects = F.load_objects(root)
    keys = {int(k): ObjectKey(o.source or "", o.category, str(o.instance)) for k, o in objects.items()}
    by_key = instance_split(list(keys.values()), unseen_fraction=splits_cfg.unseen_fraction,
                            seed=splits_cfg.seed)
    instances = {obj_id: by_key[k] for obj_id, k in sorted(keys.items())}
    settings = {"score": splits_cfg.score, "subset_method": splits_cfg.subset_method,
                "easy_max_score": splits_cfg.easy_max_score,
                "hard_min_score": splits_cfg.hard_min_score, "unseen_fraction": splits_cfg.unseen_fraction,
                "hdri_test_fraction": splits_cfg.hdri_test_fraction, "split_seed": splits_cfg.seed,
                "measure_seed": int(seed)}
    t0 = time.perf_counter()
    if splits_cfg.score == "reconstruction":
        if reconstruct is None:
            raise ValueError("splits.score=reconstruction needs a reconstructor "
                             "(lvs6d.model.report.split_vae.build_reconstructor; lvs6d split builds one)")
        items = reconstruction_items(root, objects, instances, seed=seed, on_model=on_model)
        cats = score_reconstruction(reconstruct(items), metric=splits_cfg.reconstruction_metric)
        settings.update({"reconstruction_metric": splits_cfg.reconstruction_metric,
                         "vae": dict(getattr(reconstruct, "info", {}) or {})})
    else:
        per = measure_models(root, objects, seed=seed, n_samples=n_samples, on_model=on_model)
        cats = score_categories(per, weights=weights)
        settings.update({"n_samples": int(n_samples), "curvature_radius": CURVATURE_RADIUS,
                         "weights": dict(weights)})
    seconds = time.perf_counter() - t0
    subsets = assign_subsets({c: v.score for c, v in cats.items()}, method=splits_cfg.subset_method,
                             easy_max_score=splits_cfg.easy_max_score,
                             hard_min_score=splits_cfg.hard_min_score)
    hdri = hdri_split(hdri_names(root), test_fraction=splits_cfg.hdri_test_fraction, seed=splits_cfg.seed)
    return DatasetSplits(categories=cats, subsets=subsets, instances=instances, hdri=hdri,
                         settings=settings, seconds=seconds)


def categories_record(result: DatasetSplits) -> dict:
    """The content of ``splits/categories.json``."""

    if result.settings.get("score") == "reconstruction":
        how = (f"the shape VAE's mean {result.settings.get('reconstruction_metric')} error on the "
               "category's unseen instances, min-max rescaled over the categories (docs/splits.md)")
    else:
        how = "weighted mean of the rank-normalised measures, min-max rescaled over the categories (docs/splits.md)"
    return {"lvs6d_version": __version__, "settings": result.settings, "score": how,
            "categories": {c: {"subset": result.subsets[c], "score": v.score, "n_instances": v.n_instances,
                               "measures": v.measures, "normalised": v.normalised}
                           for c, v in result.categories.items()}}


def write_splits(root: str | Path, result: DatasetSplits) -> list[Path]:
    """Write ``splits/`` and update ``categories.json`` / ``objects.json``; returns the paths."""
    root = Path(root)
    # a category without models stays null
    categories = [replace(c, subset=result.subsets.get(c.name)) for c in F.load_categories(root)]
    objects = {k: replace(o, split=result.instances[int(k)]) for k, o in F.load_objects(root).items()}
    paths = [root / p for p in SPLIT_FILES.values()]
    save_json(paths[0], categories_record(result))
    save_json(paths[1], {str(k): v for k, v in result.instances.items()})
    save_json(paths[2], result.hdri)
    return paths + [F.save_categories(root, categories), F.save_objects(root, objects)]


def resolve_splits_config(root: str | Path, overrides: Mapping[str, object] | None = None):
    """The dataset's splits config with ``overrides`` (splits-field -> value, e.g.
    ``{"subset_method": "thresholds"}``) applied, validated like ``--set splits.KEY=VALUE``."""
    import dataclasses


    cfg = dataset_splits_config(root)
    if overrides:
        cfg = config_from_dict({"splits": {**dataclasses.asdict(cfg), **dict(overrides)}}).splits
    return cfg
