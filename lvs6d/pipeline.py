"""A render run: sample each scene, render both views, compute ground truth, write.

Scene ``i`` is a pure function of (config, run seed, i): its random streams come from the
run seed and the index alone, so the same scene comes out whatever order, shard or worker
renders it, and a rerun over a folder skips done scenes and reproduces the rest exactly.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from lvs6d.catalogue.base import Catalogue
from lvs6d.config import Config
from lvs6d.dataset import layout as L
from lvs6d.dataset.files import load_scene_gt
from lvs6d.dataset.runlock import build_run_lock
from lvs6d.dataset.writer import SceneWriter, clear_stale_temp_dirs, write_dataset_files
from lvs6d.executors import Executor, InlineExecutor, report_pair
from lvs6d.export.shard_stream import MergeReport, build_shard_stream
from lvs6d.hdri.library import known_hdri_problems
from lvs6d.render.base import Renderer
from lvs6d.shapes.dataset_shapes import write_shapes


@dataclass
class RunReport:
    """What a run did."""

    done: list[int] = field(default_factory=list)       # scenes written by this run
    skipped: list[int] = field(default_factory=list)    # already complete
    pairs: int = 0
    seconds: float = 0.0
    stage_s: dict = field(default_factory=dict)         # summed per-stage timings
    problems: list[str] = field(default_factory=list)   # bad assets / HDRIs met, "path: reason (action)"
    shards: MergeReport | None = None                   # output.layout webdataset: the shard set's state


# Key of the timings render_scene returns for a scene another attempt had already written.
ALREADY_DONE = "already_done"


def shard_indices(n_scenes: int, shard: tuple[int, int] = (0, 1)) -> range:
    """Scene indices of shard ``(I, N)``: those congruent to I mod N, as a lazy range (a run
    may hold 10^9 scenes; ``len`` and ``in`` cost nothing)."""
    i, n = shard
    if not (n >= 1 and 0 <= i < n):
        raise ValueError(f"--shard: expected I/N with 0 <= I < N, got {i}/{n}")
    return range(i, max(int(n_scenes), 0), n)


@dataclass(frozen=True)
class PendingScenes:
    """The scenes of a shard still to render, in index order, never listed in memory.

    shard : the shard's indices (:func:`shard_indices`). done : those already complete, a
    subset of ``shard`` read from the split folder (bounded by what is on disk).
    """

    shard: range
    done: frozenset

    def __len__(self) -> int:
        return len(self.shard) - len(self.done)

    def __iter__(self):
        return (i for i in self.shard if i not in self.done)

    def __contains__(self, i) -> bool:
        return i in self.shard and i not in self.done


def stale_temp_ids(root: Path, split: str, pending: PendingScenes) -> list[int]:
    """Scenes of ``pending`` with a temporary folder on disk (from one listing of the split)."""
    return sorted(i for i in L.list_split(root, split).temporary if i in pending)


def render_scene(root: Path, cfg, seed: int, scene_index: int, catalogue: Catalogue, renderer,
                 compute_frame_gt: Callable, on_pair: Callable[[], None] | None = None) -> dict:
    """Sample, render and write scene ``scene_index``; returns its per-stage timings (s)."""
    if L.is_done(root, cfg.output.split, scene_index):
        # A retried task whose first attempt finished after all (Ray): nothing to do.
        return {ALREADY_DONE: 1.0}
    from threadpoolctl import threadpool_limits
    # The numpy of a scene is small products (poses, vertices): a second BLAS thread only spins
    # between them (0.3 CPU-s of a 1920 x 1200 pair, the llvmpipe and encoder threads' time).
    with threadpool_limits(limits=1, user_api="blas"):
        return _render_scene(root, cfg, seed, scene_index, catalogue, renderer, compute_frame_gt, on_pair)


def _render_scene(root: Path, cfg, seed: int, scene_index: int, catalogue: Catalogue, renderer,
                  compute_frame_gt: Callable, on_pair: Callable[[], None] | None) -> dict:
    """:func:`render_scene` once the scene is known to be pending."""
    from lvs6d.render.camera_effects import apply_pair_effects, build_camera_effects, sample_pair_effects
    from lvs6d.render.stereo_gt import stereo_ground_truth
    from lvs6d.scene.sampler import sample_scene, scene_streams

    t = {"sampling": 0.0, "rgb": 0.0, "ground_truth": 0.0, "writing": 0.0}
    t0 = time.perf_counter()
    scene = sample_scene(cfg, catalogue, seed, scene_index)
    assets = {o.obj_id: catalogue.load(o.key) for o in scene.objects}
    t["sampling"] = time.perf_counter() - t0
    effects_ranges = build_camera_effects(cfg.effects)
    effects_rng = scene_streams(seed, scene_index, cfg.output.split)["effects"]
    K = scene.rig.intrinsics
    with SceneWriter(root, cfg.output.split, scene_index, depth_scale=cfg.output.depth_scale,
                     png_compression=cfg.output.png_compression,
                     disparity_scale=cfg.output.disparity_scale) as w:
        for im_id in range(len(scene.frames)):
            a = time.perf_counter()
            rgb = renderer.render_pair(scene, im_id, assets)
            # Camera effects (effects.enabled; None: the images as rendered, nothing drawn).
            effects = sample_pair_effects(effects_rng, effects_ranges, K.cx, K.cy)
            left, right = apply_pair_effects(rgb.left, rgb.right, effects, cx=K.cx, cy=K.cy)
            b = time.perf_counter()
            gt = compute_frame_gt(scene, im_id, assets)
            stereo = (stereo_ground_truth(gt.left.depth_m, gt.right.depth_m, K.fx, scene.rig.baseline_m)
                      if cfg.output.stereo_gt else None)
            c = time.perf_counter()
            w.write_frame(scene, im_id, left, right, gt, assets, stereo=stereo, effects=effects)
            d = time.perf_counter()
            t["rgb"] += b - a
            t["ground_truth"] += c - b
            t["writing"] += d - c
            if on_pair:
                on_pair()
        a = time.perf_counter()
        timings = dict(t, total=time.perf_counter() - t0)
        w.finish(scene, timings)
        t["writing"] += time.perf_counter() - a
    t["total"] = time.perf_counter() - t0
    return t


def write_scene_shapes(root: Path, cfg, scene_index: int) -> None:
    """Shape samples of the objects of a finished scene that have none yet."""

    gt = load_scene_gt(L.scene_dir(root, cfg.output.split, scene_index), "left")
    obj_ids = sorted({g.obj_id for recs in gt.values() for g in recs})
    failed = [r for r in write_shapes(root, seed=0, workers=1, obj_ids=obj_ids) if r.status == "failed"]
    if failed:
        raise RuntimeError(f"shape samples failed: {failed[0].error}")


# Per-process state of a pool worker: its own catalogue, renderer and ground-truth pass,
# built on its first scene (OpenGL contexts cannot cross processes) and kept for the next.
_WORKER_STATE: dict = {}


@dataclass(frozen=True)
class SceneJob:
    """What a worker process needs to render any scene of a run (picklable)."""

    root: Path
    cfg: Config
    seed: int


def _worker_state(job: SceneJob) -> dict:
    key = (str(job.root), job.seed, repr(job.cfg))
    if _WORKER_STATE.get("key") != key:
        import atexit

        from lvs6d.catalogue import build_catalogue
        from lvs6d.render import build_renderer
        from lvs6d.render.groundtruth import build_groundtruth_pass
        _close_worker_state()
        renderer = build_renderer(job.cfg.render, job.cfg.camera)
        gt_pass = build_groundtruth_pass(job.cfg.render, job.cfg.camera)
        _WORKER_STATE.update(key=key, catalogue=build_catalogue(job.cfg.objects), renderer=renderer,
                             gt_pass=gt_pass)
        atexit.register(_close_worker_state)
    return _WORKER_STATE


def _close_worker_state() -> None:
    if "key" in _WORKER_STATE:
        _WORKER_STATE.pop("gt_pass").close()
        _WORKER_STATE.pop("renderer").close()
        _WORKER_STATE.clear()


def render_scene_job(job: SceneJob, scene_index: int) -> dict:
    """Render one scene in a worker process (see :mod:`lvs6d.executors`); its timings (s)."""
    st = _worker_state(job)
    return render_scene(job.root, job.cfg, job.seed, scene_index, st["catalogue"], st["renderer"],
                        st["gt_pass"].frame, report_pair)


def _problems(catalogue: Catalogue) -> list[str]:
    """The bad assets and HDRIs this process met, for the end-of-run summary."""
    from lvs6d.catalogue import catalogue_problems
    return ([str(p) for p in catalogue_problems(catalogue)]
            + [f"{path}: {reason} (skipped)" for path, reason in sorted(known_hdri_problems().items())])


@dataclass(frozen=True)
class RunParts:
    """The collaborators a render run uses; each one left None is built from the run's config.

    Attributes
    ----------
    renderer : Renderer or None
        The backend of the in-process scenes (:func:`lvs6d.render.build_renderer`).
    catalogue : Catalogue or None
        The object sources (:func:`lvs6d.catalogue.build_catalogue` of ``cfg.objects``).
    executor : Executor or None
        Where scenes run (:func:`lvs6d.executors.build_executor`); None: in this process.
    """

    renderer: Renderer | None = None
    catalogue: Catalogue | None = None
    executor: Executor | None = None


def render_dataset(root: Path, cfg, seed: int, n_scenes: int, *, shard: tuple[int, int] = (0, 1),
                   shapes: bool = False, progress: Callable[[int, int], None] | None = None,
                   parts: RunParts = RunParts()) -> RunReport:
    """Render the scenes of one shard of a run into ``root`` (resuming where it stopped).

    shapes : also write ``shapes/obj_OBJID.npz`` for the objects of each scene as it is done
        (the same files ``lvs6d shapes DIR`` writes with its default seed). Written by this
        process, one scene at a time, so workers never race on a shared object's file.
    progress(pairs_done, pairs_total) is called after every stereo pair, whichever worker
        rendered it.
    parts : the renderer, catalogue and executor (:class:`RunParts`). The executor is where
        scenes run (:func:`lvs6d.executors.build_executor`); default in this process, with the
        renderer. Out-of-process workers build their own renderers; this process writes the
        dataset-level files first, then hands out the scene indices.

    Before anything else this process claims the shard's scenes (:mod:`lvs6d.dataset.runlock`)
    and holds the claim until it returns: while another live run holds any of them, it raises
    :class:`~lvs6d.dataset.runlock.RunLockedError` having written nothing.
    """
    with build_run_lock(Path(root), cfg.output.split, shard_indices(n_scenes, shard), shard=shard):
        return _render_claimed(root, cfg, seed, n_scenes, shard=shard, shapes=shapes, progress=progress,
                               parts=parts)


def _render_claimed(root: Path, cfg, seed: int, n_scenes: int, *, shard: tuple[int, int], shapes: bool,
                    progress: Callable[[int, int], None] | None, parts: RunParts) -> RunReport:
    """:func:`render_dataset`, once this process holds the run lock on the shard's scenes."""
    from lvs6d.catalogue import build_catalogue
    from lvs6d.render import build_renderer
    from lvs6d.render.groundtruth import build_groundtruth_pass

    root = Path(root)
    renderer, catalogue, executor = parts.renderer, parts.catalogue, parts.executor
    executor = executor or InlineExecutor()
    inline = isinstance(executor, InlineExecutor)
    catalogue = catalogue or build_catalogue(cfg.objects)
    own = renderer is None
    renderer = renderer or build_renderer(cfg.render, cfg.camera)
    gt_pass = build_groundtruth_pass(cfg.render, cfg.camera) if inline else None
    try:
        from lvs6d.splits.instances import build_instance_split
        split_of = {catalogue.obj_id(k): v for k, v in build_instance_split(catalogue.keys(), cfg.splits).items()}
        write_dataset_files(root, cfg, seed, renderer.name, catalogue, splits=split_of)
        ids = shard_indices(n_scenes, shard)
        report = RunReport()
        stream = None
        if cfg.output.layout == "webdataset":
            # Shards written as scenes finish (lvs6d/export/shard_stream.py); the scenes already
            # in written shards are done, the others are staged in the split folder until theirs is.
            stream = build_shard_stream(root, cfg, ids, shard=shard, n_scenes=n_scenes)
            in_shards = ids[:len(ids) - len(stream.pending())]
            report.skipped = list(in_shards)
            ids = stream.pending()
        # The done scenes from one listing of the split folder, not a look per index: a shard
        # may hold 10^9 scenes, and only what is on disk is ever held in memory.
        staged = sorted(i for i in L.list_split(root, cfg.output.split).done if i in ids)
        report.skipped += staged
        todo = PendingScenes(ids, frozenset(staged))
        # Leftovers of an interrupted run.
        clear_stale_temp_dirs(root, cfg.output.split, stale_temp_ids(root, cfg.output.split, todo))
        total = len(todo) * cfg.scene.frames_per_scene
        t0 = time.perf_counter()

        def on_pair():
            report.pairs += 1
            if progress:
                progress(report.pairs, total)

        if inline:
            def fn(i):
                return render_scene(root, cfg, seed, i, catalogue, renderer, gt_pass.frame, report_pair)
        else:
            import functools
            fn = functools.partial(render_scene_job, SceneJob(root=root, cfg=cfg, seed=seed))
        if stream is not None:
            stream.advance()        # scenes a killed run left staged
        for i, t in executor.map_scenes(fn, todo, on_pair):
            if t.get(ALREADY_DONE):
                report.skipped.append(i)
            else:
                for k, v in t.items():
                    report.stage_s[k] = report.stage_s.get(k, 0.0) + v
                report.done.append(i)
                if shapes:
                    a = time.perf_counter()
                    write_scene_shapes(root, cfg, i)
                    report.stage_s["shapes"] = report.stage_s.get("shapes", 0.0) + time.perf_counter() - a
            if stream is not None:
                # In scene order: a scene that finished before its turn waits, staged on disk.
                a = time.perf_counter()
                stream.advance()
                report.stage_s["shards"] = report.stage_s.get("shards", 0.0) + time.perf_counter() - a
        if stream is not None:
            a = time.perf_counter()
            report.shards = stream.finish()
            report.stage_s["shards"] = report.stage_s.get("shards", 0.0) + time.perf_counter() - a
        report.seconds = time.perf_counter() - t0
        # Attempts that died mid-scene (a killed worker Ray retried elsewhere) left folders.
        clear_stale_temp_dirs(root, cfg.output.split, stale_temp_ids(root, cfg.output.split, todo))
        report.done.sort()  # completion order varies with workers
        report.problems = _problems(catalogue)
        return report
    finally:
        if gt_pass is not None:
            gt_pass.close()
        if own:
            renderer.close()
