"""``lvs6d export DIR --format unipr``: the layout UniPR's data converter reads.

UniPR (xingyoujun/unipr, ``tools/data_converter/lvs6d_converter.py``) reads, under a root::

    OUT/
      category_info.json                 {id: {"category_name", "difficulty"}}
      lvs6d_scale.npz                    "scales": {object_name: sphere radius, metres}
      lvs6d_pc_center.npz                "pc_centers": {object_name: (3,) offset, metres}
      lvs6d_SPLIT/s3d_data_left/coco_annotations.json   + the left images
      lvs6d_SPLIT/s3d_data_right/coco_annotations.json  + the right images
      voxels/voxel_OBJECTNAME.npz        (--voxels) vol_points, vol_label from shapes/

Its conventions, read from that code: image ids 0..N-1, the same in both files; the left and
right annotation lists of an image in the same order (it pairs them by position after keeping
names seen in both views); ``center`` in centimetres in that view's camera frame (it projects
the left one with the left K); the sphere radius in metres (it multiplies by 100);
``orientation`` a (w, x, y, z) quaternion of R_cam_from_obj (``pyquaternion.Quaternion``); the
category from ``object_name`` = "<category>_<digits>". So this export writes, per frame, the
objects visible in *both* views, in ``scene_gt`` order, under one annotation id.

Two things the converter does that the export writes for: it subtracts
``interocular_distance`` from the y component of the right image's ``cam_t_w2c``, so that
value is written with the interocular distance added to y (:func:`converter_cam_t_w2c_cm`);
and it fails on a frame where no object is paired between the views (it builds the empty
index array with ``np.long``, which numpy 1.24 to 1.26 lack), so such frames are left out and
counted. Field by field: ``docs/exports.md``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from lvs6d.dataset.layout import VIEWS
from lvs6d.dataset.reader import FrameObjects, iter_frames, load_dataset_meta
from lvs6d.dataset.shape_samples import load_shape_arrays, shape_path
from lvs6d.export.place import place_file
from lvs6d.export.report import ExportReport
from lvs6d.export.rle import encode_mask, rle_area, rle_bbox
from lvs6d.untrusted import path_under

# UniPR's test script groups categories by difficulty 1 (easy), 2 (medium), 3 (hard).
DIFFICULTY = {"easy": 1, "medium": 2, "hard": 3}

# The converter recovers the category as the letters/underscores before the first digit.
NAME_RE = re.compile(r"^[A-Za-z_]+$")


def object_name(category: str, obj_id: int) -> str:
    """UniPR's per-model key: "<category>_<obj_id, 6 digits>" (unique per model)."""
    return f"{category}_{int(obj_id):06d}"


def quaternion_wxyz(R: np.ndarray) -> np.ndarray:
    """(3, 3) rotation -> (4,) float64 unit quaternion (w, x, y, z), Hamilton, w >= 0."""
    from scipy.spatial.transform import Rotation
    x, y, z, w = Rotation.from_matrix(np.asarray(R, np.float64)).as_quat()  # scipy: scalar last
    q = np.array([w, x, y, z])
    return -q if q[0] < 0 else q


def converter_cam_t_w2c_cm(t_w2c_mm: np.ndarray, view: str, interocular_distance_cm: float) -> list[float]:
    """The ``cam_t_w2c`` to write for one view, centimetres, so that the converter's is BOP's.

    Parameters
    ----------
    t_w2c_mm : (3,) float
        BOP ``cam_t_w2c`` of that view, millimetres (X_cam = R_w2c X_world + t).
    view : {"left", "right"}
    interocular_distance_cm : float
        The ``interocular_distance`` written with the image (the baseline, cm).

    Returns
    -------
    list of 3 float
        Left: ``t / 10``. Right: ``t / 10 + (0, interocular_distance_cm, 0)``: the converter
        subtracts the interocular distance from the right camera's y, which leaves BOP's right
        ``cam_t_w2c`` in cm, the left one minus (baseline, 0, 0): the right camera centre at
        +baseline along the left camera's x.
    """
    t_cm = np.asarray(t_w2c_mm, np.float64).reshape(3) * 0.1              # mm -> cm
    if view == "right":
        t_cm = t_cm + np.array([0.0, float(interocular_distance_cm), 0.0])  # undone by the converter
    return _r(t_cm)


def default_unipr_out(root: str | Path) -> Path:
    """``DIR_unipr`` beside the dataset (not inside it: a folder in DIR reads as a split)."""
    root = Path(root).resolve()
    return root.parent / f"{root.name}_unipr"


def _r(values, scale: float = 1.0) -> list[float]:
    return [float(v) * scale for v in np.asarray(values).reshape(-1)]


def _annotation(objs: FrameObjects, n: int, view: str, ann_id: int, image_id: int, rle: dict,
                cat_id: int) -> dict:
    return {"id": ann_id, "image_id": image_id, "category_id": cat_id,
            "object_name": object_name(objs.category[n], objs.obj_id[n]),
            "bbox": rle_bbox(rle), "area": rle_area(rle), "segmentation": rle, "iscrowd": 0,
            "center": _r(objs.t_m2c_mm[view][n], 0.1),               # mm -> cm, this view's camera
            "dimensions": _r(objs.size_m[n], 100.0),                  # m -> cm, model AABB x, y, z
            "orientation": _r(quaternion_wxyz(objs.R_cam_from_obj[n])),
            "sphere_radius_cm": float(objs.scale_m[n]) * 100.0,
            "obj_id": int(objs.obj_id[n]), "gt_id": int(n),
            "visib_fract": float(objs.visib_fract[view][n])}


def _write_json(path: Path, content) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.part")
    tmp.write_text(json.dumps(content))
    tmp.replace(path)


def _save_dict_npz(path: Path, key: str, d: dict) -> None:
    # The converter reads np.load(path, allow_pickle=True)[key].item(): a pickled dict.
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        np.savez(f, **{key: np.array(d, dtype=object)})


def write_unipr_metadata(root: str | Path, out: Path, *, voxels: bool = False) -> tuple[list[Path], list[str]]:
    """``category_info.json``, ``lvs6d_scale.npz``, ``lvs6d_pc_center.npz`` (every model).

    Returns the files written and notes (category names the converter cannot parse, models
    without shape samples when ``voxels``).
    """
    root, meta = Path(root), load_dataset_meta(root)
    notes = [f"category {c.name!r}: UniPR's converter parses categories from object names as "
             "letters and underscores only" for c in meta.categories if not NAME_RE.match(str(c.name))]
    info = {str(int(c.id)): {"category_name": str(c.name), "difficulty": DIFFICULTY.get(c.subset),
                             "subset": c.subset} for c in meta.categories}
    names = {obj_id: object_name(o.category, obj_id) for obj_id, o in sorted(meta.objects.items())}
    scales = {names[i]: float(o.sphere_radius_mm) / 1000.0 for i, o in sorted(meta.objects.items())}
    # Our centre (the model origin) is already the point-cloud centre: the offset is zero.
    centers = {names[i]: np.zeros(3) for i in names}
    files = [out / "category_info.json", out / "lvs6d_scale.npz", out / "lvs6d_pc_center.npz"]
    _write_json(files[0], info)
    _save_dict_npz(files[1], "scales", scales)
    _save_dict_npz(files[2], "pc_centers", centers)
    if voxels:
        missing = 0
        for obj_id, name in names.items():
            src = shape_path(root, obj_id)
            if not src.is_file():
                missing += 1
                continue
            z = load_shape_arrays(src, ("query_points", "occupancy"))
            q, occ = z["query_points"], z["occupancy"]
            dst = path_under(out, Path("voxels") / f"voxel_{name}.npz", f"object {obj_id} ({name!r})")
            dst.parent.mkdir(parents=True, exist_ok=True)
            np.savez(dst, vol_points=q.astype(np.float32), vol_label=occ.astype(np.uint8))
            files.append(dst)
        if missing:
            notes.append(f"--voxels: {missing} models have no shapes/obj_OBJID.npz "
                         f"(run `lvs6d shapes {root}`)")
    return files, notes


def export_unipr(root: str | Path, out: str | Path | None = None, *, split: str = "train",
                 link: str = "auto", min_visible_px: int = 1, voxels: bool = False) -> ExportReport:
    """Write the UniPR layout of one split (module docstring); ``out`` defaults to ``DIR_unipr``.

    Parameters
    ----------
    root : path-like
        Dataset folder.
    out : path-like or None
        Export root (UniPR's ``data/lvs6d``). Other splits already there are kept.
    split : str
    link : {"auto", "hardlink", "symlink", "copy"}
        How images get into ``s3d_data_*`` (:func:`lvs6d.export.place.place_file`).
    min_visible_px : int
        An object is exported when it has at least this many visible pixels in both views; a
        frame without such an object is left out (``ExportReport.n_frames_left_out``).
    voxels : bool
        Also write ``voxels/voxel_NAME.npz`` (query points, occupancy) from ``shapes/``.
    """
    if min_visible_px < 1:
        raise ValueError(f"min_visible_px must be >= 1, got {min_visible_px}")
    root = Path(root)
    meta = load_dataset_meta(root)
    out_dir = Path(out) if out is not None else default_unipr_out(root)
    split_dir = out_dir / f"lvs6d_{split}"
    cat_ids = meta.category_ids
    baseline_cm = meta.baseline_m * 100.0
    categories = [{"id": int(c.id), "name": str(c.name), "supercategory": "object"}
                  for c in meta.categories]
    docs = {v: {"info": {"description": f"lvs6d {root.name} {split}, {v} view, UniPR layout",
                         "date_created": meta.created},
                "images": [], "annotations": [], "categories": categories} for v in VIEWS}
    placed: dict[str, int] = {}
    image_id, ann_id, left_out = -1, 0, 0
    for ref, rec in iter_frames(root, split):
        objs = rec.objects(ref.im_id)
        both = [n for n in range(len(objs))
                if min(objs.px_count_visib[v][n] for v in VIEWS) >= min_visible_px]
        if not both:
            # The converter cannot read a frame without a pair (module docstring): leave it out
            # and keep the image ids 0 .. N-1 that it loops over.
            left_out += 1
            continue
        image_id += 1
        first_ann = ann_id + 1
        for view in VIEWS:
            view_dir = split_dir / f"s3d_data_{view}"
            file_name = f"rgb/{ref.scene_id:06d}_{ref.im_id:06d}.png"
            how = place_file(rec.rgb_path(ref.im_id, view), view_dir / file_name, link)
            placed[how] = placed.get(how, 0) + 1
            cam = rec.camera(ref.im_id, view)
            docs[view]["images"].append({
                "id": image_id, "file_name": file_name, "width": meta.width_px, "height": meta.height_px,
                "date_captured": meta.created, "cam_K": _r(cam.K), "cam_R_w2c": _r(cam.R_w2c),
                "cam_t_w2c": converter_cam_t_w2c_cm(cam.t_w2c_mm, view, baseline_cm),
                "interocular_distance": baseline_cm,
                "split": ref.split, "scene_id": ref.scene_id, "im_id": ref.im_id})
            for k, n in enumerate(both):
                rle = encode_mask(rec.mask_visib(ref.im_id, n, view))
                docs[view]["annotations"].append(
                    _annotation(objs, n, view, first_ann + k, image_id, rle, cat_ids[objs.category[n]]))
        ann_id += len(both)
    files = []
    for view in VIEWS:
        path = split_dir / f"s3d_data_{view}" / "coco_annotations.json"
        _write_json(path, docs[view])
        files.append(path)
    meta_files, notes = write_unipr_metadata(root, out_dir, voxels=voxels)
    if left_out:
        notes.insert(0, f"{left_out} of {left_out + image_id + 1} stereo pairs left out: no object with "
                        f">= {min_visible_px} visible pixels in both views (UniPR's converter fails "
                        "on such a frame)")
    return ExportReport(format="unipr", out_dir=out_dir, files=tuple(files + meta_files),
                        n_images=image_id + 1, n_annotations={v: len(d["annotations"]) for v, d in docs.items()},
                        placed=placed, notes=tuple(notes), n_frames_left_out=left_out)


# What a unipr export of one split writes under OUT/lvs6d_SPLIT/s3d_data_VIEW.
UNIPR_VIEW_FILES = ("coco_annotations.json",)
UNIPR_IMAGE = re.compile(r"\d{6,}_\d{6,}\.png")


def _unipr_view_dirs(out_dir: Path, split: str) -> list[Path]:
    return [out_dir / f"lvs6d_{split}" / f"s3d_data_{v}" for v in VIEWS]


def earlier_unipr_export(out_dir: Path, split: str) -> list[Path]:
    """The files of an earlier unipr export of ``split`` in ``out_dir``: each view's annotations
    and its images (rgb/SCENE_IMID.png)."""
    found = []
    for d in _unipr_view_dirs(out_dir, split):
        found += [d / n for n in UNIPR_VIEW_FILES if (d / n).is_file()]
        if (d / "rgb").is_dir():
            found += [p for p in sorted((d / "rgb").iterdir())
                      if UNIPR_IMAGE.fullmatch(p.name) and (p.is_file() or p.is_symlink())]
    return found


def clear_unipr_export(out_dir: Path, split: str) -> None:
    """Remove :func:`earlier_unipr_export`'s files, and the folders that leaves empty."""
    for p in earlier_unipr_export(out_dir, split):
        p.unlink()
    for d in _unipr_view_dirs(out_dir, split):
        for folder in (d / "rgb", d, d.parent):
            if folder.is_dir() and not any(folder.iterdir()):
                folder.rmdir()


def run_unipr_export(root: str | Path, out: str | Path | None, *, split: str, options) -> ExportReport:
    """The registered "unipr" exporter (:mod:`lvs6d.config.exporters`): :func:`export_unipr` with
    a ``UniprOptions``. An earlier export of the split in ``out`` is refused (its images would
    stay beside the new ones) unless ``options.overwrite``, which removes it first."""
    if options.copy and options.symlink:
        raise ValueError("--copy and --symlink: give one of them (how the images are placed)")
    out_dir = Path(out) if out is not None else default_unipr_out(root)
    found = earlier_unipr_export(out_dir, split)
    if found and not options.overwrite:
        n_img = sum(p.suffix == ".png" for p in found)
        raise ValueError(f"{out_dir / f'lvs6d_{split}'}: holds an earlier export of split {split!r} "
                         f"({n_img} images), which would stay beside the new one; pass --overwrite to "
                         "replace it, or give another --out")
    if found:
        clear_unipr_export(out_dir, split)
    link = "copy" if options.copy else "symlink" if options.symlink else "auto"
    return export_unipr(root, out, split=split, link=link, min_visible_px=options.min_visible_px,
                        voxels=options.voxels)
