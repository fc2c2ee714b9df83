"""A 3D recording of one scene for the Rerun viewer: both views, depth as points, masks, boxes
and meshes of the ground truth, and a predictions file's objects beside them.

Entity tree (one ``frame`` timeline step per stereo pair of the scene):

- ``world/objects/gt/OBJ``: each annotated object's model mesh and 3D box in the world frame
  (the scene's table frame: z up, metres), logged once per frame (objects do not move, but a
  frame may annotate fewer of them);
- ``world/<view>`` (``left``, ``right``): the camera, placed by ``T_world_from_cam`` from
  ``scene_camera.json``, with its pinhole (K, image size);
- ``world/<view>/rgb``, ``.../depth`` (metres), ``.../masks`` (visible masks as one label image,
  label = GTID + 1), ``world/left/points``: the left depth map back-projected (camera frame);
- ``world/left/gt/OBJ`` and ``world/left/pred/K``: the same objects' boxes and meshes in the
  left camera frame, and a predictions file's (:mod:`lvs6d.dataset.predictions`; meshes read
  from the paths it names, which must lie under its folder).

The recording goes to a ``.rrd`` file (nothing to display needed), or to a viewer when asked.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lvs6d.dataset.files import complete_scenes, load_model_m
from lvs6d.dataset.predictions import PredFrame, Predictions, load_prediction_mesh, load_predictions
from lvs6d.dataset.reader import SceneRecords, load_dataset_meta, load_scene_records
from lvs6d.optional import optional_import
from lvs6d.stereo_depth import backproject

VIEWS = ("left", "right")
POINT_STRIDE = 2           # every 2nd pixel of the depth map in each direction becomes a point


@dataclass(frozen=True)
class ViewReport:
    """What a recording holds: the scene, its frames, objects per frame and predicted objects."""

    path: Path | None
    split: str
    scene_id: int
    frames: int
    gt_objects: int
    predicted_objects: int


def _rr():
    return optional_import("rerun", purpose="lvs6d view", package="rerun-sdk", extra="view",
                           pip="rerun-sdk[numpy1]")


def _box(rr, centers, half_sizes, rotations, labels):
    quats = [rr.Quaternion(xyzw=_quat_xyzw(R)) for R in rotations]
    return rr.Boxes3D(centers=centers, half_sizes=half_sizes, quaternions=quats, labels=labels)


def _quat_xyzw(R: np.ndarray) -> list[float]:
    """(x, y, z, w) of a rotation matrix (3, 3)."""
    from scipy.spatial.transform import Rotation

    return [float(v) for v in Rotation.from_matrix(np.asarray(R, float).reshape(3, 3)).as_quat()]


class SceneLogger:
    """Logs one scene of a dataset to a Rerun recording stream ``rec``."""

    def __init__(self, rec, root: Path, split: str, scene_id: int):
        self.rr = _rr()
        self.rec, self.root, self.split, self.scene_id = rec, Path(root), split, int(scene_id)
        self.records: SceneRecords = load_scene_records(root, split, scene_id)
        self._models: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def model_m(self, obj_id: int) -> tuple[np.ndarray, np.ndarray]:
        """(vertices (V, 3) metres, faces (F, 3)) of ``models/obj_OBJID.ply`` (stored in mm)."""
        if obj_id not in self._models:
            m = load_model_m(self.root, int(obj_id))
            self._models[obj_id] = (np.asarray(m.vertices_m, float), np.asarray(m.faces, np.int64))
        return self._models[obj_id]

    def log_frame(self, im_id: int, preds: PredFrame | None, base_dir: str | None) -> tuple[int, int]:
        """Log stereo pair ``im_id`` (and its predictions): (ground-truth objects, predicted ones)."""
        rr, rec = self.rr, self.rec
        rec.set_time("frame", sequence=int(im_id))
        objs = self.records.objects(im_id)
        cams = {v: self.records.camera(im_id, v) for v in VIEWS}
        for v, cam in cams.items():
            T = cam.T_world_from_cam()
            rec.log(f"world/{v}", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
            rgb = self.records.rgb(im_id, v)
            rec.log(f"world/{v}", rr.Pinhole(image_from_camera=cam.K, resolution=[rgb.shape[1], rgb.shape[0]]))
            rec.log(f"world/{v}/rgb", rr.Image(rgb))
            depth = self.records.depth_m(im_id, v).astype(np.float32)
            rec.log(f"world/{v}/depth", rr.DepthImage(np.nan_to_num(depth, nan=0.0), meter=1.0))
            labels = np.zeros(depth.shape, np.uint16)
            for gt_id in objs.gt_id:
                labels[self.records.mask_visib(im_id, int(gt_id), v) > 0] = int(gt_id) + 1
            rec.log(f"world/{v}/masks", rr.SegmentationImage(labels))
            if v == "left":
                sub = np.full_like(depth, np.nan)
                sub[::POINT_STRIDE, ::POINT_STRIDE] = depth[::POINT_STRIDE, ::POINT_STRIDE]
                pts, pix = backproject(sub.astype(np.float64), cam.K)
                rec.log("world/left/points", rr.Points3D(pts, colors=rgb[pix[:, 0], pix[:, 1]], radii=0.001))
        T_l = cams["left"].T_world_from_cam()
        R_l, t_l = T_l[:3, :3], T_l[:3, 3]
        for n in range(len(objs)):
            name = f"obj_{int(objs.gt_id[n]):03d}"          # the category (data) is in the label only
            v_m, f = self.model_m(int(objs.obj_id[n]))
            R_co, c = objs.R_cam_from_obj[n], objs.center_m[n]
            cam_v = v_m @ R_co.T + c                                  # model -> left camera
            label = [f"{objs.category[n]} (obj {int(objs.obj_id[n])})"]
            box = _box(rr, [c], [objs.size_m[n] / 2], [R_co], label)
            rec.log(f"world/left/gt/{name}/box", box)
            rec.log(f"world/left/gt/{name}/mesh", rr.Mesh3D(vertex_positions=cam_v, triangle_indices=f))
            rec.log(f"world/objects/gt/{name}/box", _box(rr, [R_l @ c + t_l], [objs.size_m[n] / 2], [R_l @ R_co], label))
            rec.log(f"world/objects/gt/{name}/mesh", rr.Mesh3D(vertex_positions=cam_v @ R_l.T + t_l, triangle_indices=f))
        n_pred = 0
        for k, o in enumerate(preds.objects if preds is not None else ()):
            c = np.asarray(o.center_m, float)
            R = np.eye(3) if o.R_cam_from_box is None else np.asarray(o.R_cam_from_box, float).reshape(3, 3)
            half = (np.full(3, o.scale_m) if o.size_m is None else np.asarray(o.size_m, float) / 2)
            label = [f"{o.category} {o.score:.2f}"]
            rec.log(f"world/left/pred/{k:03d}/box", _box(rr, [c], [half], [R], label))
            if o.mesh_path and base_dir is not None:
                mesh = load_prediction_mesh(base_dir, o.mesh_path, f"predictions: frame {preds.scene_id}/{preds.im_id} "
                                                                   f"object {k} mesh_path")
                rec.log(f"world/left/pred/{k:03d}/mesh",
                        rr.Mesh3D(vertex_positions=np.asarray(mesh.vertices, float),
                                  triangle_indices=np.asarray(mesh.faces, np.int64)))
            n_pred += 1
        return len(objs), n_pred


def scene_ids(root: str | Path, split: str) -> list[int]:
    """The complete scenes of ``split``, sorted."""
    return list(complete_scenes(Path(root), split))


def record_scene(root: str | Path, *, split: str = "train", scene_id: int | None = None,
                 predictions: str | Path | None = None, out: str | Path | None = None,
                 spawn: bool = False, frames: Sequence[int] | None = None) -> ViewReport:
    """Log scene ``scene_id`` (None: the first complete one) of ``split`` to ``out`` (a ``.rrd``
    file) or, with ``spawn``, to a native Rerun viewer; ``predictions`` adds that file's objects
    of the scene's frames. ``frames``: the stereo pairs to log (None: all)."""
    rr = _rr()
    root = Path(root)
    load_dataset_meta(root)                      # a clear error for a folder that is not a dataset
    ids = scene_ids(root, split)
    if not ids:
        raise ValueError(f"{root}/{split}: no complete scene to view")
    sid = ids[0] if scene_id is None else int(scene_id)
    if sid not in ids:
        raise ValueError(f"--scene {sid}: not a complete scene of {root}/{split} (scenes: "
                         f"{', '.join(map(str, ids[:10]))}{' ...' if len(ids) > 10 else ''})")
    preds: Predictions | None = None
    if predictions is not None:
        preds = load_predictions(predictions)
        if preds.split != split:
            raise ValueError(f"{predictions}: predictions for split {preds.split!r}, viewing {split!r} (give --split)")
    by_frame = {(f.scene_id, f.im_id): f for f in (preds.frames if preds is not None else ())}
    rec = rr.RecordingStream("lvs6d", recording_id=f"{root.name}/{split}/{sid:06d}")
    if spawn:
        rec.spawn()
    part = None
    if out is not None:
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        part = out.with_name(f".{out.name}.part")      # renamed into place when whole
        rec.save(str(part))
    try:
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        logger = SceneLogger(rec, root, split, sid)
        wanted = None if frames is None else set(frames)
        chosen = [i for i in sorted(logger.records.scene_camera["left"]) if wanted is None or i in wanted]
        n_gt = n_pred = 0
        for im_id in chosen:
            g, p = logger.log_frame(int(im_id), by_frame.get((sid, int(im_id))),
                                    preds.base_dir if preds is not None else None)
            n_gt, n_pred = n_gt + g, n_pred + p
        rec.flush()
        rec.disconnect()
    except BaseException:
        rec.disconnect()
        if part is not None:
            part.unlink(missing_ok=True)
        raise
    if part is not None and out is not None:
        part.replace(out)
    return ViewReport(path=out, split=split, scene_id=sid, frames=len(chosen), gt_objects=n_gt,
                      predicted_objects=n_pred)


def read_entities(path: str | Path) -> dict[str, set[str]]:
    """Entity path -> its component columns (``"Boxes3D:centers"``, ...), read back from a
    ``.rrd`` file (what a test or a script can check without a viewer)."""
    chunks = optional_import("rerun.chunk", purpose="reading a recording", package="rerun-sdk", extra="view",
                             pip="rerun-sdk[numpy1]")
    out: dict[str, set[str]] = {}
    for chunk in chunks.RrdReader(str(path)).stream().to_chunks():
        out.setdefault(chunk.entity_path, set()).update(
            n for n in chunk.to_record_batch().schema.names if ":" in n)
    return out
