"""Shape samples for every model of a dataset folder, over a process pool.

Reads ``models/obj_OBJID.ply`` (BOP: millimetres, origin at the AABB centre) and, where
present, ``objects.json``; writes ``shapes/obj_OBJID.npz`` (``docs/format.md``). Each model draws
from its own generator, seeded by (run seed, obj_id) alone, so the files do not depend on the
number of workers or the order models finish in. A model that cannot be read or sampled is
reported with its file name; the others are still written.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lvs6d.dataset.files import dataset_file, list_model_files, load_objects, model_path
from lvs6d.dataset.files import load_model_m as load_model_file_m
from lvs6d.dataset.records import ObjectInfo
from lvs6d.dataset.shape_samples import save_shape_samples, shape_path
from lvs6d.shapes.generate import prepare_shape, sample_prepared

# Tag of the shape-sample stream in the seed sequence, so that (seed, obj_id) here never
# collides with another stream seeded from (seed, index) elsewhere in lvs6d.
SHAPES_STREAM = 0x5A4E  # "shapes"

# Relative disagreement (-) between the measured radius and objects.json's sphere_radius_mm
# above which a note is reported (1e-3: 0.1 mm on a 10 cm object).
RADIUS_RTOL = 1e-3


class ShapeSampleError(RuntimeError):
    """A model could not be read or sampled; the message names the file."""


@dataclass(frozen=True)
class ModelEntry:
    """A model of a dataset folder.

    Attributes
    ----------
    obj_id : int
    path : Path
        Its PLY file (millimetres).
    info : ObjectInfo or None
        Its ``objects.json`` record (None without one).
    """

    obj_id: int
    path: Path
    info: ObjectInfo | None = None


@dataclass(frozen=True)
class ShapeSampling:
    """How each model is sampled: the options of :func:`lvs6d.shapes.generate.sample_shape`.

    Attributes
    ----------
    n_surface : int
        Surface points (at least 2048).
    n_uniform : int
        Query points uniform in the unit ball.
    n_near_per_level : int
        Near-surface query points per noise level.
    near_sigmas : tuple of float
        Gaussian noise per axis of the near-surface levels, units of the sphere radius.
    method : {"auto", "rays", "capped", "winding", "exact"}
        Inside test.
    """

    n_surface: int = 2048
    n_uniform: int = 100_000
    n_near_per_level: int = 50_000
    near_sigmas: tuple[float, ...] = (0.005, 0.05)
    method: str = "auto"

    def __post_init__(self) -> None:
        for name in ("n_surface", "n_uniform", "n_near_per_level"):
            object.__setattr__(self, name, int(getattr(self, name)))
        object.__setattr__(self, "near_sigmas", tuple(float(s) for s in self.near_sigmas))


@dataclass(frozen=True)
class ShapeJob:
    """Everything a worker needs to write one model's samples (picklable)."""

    model: ModelEntry
    out_path: Path
    seed: int
    sampling: ShapeSampling


@dataclass(frozen=True)
class ShapeResult:
    """What happened to one model.

    Attributes
    ----------
    obj_id : int
    path : Path
        The npz written (or that would have been).
    status : str
        ``"written"``, ``"skipped"`` (file exists) or ``"failed"``.
    method : str
        Inside test used (``""`` unless written).
    closed : bool or None
        The mesh check's verdict.
    n_points : int
        Labelled query points.
    seconds : float
        Wall time for the model.
    error : str
        Why it failed, naming the model file (``""`` otherwise).
    notes : tuple of str
        Warnings, e.g. a ``watertight`` flag the mesh check contradicts.
    """

    obj_id: int
    path: Path
    status: str
    method: str = ""
    closed: bool | None = None
    n_points: int = 0
    seconds: float = 0.0
    error: str = ""
    notes: tuple[str, ...] = ()


def model_rng(seed: int, obj_id: int) -> np.random.Generator:
    """The generator of one model's samples: a function of (seed, obj_id) only."""
    return np.random.default_rng(np.random.SeedSequence([SHAPES_STREAM, int(seed), int(obj_id)]))


def list_models(dataset_dir: str | os.PathLike) -> list[ModelEntry]:
    """The models of a dataset folder, by obj_id.

    Parameters
    ----------
    dataset_dir : path-like
        A folder with ``models/obj_OBJID.ply`` and optionally ``objects.json``.

    Returns
    -------
    list of ModelEntry
        Every PLY of ``models/``; an ``objects.json`` entry without its PLY raises
        :class:`ShapeSampleError` naming the missing file.
    """
    root = Path(dataset_dir)
    try:
        found = list_model_files(root)
    except FileNotFoundError as e:
        raise ShapeSampleError(str(e)) from e
    infos: dict[int, ObjectInfo] = {}
    objects_json = dataset_file(root, "objects")
    if objects_json.exists():
        try:
            infos = load_objects(root)
        except ValueError as e:
            raise ShapeSampleError(f"{objects_json}: cannot read: {e}") from e
    missing = sorted(set(infos) - set(found))
    if missing:
        raise ShapeSampleError(f"{model_path(root, missing[0])}: listed in "
                               f"objects.json but missing ({len(missing)} missing in all)")
    return [ModelEntry(obj_id=i, path=found[i], info=infos.get(i)) for i in sorted(found)]


def load_model_m(path: str | os.PathLike):
    """Read a BOP model (millimetres) as a trimesh in metres.

    Parameters
    ----------
    path : path-like
        PLY (or any format trimesh reads), millimetres.

    Returns
    -------
    trimesh.Trimesh
        Vertices in metres, model frame; no visuals.
    """
    try:
        return load_model_file_m(path).to_trimesh()
    except (OSError, ValueError) as e:  # the message names the file
        raise ShapeSampleError(str(e)) from e


def run_job(job: ShapeJob) -> ShapeResult:
    """Sample one model and write its npz (atomically); never raises for a bad model."""
    t0 = time.perf_counter()
    path = job.model.path
    try:
        opts = job.sampling
        shape = prepare_shape(load_model_m(path), method=opts.method, n_threads=1)
        samples = sample_prepared(shape, model_rng(job.seed, job.model.obj_id),
                                  n_surface=opts.n_surface, n_uniform=opts.n_uniform,
                                  n_near_per_level=opts.n_near_per_level,
                                  near_sigmas=opts.near_sigmas)
        save_shape_samples(job.out_path, samples)
    except Exception as e:
        msg = str(e) if str(path) in str(e) else f"{path}: {type(e).__name__}: {e}"
        return ShapeResult(job.model.obj_id, job.out_path, "failed", error=msg,
                           seconds=time.perf_counter() - t0)
    notes = []
    flag = job.model.info.watertight if job.model.info else None
    if flag is True and not shape.check.closed:
        notes.append(f"objects.json says watertight, but {shape.check.n_open_edges} edges are "
                     f"open: used '{shape.field.method}'")
    r_info = job.model.info.sphere_radius_mm if job.model.info else None
    if r_info and abs(samples.radius_mm - float(r_info)) > RADIUS_RTOL * float(r_info):
        notes.append(f"radius {samples.radius_mm:.3f} mm differs from objects.json's "
                     f"sphere_radius_mm {float(r_info):.3f}")
    return ShapeResult(job.model.obj_id, job.out_path, "written", method=shape.field.method,
                       closed=shape.check.closed, n_points=len(samples.query_points),
                       seconds=time.perf_counter() - t0, notes=tuple(notes))


def _init_worker() -> None:
    # One core per worker: libigl reads IGL_NUM_THREADS at its first parallel call.
    os.environ["IGL_NUM_THREADS"] = "1"
    os.environ["OMP_NUM_THREADS"] = "1"


def write_shapes(dataset_dir: str | os.PathLike, *, seed: int = 0, workers: int = 1,
                 sampling: ShapeSampling = ShapeSampling(), overwrite: bool = False,
                 obj_ids: list[int] | None = None, on_result=None) -> list[ShapeResult]:
    """Write ``shapes/obj_OBJID.npz`` for the models of a dataset folder.

    Parameters
    ----------
    dataset_dir : path-like
        The dataset folder.
    seed : int
        Run seed; a model's samples depend on (seed, obj_id) only.
    workers : int
        Processes (1: in this process). Each uses one core.
    sampling : ShapeSampling
        Point counts, noise levels and inside test (default: the contract's defaults).
    overwrite : bool
        Rewrite existing files (else they are skipped).
    obj_ids : list of int, optional
        Only these models.
    on_result : callable, optional
        Called with each :class:`ShapeResult` as it comes (progress).

    Returns
    -------
    list of ShapeResult
        One per model, by obj_id.
    """
    models = list_models(dataset_dir)
    if obj_ids is not None:
        wanted = {int(i) for i in obj_ids}
        unknown = sorted(wanted - {m.obj_id for m in models})
        if unknown:
            raise ShapeSampleError(f"{model_path(dataset_dir, unknown[0])}: no such model")
        models = [m for m in models if m.obj_id in wanted]
    results: list[ShapeResult] = []
    jobs = []
    for m in models:
        out = shape_path(dataset_dir, m.obj_id)
        if out.exists() and not overwrite:
            results.append(ShapeResult(m.obj_id, out, "skipped"))
            continue
        jobs.append(ShapeJob(m, out, int(seed), sampling))
    for r in results:
        if on_result:
            on_result(r)

    def done(r: ShapeResult) -> None:
        results.append(r)
        if on_result:
            on_result(r)

    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            done(run_job(job))
    else:
        # spawn, not fork: a forked child of a process that already started Embree's or
        # libigl's thread pools can deadlock.
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx,
                                 initializer=_init_worker) as pool:
            futures = [(job, pool.submit(run_job, job)) for job in jobs]
            for job, fut in futures:
                try:
                    done(fut.result())
                except BrokenProcessPool as e:
                    done(ShapeResult(job.model.obj_id, job.out_path, "failed",
                                     error=f"{job.model.path}: worker died: {e}"))
    return sorted(results, key=lambda r: r.obj_id)
