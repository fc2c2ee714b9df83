"""A shape pool: shape samples of many procedural instances, for training the shape VAE without renders.

The VAE needs shapes, not images, and the procedural catalogue draws any number of new instances.
:func:`write_shape_pool` writes ``N`` instances of every category of a
:class:`~lvs6d.catalogue.procedural.ProceduralCatalogue` (its own catalogue seed) as a shape-only
dataset folder that ``lvs6d train-vae`` reads like any other:

- ``OUT/shapes/obj_OBJID.npz``: the contract's shape samples (``docs/format.md``, "Shape samples");
- ``OUT/objects.json``: category, instance and size of each, every one ``split: "train"``.

Object ids follow the catalogue's key order (sorted category, then instance index), so an
instance's file is a pure function of (catalogue seed, category, index, sampling seed). The
default catalogue seed (:data:`POOL_CATALOGUE_SEED`) is not the renders' default (0), so a pool
never holds an instance that a default render shows: every object of a default test split is
unseen by a VAE trained on the pool. Existing files are kept, so an interrupted run resumes.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lvs6d.catalogue.base import ObjectKey
from lvs6d.catalogue.procedural import SOURCE, ProceduralCatalogue
from lvs6d.dataset.files import save_objects
from lvs6d.dataset.records import ObjectInfo
from lvs6d.dataset.shape_samples import save_shape_samples, shape_path
from lvs6d.shapes.dataset_shapes import ShapeSampling, model_rng
from lvs6d.shapes.generate import prepare_shape, sample_prepared
from lvs6d.shapes.normalise import geometry_only, sphere_frame

# Catalogue seed of a pool unless told otherwise: any seed but the renders' default 0.
POOL_CATALOGUE_SEED = 1

# A pool's samples: fewer query points than a dataset's (each instance is seen a few times).
POOL_SAMPLING = ShapeSampling(n_uniform=20_000, n_near_per_level=10_000)


@dataclass(frozen=True)
class PoolJob:
    """One instance to sample (picklable)."""

    catalogue_seed: int
    key: ObjectKey
    obj_id: int
    out_path: Path
    seed: int
    sampling: ShapeSampling


@dataclass(frozen=True)
class PoolResult:
    """What became of one instance: its objects.json entry, and whether it was written now."""

    obj_id: int
    info: ObjectInfo
    written: bool
    seconds: float


def _object_info(key: ObjectKey, vertices_m: np.ndarray, faces: np.ndarray) -> ObjectInfo:
    geom = geometry_only(vertices_m, faces)
    frame = sphere_frame(geom.vertices, geom.faces)
    size = geom.vertices.max(0) - geom.vertices.min(0)
    return ObjectInfo(category=key.category, instance=key.instance, source=SOURCE, source_path=None,
                      split="train", sphere_radius_mm=round(float(frame.radius_mm), 4),
                      size_mm=tuple(round(float(s) * 1000.0, 4) for s in size), watertight=True)


def run_pool_job(job: PoolJob) -> PoolResult:
    """Generate one instance and write its samples (atomically) unless the file exists."""
    t0 = time.perf_counter()
    cat = ProceduralCatalogue(seed=job.catalogue_seed, instances_per_category=int(job.key.instance) + 1,
                              categories=(job.key.category,), cache_size=1)
    mesh = cat.load(job.key).mesh
    info = _object_info(job.key, np.asarray(mesh.vertices), np.asarray(mesh.faces))
    if job.out_path.exists():
        return PoolResult(job.obj_id, info, False, time.perf_counter() - t0)
    opts = job.sampling
    shape = prepare_shape(mesh, method=opts.method, n_threads=1)
    samples = sample_prepared(shape, model_rng(job.seed, job.obj_id), n_surface=opts.n_surface,
                              n_uniform=opts.n_uniform, n_near_per_level=opts.n_near_per_level,
                              near_sigmas=opts.near_sigmas)
    save_shape_samples(job.out_path, samples)
    return PoolResult(job.obj_id, info, True, time.perf_counter() - t0)


def _init_worker() -> None:
    os.environ["OMP_NUM_THREADS"] = "1"


def pool_jobs(out_dir: str | os.PathLike, *, instances_per_category: int, catalogue_seed: int = POOL_CATALOGUE_SEED,
              categories: tuple[str, ...] = (), seed: int = 0,
              sampling: ShapeSampling = POOL_SAMPLING) -> list[PoolJob]:
    """The jobs of a pool, in obj_id order (obj_id 1 is the first key of the catalogue)."""
    if instances_per_category < 1:
        raise ValueError(f"instances_per_category must be >= 1, got {instances_per_category}")
    cat = ProceduralCatalogue(seed=catalogue_seed, instances_per_category=instances_per_category,
                              categories=categories)
    return [PoolJob(int(catalogue_seed), key, i, shape_path(out_dir, i), int(seed), sampling)
            for i, key in enumerate(cat.keys(), start=1)]


def write_shape_pool(out_dir: str | os.PathLike, *, instances_per_category: int,
                     catalogue_seed: int = POOL_CATALOGUE_SEED, categories: tuple[str, ...] = (),
                     seed: int = 0, workers: int = 1, sampling: ShapeSampling = POOL_SAMPLING,
                     on_result=None) -> list[PoolResult]:
    """Write (or complete) a shape pool in ``out_dir``; see the module docstring.

    Parameters
    ----------
    out_dir : path-like
        The pool folder (created).
    instances_per_category : int
        Instances of each category (indices 0 .. N - 1 of the catalogue seed).
    catalogue_seed : int
        Seed of the procedural catalogue the instances come from.
    categories : tuple of str
        Only these categories (default: every default one).
    seed : int
        Sampling seed; an instance's samples depend on (seed, obj_id) only.
    workers : int
        Processes, one core each.
    sampling : ShapeSampling
        Point counts (default :data:`POOL_SAMPLING`).
    on_result : callable, optional
        Called with each :class:`PoolResult` as it comes.

    Returns
    -------
    list of PoolResult
        One per instance, by obj_id; ``objects.json`` is written last, so a pool folder that
        has one is complete.
    """
    jobs = pool_jobs(out_dir, instances_per_category=instances_per_category, catalogue_seed=catalogue_seed,
                     categories=categories, seed=seed, sampling=sampling)
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    results: list[PoolResult] = []

    def done(r: PoolResult) -> None:
        results.append(r)
        if on_result:
            on_result(r)

    if workers <= 1:
        for job in jobs:
            done(run_pool_job(job))
    else:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker) as ex:
            for r in ex.map(run_pool_job, jobs, chunksize=4):
                done(r)
    results.sort(key=lambda r: r.obj_id)
    save_objects(out_dir, {r.obj_id: r.info for r in results})
    return results

