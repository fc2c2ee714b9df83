"""The dataset writer: takes arrays and annotations, writes the folder of ``docs/format.md``.

It never imports a renderer. A scene is written into a temporary folder beside its final
place (``SPLIT/.SCENE.tmp-TAG``), ``_DONE`` last, then renamed into place: a scene folder
under its final name is always whole. Dataset-level files are written once, atomically, and a
later run over the same folder must carry the same configuration, seed and renderer.
"""

from __future__ import annotations

import datetime as _dt
import errno
import os
import shutil
import socket
import uuid
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from lvs6d import __version__
from lvs6d.atomic import WriteError, atomic_write_bytes
from lvs6d.catalogue.base import Catalogue, ObjectAsset
from lvs6d.config import build_config
from lvs6d.dataset import files as F
from lvs6d.dataset import layout as L
from lvs6d.dataset.annotations import (
    camera_record,
    gt_info_records,
    gt_records,
    lvs6d_records,
    model_info_record,
    scene_info_record,
)
from lvs6d.dataset.bop_io import save_depth, save_png
from lvs6d.dataset.disparity_io import save_disparity, save_occlusion
from lvs6d.dataset.png import encode_mask_png, encode_png
from lvs6d.dataset.records import (
    CameraEntry,
    CameraInfo,
    Category,
    DatasetInfo,
    GtEntry,
    GtInfoEntry,
    Lvs6dEntry,
    ModelInfo,
    ObjectInfo,
    SceneInfo,
    StereoInfo,
)
from lvs6d.dataset.runlock import holds
from lvs6d.numeric import POSITION_DECIMALS_MM, rounded, rounded_scalar, vertex_normals


class DatasetMismatchError(RuntimeError):
    """The output folder holds a dataset of another run (config, seed or renderer)."""


def dataset_info_record(cfg, seed: int, renderer: str) -> dict:
    c = cfg.camera
    return {"format": L.FORMAT, "format_version": L.FORMAT_VERSION, "lvs6d_version": __version__,
            "config": cfg.to_dict(), "config_sha256": cfg.sha256(), "seed": int(seed),
            "renderer": renderer, "width": c.width_px, "height": c.height_px,
            "baseline_m": c.baseline_m, "depth_scale": cfg.output.depth_scale,
            "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            **({"disparity_scale": cfg.output.disparity_scale} if cfg.output.stereo_gt else {})}


def _dotted_values(d: dict, prefix: str = "") -> dict:
    """A nested config dict as dotted key -> value (``render.blender.samples``)."""
    out: dict = {}
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            out.update(_dotted_values(v, key))
        else:
            out[key] = v
    return out


def check_compatible(root: Path, cfg, seed: int, renderer: str) -> dict | None:
    """The existing ``dataset_info.json`` of ``root`` (None if new); raise if from another run."""
    if not F.dataset_file(root, "dataset_info").exists():
        return None
    info = F.load_dataset_info(root).to_json()
    problems = []
    if info.get("format") != L.FORMAT or info.get("format_version") != L.FORMAT_VERSION:
        problems.append(f"format {info.get('format')} v{info.get('format_version')}")
    # The splits of one dataset (train, test) are runs of one config: output.split aside.
    old = info.get("config", {})
    # A key the folder's (older) lvs6d did not have yet reads as its default: that version
    # behaved as the default does.
    default = _dotted_values(build_config(None).to_dict())
    old_values = _dotted_values(old)
    new_values = _dotted_values(cfg.to_dict())
    diff = [k for k, v in new_values.items() if k != "output.split" and old_values.get(k, default.get(k)) != v]
    # A key this version does not have (one that moved, e.g. render.samples -> render.blender.samples):
    # its value cannot be told to match, so the folder is another run's.
    diff += [k for k in old_values if k not in new_values]
    if diff or set(old) != set(cfg.to_dict()):
        problems.append("a different config" + (f" ({', '.join(diff)} differ)" if diff else ""))
    if info.get("seed") != int(seed):
        problems.append(f"seed {info.get('seed')} (this run: {seed})")
    if info.get("renderer") != renderer:
        problems.append(f"renderer {info.get('renderer')} (this run: {renderer})")
    if problems:
        raise DatasetMismatchError(
            f"{root}: holds a dataset of another run: {'; '.join(problems)}. "
            "Use a new --out folder, or the same config, seed and renderer to resume it.")
    return info


def check_same_objects(root: Path, catalogue: Catalogue) -> None:
    """Raise :class:`DatasetMismatchError` when ``root``'s ``objects.json`` gives an obj_id to
    another object than ``catalogue`` does: scenes already written name objects by obj_id, so a
    run over the same config whose catalogue changed since (another lvs6d version's category
    table, assets added to or removed from a scanned folder) must not resume into that folder."""
    if not F.dataset_file(root, "objects").is_file():
        return
    old = {str(k): (str(o.source), str(o.category), str(o.instance)) for k, o in F.load_objects(root).items()}
    new = {str(catalogue.obj_id(k)): (k.source, k.category, k.instance) for k in catalogue.keys()}
    changed = sorted((k for k in old.keys() | new.keys() if old.get(k) != new.get(k)), key=int)
    if changed:
        k = changed[0]
        was = "/".join(old[k]) if k in old else "nothing"
        now = "/".join(new[k]) if k in new else "nothing"
        raise DatasetMismatchError(
            f"{root}: its objects differ from this run's catalogue ({len(changed)} obj_ids; obj {k} is {was} "
            f"there, {now} now): the scenes there name objects by obj_id. Render into a new --out folder "
            "(the catalogue changed: another category table, lvs6d version or asset folder).")


def write_dataset_files(root: Path, cfg, seed: int, renderer: str, catalogue: Catalogue,
                        splits: Mapping[int, str] | None = None) -> None:
    """Write the dataset-level files (idempotent: existing models are kept).

    splits : obj_id -> "train" (seen) | "test" (unseen), for ``objects.json``.
    """
    root = Path(root)
    if check_compatible(root, cfg, seed, renderer) is None:
        F.save_dataset_info(root, DatasetInfo.from_json(dataset_info_record(cfg, seed, renderer), "dataset_info"))
    check_same_objects(root, catalogue)
    c, ds = cfg.camera, cfg.output.depth_scale
    F.save_camera(root, CameraInfo(fx=c.fx_px, fy=c.fy_px, cx=c.cx_px, cy=c.cy_px, width_px=c.width_px,
                                   height_px=c.height_px, depth_scale=ds))
    b_mm = c.baseline_m * 1000.0
    F.save_camera_stereo(root, StereoInfo(baseline_mm=b_mm, R_right_from_left=(1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0),
                                          t_right_from_left_mm=(-b_mm, 0.0, 0.0), rectified=True))
    cats = catalogue.categories()
    subsets = {}  # keep what ``lvs6d split`` wrote when a run resumes or adds a split
    if F.dataset_file(root, "categories").is_file():
        subsets = {c.name: c.subset for c in F.load_categories(root)}
    F.save_categories(root, [Category(id=i + 1, name=n, subset=subsets.get(n)) for i, n in enumerate(cats)])
    objects, models_info = {}, {}
    for key in catalogue.keys():
        obj_id = catalogue.obj_id(key)
        asset = catalogue.load(key)
        write_model(root, obj_id, asset)
        objects[obj_id] = ObjectInfo(
            category=key.category, instance=key.instance, source=key.source,
            source_path=asset.source_path, split=(splits or {}).get(obj_id, "train"),
            sphere_radius_mm=rounded_scalar(asset.sphere_radius_m * 1000.0, POSITION_DECIMALS_MM),
            size_mm=tuple(rounded(asset.size_m * 1000.0, POSITION_DECIMALS_MM)), watertight=bool(asset.watertight))
        models_info[obj_id] = ModelInfo.from_json(model_info_record(asset), f"obj {obj_id}")
    F.save_objects(root, objects)
    F.save_models_info(root, models_info)


def write_model(root: Path, obj_id: int, asset: ObjectAsset) -> Path:
    """``models/obj_OBJID.ply`` in mm with the origin at the AABB centre (skipped if present)."""
    path = F.model_path(root, obj_id)
    if path.is_file() and path.stat().st_size > 0:
        return path
    m = asset.mesh
    # Scans: the texture sampled at each vertex's UV (the PLY carries colours, not images).
    # Normals computed kernel-free (lvs6d.numeric.vertex_normals): the PLY's bytes are the same on every CPU.
    return F.save_model_m(root, obj_id, np.asarray(m.vertices), m.faces, F.mesh_vertex_colors(m),
                          vertex_normals(m.vertices, m.faces))


# The typed save of each per-scene JSON file the writer collects (by its name in SceneWriter._json).
_SCENE_JSON_SAVERS: dict[str, tuple[Callable[..., Path], Any, bool]] = {
    "scene_camera": (F.save_scene_camera, CameraEntry, False),
    "scene_gt": (F.save_scene_gt, GtEntry, True),
    "scene_gt_info": (F.save_scene_gt_info, GtInfoEntry, True),
}


def _save_scene_json(scene_dir: Path, name: str, content: dict) -> Path:
    """Write one collected per-scene JSON file (``{im_id: record dict(s)}``) through its typed save."""
    if name == "scene_gt_lvs6d":
        return F.save_scene_gt_lvs6d(scene_dir, {int(k): tuple(Lvs6dEntry.from_json(e, name) for e in v)
                                                 for k, v in content.items()})
    kind, view = (name[:-len("_right")], "right") if name.endswith("_right") else (name, "left")
    save, cls, many = _SCENE_JSON_SAVERS[kind]
    entries = {int(k): (tuple(cls.from_json(e, name) for e in v) if many else cls.from_json(v, name))
               for k, v in content.items()}
    return save(scene_dir, entries, view)


def _mask_png(mask: np.ndarray, compression: int) -> bytes:
    """PNG bytes of an (H, W) mask stored as 0 / 255 uint8."""
    return encode_mask_png(mask, compression) if mask.dtype == bool else \
        encode_png(mask.astype(np.uint8) * 255, compression)


def _save_masks(path_amodal: Path, path_visib: Path, amodal: np.ndarray, visible: np.ndarray,
                compression: int) -> None:
    """Write an object's amodal and visible masks (encoded in the writer's threads); an object
    nothing occludes has both equal, and the bytes are encoded once."""
    data = _mask_png(amodal, compression)
    atomic_write_bytes(path_amodal, data)
    atomic_write_bytes(path_visib, data if np.array_equal(amodal, visible) else _mask_png(visible, compression))


class SceneWriter:
    """Writes one scene folder atomically.

    Use as a context manager: files go to a temporary folder; :meth:`finish` writes the JSON
    files and ``_DONE``, then renames the folder into place. Leaving the block without
    :meth:`finish` (an error, an interrupt) removes the temporary folder.
    """

    def __init__(self, root: Path, split: str, scene_id: int, *, depth_scale: float,
                 png_compression: int = 1, io_threads: int = 2, disparity_scale: float = 64.0):
        self.root, self.split, self.scene_id = Path(root), split, scene_id
        self.depth_scale, self.compression = depth_scale, png_compression
        self.disparity_scale = float(disparity_scale)
        self._effects: dict[int, dict] = {}    # im_id -> camera-effects record (effects.enabled)
        self.final = L.scene_dir(self.root, split, scene_id)
        # One folder per attempt: a retried or duplicated task (Ray) never writes into another's.
        tag = f"{socket.gethostname()}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        self.tmp = L.temp_scene_dir(self.root, split, scene_id, tag)
        self._pool = ThreadPoolExecutor(max_workers=io_threads)  # PNG encoding releases the GIL
        self._pending: list[Future] = []
        self._files: list[Path] = []   # every file written into self.tmp, checked before _DONE
        self._json: dict[str, dict] = {}
        self.lost_race = False   # True when another attempt finished this scene first

    def __enter__(self) -> "SceneWriter":
        # Other attempts' temporary folders are left alone: one may still be writing (a task
        # Ray retried while the first was alive). The run's parent clears stale ones
        # (clear_stale_temp_dirs) before handing scenes out and after the last one is in.
        if self.final.exists() and not L.is_done(self.root, self.split, self.scene_id):
            shutil.rmtree(self.final)  # present but not done: not written by us (renames are whole)
        try:
            self.tmp.mkdir(parents=True)
        except OSError as e:
            raise WriteError(e.errno, f"{self.tmp}: cannot create scene folder ({e.strerror})") from None
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
        if self.tmp.exists():
            shutil.rmtree(self.tmp, ignore_errors=True)

    def _submit(self, fn, path: Path, *args, also_writes: tuple[Path, ...] = ()) -> None:
        self._files += [path, *also_writes]
        self._pending.append(self._pool.submit(fn, path, *also_writes, *args))

    def write_frame(self, scene, im_id: int, rgb_left: np.ndarray, rgb_right: np.ndarray, frame_gt,
                    assets: Mapping[int, ObjectAsset], *, stereo: Mapping[str, np.ndarray] | None = None,
                    effects: dict | None = None) -> None:
        """Queue the images of frame ``im_id`` and record its annotations.

        rgb_left, rgb_right : (H, W, 3) uint8 sRGB. frame_gt : FrameGroundTruth (left, right).
        stereo : :func:`lvs6d.render.stereo_gt.stereo_ground_truth`'s maps (output.stereo_gt),
            written as ``disparity{sfx}/`` and ``occlusion{sfx}/``. effects : the pair's camera
            effects record (effects.enabled), collected into ``scene_camera_effects.json``.
        """
        if stereo is not None:
            for view in L.VIEWS:
                self._submit(save_disparity, F.disparity_path(self.tmp, im_id, view),
                             stereo[f"disparity_{view}"], self.disparity_scale, self.compression)
                self._submit(save_occlusion, F.occlusion_path(self.tmp, im_id, view),
                             stereo[f"occluded_{view}"], self.compression)
        if effects is not None:
            self._effects[int(im_id)] = effects
        for view, rgb, gt in (("left", rgb_left, frame_gt.left), ("right", rgb_right, frame_gt.right)):
            sfx = L.suffix(view)
            self._submit(save_png, self.tmp / L.RGB_TPL.format(sfx=sfx, im_id=im_id), rgb, self.compression)
            self._submit(save_depth, self.tmp / L.DEPTH_TPL.format(sfx=sfx, im_id=im_id), gt.depth_m,
                         self.depth_scale, self.compression)
            for gt_id in range(len(scene.objects)):
                self._submit(_save_masks, self.tmp / L.MASK_TPL.format(sfx=sfx, im_id=im_id, gt_id=gt_id),
                             gt.amodal_masks[gt_id], gt.visible_masks[gt_id], self.compression,
                             also_writes=(self.tmp / L.MASK_VISIB_TPL.format(sfx=sfx, im_id=im_id, gt_id=gt_id),))
            k = str(im_id)
            self._json.setdefault(f"scene_camera{sfx}", {})[k] = camera_record(scene, im_id, view, self.depth_scale)
            self._json.setdefault(f"scene_gt{sfx}", {})[k] = gt_records(scene, im_id, view)
            self._json.setdefault(f"scene_gt_info{sfx}", {})[k] = gt_info_records(gt)
        self._json.setdefault("scene_gt_lvs6d", {})[str(im_id)] = lvs6d_records(
            scene, im_id, assets, [g.visib_fract for g in frame_gt.left.gt_info],
            [g.visib_fract for g in frame_gt.right.gt_info])
        self._drain(block=False)

    def _drain(self, block: bool) -> None:
        keep = []
        for f in self._pending:
            if block or f.done():
                f.result()  # re-raises a WriteError
            else:
                keep.append(f)
        self._pending = keep

    def finish(self, scene, timings: Mapping[str, float]) -> Path:
        """Write the JSON files and ``_DONE``, rename into place; returns the scene folder."""
        self._drain(block=True)
        for name, content in self._json.items():
            self._files.append(_save_scene_json(self.tmp, name, content))
        if self._effects:
            self._files.append(F.save_camera_effects(self.tmp, self._effects))
        info = scene_info_record(scene, timings, self.split)
        self._files.append(F.save_scene_info(self.tmp, SceneInfo.from_json(info, "scene_info")))
        # A folder removed under us (by a process that took it for a dead attempt's) is partly
        # recreated by the writes that followed: never mark such a folder done.
        missing = [p for p in self._files if not p.is_file()]
        if missing:
            raise WriteError(errno.ENOENT, f"{self.tmp}: {len(missing)} of {len(self._files)} files vanished "
                                           "while the scene was written (its temporary folder was removed "
                                           "by another process); scene not finished")
        done = self.tmp / L.DONE_FILE
        try:
            done.write_text("")
        except OSError as e:
            raise WriteError(e.errno, f"{done}: cannot finish scene ({e.strerror})") from None
        try:
            os.replace(self.tmp, self.final)
        except OSError as e:
            if L.is_done(self.root, self.split, self.scene_id):
                # Another attempt at this scene renamed first: the rename decides, one writer wins
                # and the bytes are the same; ours is dropped.
                shutil.rmtree(self.tmp, ignore_errors=True)
                self.lost_race = True
                return self.final
            raise WriteError(e.errno, f"{self.final}: cannot finish scene ({e.strerror})") from None
        return self.final


def _attempt_is_dead(name: str, host: str) -> bool:
    """Whether the attempt that named a temporary folder ``.NNNNNN.tmp-HOST-PID-TOKEN`` is over.

    On this host: its process is gone, or is this one (whose own attempts are all closed when
    :func:`clear_stale_temp_dirs` runs). On another host liveness cannot be seen; such an
    attempt is taken as dead (see :func:`clear_stale_temp_dirs` for why that is safe). A tag
    that does not parse (an older lvs6d's) is dead too.
    """
    parts = name.partition(".tmp-")[2].rsplit("-", 2)
    if len(parts) != 3 or not parts[1].isdigit() or parts[0] != host:
        return True
    pid = int(parts[1])
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False  # alive, another user's
    return False


def clear_stale_temp_dirs(root: Path, split: str, scene_ids) -> int:
    """Remove the temporary folders (``SPLIT/.NNNNNN.tmp-*``) that dead attempts at ``scene_ids``
    left; their count.

    Only a process holding the run lock on every one of ``scene_ids``
    (:mod:`lvs6d.dataset.runlock`) may call this (it raises otherwise), while none of its own
    attempts is open: before handing scenes out (leftovers of an interrupted run) and after the
    last one is in (attempts that died mid-scene and were retried elsewhere). The lock rules out
    a live writer from any other run, so what can still be writing is an attempt of this run
    Ray retried while the first still ran, or a pool worker orphaned by a killed earlier run:

    - this host: a folder is removed when its process is gone (it is kept while the pid lives;
      the attempt removes its own folder when it ends);
    - another host: removed. Liveness cannot be checked there, and removing a live attempt's
      folder cannot corrupt the dataset: at the end of a run its scene is already done, so its
      rename fails and it drops its copy, and in every case :meth:`SceneWriter.finish` refuses
      to mark a folder done whose files vanished.

    One listing of the split folder, whatever the number of scenes.
    """
    scene_ids = list(scene_ids)
    if not holds(root, split, scene_ids):
        raise RuntimeError(f"{Path(root) / split}: clear_stale_temp_dirs needs the run lock on those scenes")
    d = Path(root) / split
    if not d.is_dir():
        return 0
    wanted = {int(i) for i in scene_ids}   # bounded: the caller passes the ids found on disk
    host = socket.gethostname()
    n = 0
    with os.scandir(d) as it:
        for e in it:
            m = L.TEMP_SCENE_RE.match(e.name)   # any id width: scene 10^6 and beyond have 7+ digits
            if m and int(m.group(1)) in wanted and _attempt_is_dead(e.name, host):
                shutil.rmtree(e.path, ignore_errors=True)
                n += 1
    return n
