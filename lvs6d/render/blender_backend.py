"""The Blender (Cycles) RGB backend: photoreal path tracing behind the :class:`Renderer` interface.

Blender runs as a Python module (``bpy==5.0.1``, the ``blender`` extra) in a worker subprocess
(:mod:`lvs6d.render.blender_worker`), never in this process:

- **one scene build per lvs6d scene**: the first view of a scene sends its table, environment,
  lights and placed objects (meshes only the worker does not hold yet, as
  :class:`~lvs6d.render.blender_payload.MeshPayload` arrays); every further view of that scene,
  left or right, of any frame, only moves a camera ("left" and "right" camera objects of the
  same build). Cycles keeps its synced scene between them (persistent data);
- **a worker that does not leak**: Blender's memory grows over many scenes in one process, so
  the worker is replaced every ``restart_every`` scenes (0: never); its resident memory after
  each request is in :attr:`BlenderRenderer.worker_rss_mb` (benchmarks/render_blender.py shows
  it flat over 30 scenes);
- **a crash is an error, not a hang**: see :mod:`lvs6d.render.blender_process`.

Per view the Cycles seed is a hash of (run seed, scene index, frame, view), so a rerun renders
the same noise and two frames never share a noise pattern.

What the worker builds and how the camera follows K: :mod:`lvs6d.render.blender_scene`.
Ground truth stays the shared geometric pass's (:mod:`lvs6d.render.groundtruth`); Cycles'
own depth and object-index passes are available through :meth:`BlenderRenderer.render_passes`
for checking that both agree.
"""

from __future__ import annotations

import time
import weakref
import zlib
from collections.abc import Mapping, Sequence

import numpy as np

from lvs6d.catalogue.base import ObjectAsset
from lvs6d.render.base import Renderer, StereoRGB
from lvs6d.render.blender_payload import (
    CyclesSettings,
    PlacedMesh,
    ScenePayload,
    ViewRequest,
    ViewResult,
    build_mesh_payload,
)
from lvs6d.render.blender_process import (
    BlenderWorkerError,
    WorkerProcess,
    build_worker_process,
)
from lvs6d.scene.data import Intrinsics, Scene

__all__ = ["BlenderRenderer", "BlenderWorkerError", "build_blender_renderer", "view_seed"]


def view_seed(scene: Scene, frame_index: int, view: str) -> int:
    """Cycles seed of one view, 0 .. 2^31 - 1: a function of the run seed, scene, frame, view."""
    return zlib.crc32(f"{scene.seed}/{scene.scene_index}/{frame_index}/{view}".encode()) & 0x7FFFFFFF


class BlenderRenderer(Renderer):
    """RGB through Cycles in a Blender worker process.

    Parameters
    ----------
    settings : CyclesSettings | None
        Samples, denoising, bounces, device, threads, pixel filter, clipping (default:
        ``CyclesSettings()``).
    restart_every : int
        Replace the worker after this many scene builds (0: never).
    timeout_s : float
        Longest wait for one request (a scene build, or the views of one frame); the worker is
        killed and :class:`BlenderWorkerError` raised after it.
    """

    name = "blender"

    def __init__(self, *, settings: CyclesSettings | None = None, restart_every: int = 10,
                 timeout_s: float = 3600.0):
        if restart_every < 0:
            raise ValueError(f"restart_every must be 0 (never) or more, got {restart_every}")
        self.settings = settings if settings is not None else CyclesSettings()
        self.restart_every = int(restart_every)
        self.timeout_s = float(timeout_s)
        self._worker: WorkerProcess | None = None
        self._scenes_in_worker = 0
        self._held_keys: set[int] = set()            # mesh keys the current worker holds
        self._keys: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()   # asset -> key
        self._next_key = 1
        self._built: tuple | None = None              # (scene, assets tuple) the worker holds
        self.worker_starts = 0
        self.scene_builds = 0
        self.worker_rss_mb: list[float] = []          # after every request
        self.timings_s: dict[str, float] = {"worker_start": 0.0, "build": 0.0, "render": 0.0,
                                            "render_cpu": 0.0, "read": 0.0, "composite": 0.0, "request": 0.0}

    # -- the worker ---------------------------------------------------------------------------

    @property
    def device(self) -> str | None:
        """The Cycles device of the running worker ("CPU", "OPTIX", "CUDA"), None before one."""
        return self._worker.info["device"] if self._worker is not None else None

    @property
    def worker_pid(self) -> int | None:
        return self._worker.pid if self._worker is not None and self._worker.alive else None

    def _stop_worker(self) -> None:
        if self._worker is not None:
            self._worker.close()
        self._worker, self._built, self._held_keys, self._scenes_in_worker = None, None, set(), 0

    def _ensure_worker(self) -> WorkerProcess:
        if self._worker is not None and not self._worker.alive:
            self._stop_worker()
        if self._worker is not None and self.restart_every and self._scenes_in_worker >= self.restart_every:
            self._stop_worker()
        if self._worker is None:
            t0 = time.perf_counter()
            self._worker = build_worker_process(self.settings)
            self.timings_s["worker_start"] += time.perf_counter() - t0
            self.worker_starts += 1
        return self._worker

    def _request(self, msg: tuple, doing: str) -> tuple:
        worker = self._worker
        try:
            return worker.request(msg, doing, self.timeout_s)
        finally:
            self.worker_rss_mb.append(worker.rss_mb)
            if not worker.alive:
                self._stop_worker()

    # -- scenes -------------------------------------------------------------------------------

    def _mesh_key(self, asset: ObjectAsset) -> int:
        key = self._keys.get(asset)
        if key is None:
            key, self._next_key = self._next_key, self._next_key + 1
            self._keys[asset] = key
        return key

    def _ensure_built(self, scene: Scene, assets: Mapping[int, ObjectAsset]) -> None:
        missing = sorted({o.obj_id for o in scene.objects} - set(assets))
        if missing:
            raise KeyError(f"no asset given for obj_id(s) {missing}")
        used = tuple(assets[o.obj_id] for o in scene.objects)
        b = self._built
        if b is not None and b[0] is scene and len(b[1]) == len(used) and all(x is y for x, y in zip(b[1], used)) \
                and self._worker is not None and self._worker.alive:
            return
        if self._worker is not None and self.restart_every and self._scenes_in_worker >= self.restart_every:
            self._stop_worker()
        self._ensure_worker()
        self._built = None
        objects, meshes = [], {}
        for n, (o, a) in enumerate(zip(scene.objects, used)):
            key = self._mesh_key(a)
            if key not in self._held_keys and key not in meshes:
                meshes[key] = build_mesh_payload(a)
            objects.append(PlacedMesh(key, np.asarray(o.T_world_from_obj, dtype=np.float64), n + 1,
                                      None if o.material is None else o.material.to_dict()))
        payload = ScenePayload(table=scene.table, environment=scene.environment, lights=tuple(scene.lights),
                               objects=tuple(objects), meshes=meshes)
        t0 = time.perf_counter()
        keys, _ = self._request(("build", payload), f"building scene {scene.scene_index:06d}")
        self.timings_s["build"] += time.perf_counter() - t0
        self._held_keys = set(keys)
        self._scenes_in_worker += 1
        self.scene_builds += 1
        self._built = (scene, used)

    def _render(self, scene: Scene, assets: Mapping[int, ObjectAsset], views: Sequence[ViewRequest],
                passes: bool) -> list[ViewResult]:
        self._ensure_built(scene, assets)
        t0 = time.perf_counter()
        (results,) = self._request(("render", list(views), passes),
                                   f"rendering {len(views)} view(s) of scene {scene.scene_index:06d}")
        self.timings_s["request"] += time.perf_counter() - t0
        for r in results:
            for k in ("render", "render_cpu", "read", "composite"):
                self.timings_s[k] += r.timings_s[k]
        return results

    # -- the Renderer interface ---------------------------------------------------------------

    def render_view(self, scene: Scene, assets: Mapping[int, ObjectAsset],
                    T_world_from_cam: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
        """See :meth:`lvs6d.render.base.Renderer.render_view`: (H, W, 3) uint8 sRGB."""
        return self.render_passes(scene, assets, T_world_from_cam, intrinsics, passes=False).rgb

    def render_pair(self, scene: Scene, frame_index: int,
                    assets: Mapping[int, ObjectAsset]) -> StereoRGB:
        """Both views of ``scene.frames[frame_index]`` in one request to the worker."""
        frame, rig = scene.frames[frame_index], scene.rig
        views = [ViewRequest(frame.T_world_from_cam(rig, v), rig.intrinsics, view_seed(scene, frame_index, v), v)
                 for v in ("left", "right")]
        left, right = self._render(scene, assets, views, passes=False)
        return StereoRGB(left=left.rgb, right=right.rgb)

    def render_passes(self, scene: Scene, assets: Mapping[int, ObjectAsset], T_world_from_cam: np.ndarray,
                      intrinsics: Intrinsics, *, passes: bool = True, seed: int | None = None) -> ViewResult:
        """One view with Cycles' own passes: ``rgb``, and with ``passes`` ``depth_m`` (camera z,
        metres, 0 = no surface), ``object_index`` (n + 1 for ``scene.objects[n]``, -1 the
        table, 0 nothing) and ``alpha`` (coverage). With non-square pixels (fx != fy) Blender
        5.0.1 cannot write the multilayer file: then only ``rgb`` and ``alpha`` come back.

        ``seed``: the Cycles seed; default a hash of the scene's seed, index and the pose.
        """
        T = np.asarray(T_world_from_cam, dtype=np.float64)
        if seed is None:
            seed = zlib.crc32(T.tobytes(), zlib.crc32(f"{scene.seed}/{scene.scene_index}".encode())) & 0x7FFFFFFF
        (result,) = self._render(scene, assets, [ViewRequest(T, intrinsics, int(seed), "left")], passes)
        return result

    def close(self) -> None:
        """Stop the worker process (a later render starts a new one)."""
        self._stop_worker()


def build_blender_renderer(render_cfg, camera_cfg) -> BlenderRenderer:
    """Factory (registered as "blender"): a :class:`BlenderRenderer` from a ``RenderConfig``'s
    ``render.blender`` section (samples, denoise, bounces, device, worker settings) and a
    ``CameraConfig`` (near, far clipping)."""
    opts = render_cfg.blender          # the render.blender section (lvs6d.config.renderers.BlenderOptions)
    settings = CyclesSettings(
        samples=opts.samples, adaptive_threshold=opts.adaptive_threshold, denoise=opts.denoise,
        max_bounces=opts.max_bounces, diffuse_bounces=opts.diffuse_bounces, glossy_bounces=opts.glossy_bounces,
        denoise_prefilter=opts.denoise_prefilter, denoise_quality=opts.denoise_quality,
        sampling_pattern=opts.sampling_pattern, min_samples=opts.min_samples, caustics=opts.caustics,
        persistent_data=opts.persistent_data, tile_px=opts.tile_px, device=opts.device,
        threads=opts.threads, filter_px=opts.filter_px, near_m=camera_cfg.near_m, far_m=camera_cfg.far_m)
    return BlenderRenderer(settings=settings, restart_every=opts.restart_every, timeout_s=opts.timeout_s)
