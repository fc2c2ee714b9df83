"""``lvs6d export DIR --format bop-params``: the entry bop_toolkit needs to know this dataset.

bop_toolkit (thodan/bop_toolkit) reads the files of an lvs6d folder as they are (the left view
is a plain BOP dataset, the right view the same files with the sensor suffix ``_right``), but
it knows datasets by name, in ``bop_toolkit_lib/dataset_params.py``:

- ``get_model_params(datasets_path, name)`` looks the name up in two dicts, ``obj_ids`` and
  ``symmetric_obj_ids`` (the objects its ``ad`` error scores with ADI instead of ADD), and
  builds ``DATASETS_PATH/NAME/models/obj_OBJID.ply`` and ``models_info.json`` from the name;
- ``get_split_params(datasets_path, name, split)`` has one branch per name that sets
  ``scene_ids``, ``im_size`` (width, height), ``depth_range`` (camera-object distances, mm),
  ``azimuth_range`` and ``elev_range`` (radians), then builds the path templates of
  ``DATASETS_PATH/NAME/SPLIT/SCENE/``; an unknown name raises ``ValueError``;
- ``get_camera_params`` reads ``camera.json``, which needs no entry.

:func:`bop_params` computes those values from the dataset's own files and
:func:`format_bop_params` writes them as the source lines to paste into that file. The
branch also adds the path templates of the right view under the key names that
``scene_tpaths_keys("rgb", "right")`` asks for (``rgb_right_tpath``,
``scene_gt_rgb_right_tpath``, ...), so a script run with ``eval_modality="rgb"`` and
``eval_sensor="right"`` reads the right view. Field by field: ``docs/exports.md``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lvs6d.atomic import atomic_write_bytes
from lvs6d.dataset import layout
from lvs6d.dataset.files import complete_scenes, load_models_info, load_scene_gt
from lvs6d.dataset.reader import load_dataset_meta
from lvs6d.eval.symmetry import build_symmetry_table
from lvs6d.export.report import ExportReport
from lvs6d.untrusted import check_name

# Ranges are widened outwards to these steps so that every value lies inside them:
DEPTH_STEP_MM = 0.01     # mm, as bop_toolkit writes its depth ranges
ANGLE_STEP_RAD = 1e-4    # rad

# bop_toolkit's key of each right-view template (sensor "right", modality "rgb") -> our file.
RIGHT_VIEW_TPATHS = {
    "rgb_right_tpath": layout.RGB_TPL,
    "depth_right_tpath": layout.DEPTH_TPL,
    "scene_camera_rgb_right_tpath": layout.SCENE_JSON["scene_camera"],
    "scene_gt_rgb_right_tpath": layout.SCENE_JSON["scene_gt"],
    "scene_gt_info_rgb_right_tpath": layout.SCENE_JSON["scene_gt_info"],
    # Not in the dataset: where bop_toolkit's calc_gt_coco.py writes the right view's COCO file.
    "scene_gt_coco_rgb_right_tpath": "scene_gt_coco{sfx}.json",
    "mask_rgb_right_tpath": layout.MASK_TPL,
    "mask_visib_rgb_right_tpath": layout.MASK_VISIB_TPL,
}


@dataclass(frozen=True)
class BopSplitParams:
    """What ``get_split_params`` sets for one split.

    Attributes
    ----------
    split : str
        Split folder name.
    scene_ids : tuple of int
        Complete scenes (with ``_DONE``), sorted.
    depth_range_mm : (2,) tuple of float or None
        Min and max camera-object distance ``|cam_t_m2c|`` over every ground-truth pose of both
        views, mm; None when the split has no pose.
    azimuth_range_rad, elev_range_rad : (2,) tuple of float or None
        Min and max azimuth in [0, 2 pi) and elevation in [-pi/2, pi/2] of the camera centre
        in the model frame, radians (bop_toolkit's ``calc_gt_distribution.py`` definition).
    """

    split: str
    scene_ids: tuple
    depth_range_mm: tuple | None
    azimuth_range_rad: tuple | None
    elev_range_rad: tuple | None


@dataclass(frozen=True)
class BopParams:
    """The dataset-params entry of one dataset folder.

    Attributes
    ----------
    name : str
        The dataset's name in bop_toolkit: the folder must be ``DATASETS_PATH/NAME``.
    root : Path
        The dataset folder the values were read from.
    im_size_wh : (2,) tuple of int
        (width, height), pixels, both views (``camera.json``).
    obj_ids : tuple of int
        Every model of ``models/models_info.json``, sorted.
    symmetric_obj_ids : tuple of int
        Models whose category is symmetric in lvs6d's symmetry table (``lvs6d.eval.symmetry``).
    splits : tuple of BopSplitParams
        Every split folder with a complete scene, sorted by name.
    """

    name: str
    root: Path
    im_size_wh: tuple
    obj_ids: tuple
    symmetric_obj_ids: tuple
    splits: tuple


def camera_direction_angles(R_m2c: np.ndarray, t_m2c_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Azimuth and elevation of the camera centre seen from the object, radians.

    Parameters
    ----------
    R_m2c : (N, 3, 3) float
        ``cam_R_m2c``.
    t_m2c_mm : (N, 3) float
        ``cam_t_m2c``, mm.

    Returns
    -------
    azimuth : (N,) float64
        atan2(y, x) of the camera centre in the model frame, in [0, 2 pi).
    elevation : (N,) float64
        Its angle above the model's xy plane, in [-pi/2, pi/2].
    """
    R = np.asarray(R_m2c, np.float64).reshape(-1, 3, 3)
    t = np.asarray(t_m2c_mm, np.float64).reshape(-1, 3)
    c = -np.einsum("nji,nj->ni", R, t)                        # (N, 3) camera centre, model frame: -R^T t
    azimuth = np.mod(np.arctan2(c[:, 1], c[:, 0]), 2.0 * math.pi)
    elevation = np.arctan2(c[:, 2], np.hypot(c[:, 0], c[:, 1]))
    return azimuth, elevation


def _widened(values: np.ndarray, step: float) -> tuple | None:
    if len(values) == 0:
        return None
    lo, hi = float(np.min(values)), float(np.max(values))
    return (math.floor(lo / step) * step, math.ceil(hi / step) * step)


def list_splits(root: Path) -> list[str]:
    """Folders of ``root`` with at least one complete scene (the dataset's splits), sorted."""
    names = []
    for d in sorted(Path(root).iterdir()):
        if d.is_dir() and not d.name.startswith(".") and complete_scenes(root, d.name):
            names.append(check_name(d.name, f"{root}: split folder"))
    return names


def split_params(root: str | Path, split: str) -> BopSplitParams:
    """Scene ids and the distance / azimuth / elevation ranges of one split (both views)."""
    root = Path(root)
    scene_ids = complete_scenes(root, split)
    R, t = [], []
    for scene_id in scene_ids:
        sdir = layout.scene_dir(root, split, scene_id)
        for view in layout.VIEWS:
            for entries in load_scene_gt(sdir, view).values():
                R += [e.cam_R_m2c for e in entries]
                t += [e.cam_t_m2c_mm for e in entries]
    t_mm = np.asarray(t, np.float64).reshape(-1, 3)
    azimuth, elevation = camera_direction_angles(np.asarray(R, np.float64).reshape(-1, 3, 3), t_mm)
    return BopSplitParams(split=split, scene_ids=tuple(scene_ids),
                          depth_range_mm=_widened(np.linalg.norm(t_mm, axis=1), DEPTH_STEP_MM),
                          azimuth_range_rad=_widened(azimuth, ANGLE_STEP_RAD),
                          elev_range_rad=_widened(elevation, ANGLE_STEP_RAD))


def bop_params(root: str | Path, name: str = "lvs6d") -> BopParams:
    """Read the entry's values from a dataset folder (module docstring)."""

    root = Path(root)
    check_name(name, "bop-params: dataset name")
    meta = load_dataset_meta(root)
    models_info = load_models_info(root)
    obj_ids = tuple(sorted(models_info))
    symmetry = build_symmetry_table()
    symmetric = tuple(i for i in obj_ids
                      if i in meta.objects and symmetry.kind(meta.objects[i].category) != "none")
    splits = tuple(split_params(root, s) for s in list_splits(root))
    return BopParams(name=name, root=root.resolve(), im_size_wh=(meta.width_px, meta.height_px),
                     obj_ids=obj_ids, symmetric_obj_ids=symmetric, splits=splits)


# -- source text ----------------------------------------------------------------------------

def _q(s: str) -> str:
    return json.dumps(s)  # a double-quoted Python string literal (names are checked safe)


def _ints(ids) -> str:
    return "[" + ", ".join(str(int(i)) for i in ids) + "]"


def _pair(r: tuple | None, digits: int) -> str:
    return "None" if r is None else f"({r[0]:.{digits}f}, {r[1]:.{digits}f})"


def _per_split(params: BopParams, text_of) -> str:
    return "{" + ", ".join(f"{_q(s.split)}: {text_of(s)}" for s in params.splits) + "}[split]"


def _join_source(tpl: str) -> str:
    parts = tpl.replace("{sfx}", layout.suffix("right")).split("/")
    return "join(right_scene_tpath, " + ", ".join(_q(p) for p in parts) + ")"


def obj_ids_entry(params: BopParams) -> str:
    """The line for the ``obj_ids`` dict of ``get_model_params``."""
    return f"        {_q(params.name)}: {_ints(params.obj_ids)},"


def symmetric_obj_ids_entry(params: BopParams) -> str:
    """The line for the ``symmetric_obj_ids`` dict of ``get_model_params``."""
    return f"        {_q(params.name)}: {_ints(params.symmetric_obj_ids)},"


def split_params_branch(params: BopParams) -> str:
    """The ``elif dataset_name == NAME:`` branch of ``get_split_params``, indented as there."""
    w, h = params.im_size_wh
    lines = [
        f"    elif dataset_name == {_q(params.name)}:",
        "        # lvs6d stereo pairs: the left view is the classic BOP layout; the right view is",
        '        # sensor "right", modality "rgb" (files with the suffix _right). To evaluate it:',
        '        # p["eval_modality"], p["eval_sensor"] = "rgb", "right"',
        f"        p[\"scene_ids\"] = {_per_split(params, lambda s: _ints(s.scene_ids))}",
        f"        p[\"im_size\"] = ({int(w)}, {int(h)})",
        "        # Range of camera-object distances (mm) and of the camera's azimuth and elevation",
        "        # seen from the objects (rad), over the ground truth of both views.",
        f"        p[\"depth_range\"] = {_per_split(params, lambda s: _pair(s.depth_range_mm, 2))}",
        f"        p[\"azimuth_range\"] = {_per_split(params, lambda s: _pair(s.azimuth_range_rad, 4))}",
        f"        p[\"elev_range\"] = {_per_split(params, lambda s: _pair(s.elev_range_rad, 4))}",
        '        right_scene_tpath = join(datasets_path, dataset_name, split, "{scene_id:06d}")',
    ]
    lines += [f"        p[{_q(key)}] = {_join_source(tpl)}" for key, tpl in RIGHT_VIEW_TPATHS.items()]
    return "\n".join(lines)


def format_bop_params(params: BopParams) -> str:
    """The whole text :command:`lvs6d export DIR --format bop-params` prints."""
    name = params.name
    return "\n".join([
        f"# bop_toolkit entry for the lvs6d dataset {params.root}",
        f"# (`lvs6d export DIR --format bop-params --name {name}`; docs/exports.md).",
        f"# bop_toolkit finds it at DATASETS_PATH/{name}: move, rename or symlink the folder there.",
        "# Paste into bop_toolkit_lib/dataset_params.py:",
        "#",
        "# 1. get_model_params(): as the first entry of the obj_ids dict",
        obj_ids_entry(params),
        "#    and as the first entry of the symmetric_obj_ids dict",
        symmetric_obj_ids_entry(params),
        "#",
        "# 2. get_split_params(): before the final `else: raise ValueError(...)`",
        split_params_branch(params),
        "",
    ])


def bop_params_text(root: str | Path, name: str = "lvs6d") -> str:
    """:func:`format_bop_params` of :func:`bop_params` of ``root``."""
    return format_bop_params(bop_params(root, name))


def run_bop_params_export(root: str | Path, out: str | Path | None, *, split: str, options) -> ExportReport:
    """The registered "bop-params" exporter (:mod:`lvs6d.config.exporters`): the entry of every
    split (``split`` is not used), returned as text when ``out`` is None, else written to ``out``
    atomically."""
    text = bop_params_text(root, options.name)
    if out is None:
        return ExportReport(format="bop-params", out_dir=Path(root), files=(), n_images=0, n_annotations={},
                            text=text)
    out = Path(out)
    atomic_write_bytes(out, text.encode())
    return ExportReport(format="bop-params", out_dir=out.parent, files=(out,), n_images=0, n_annotations={},
                        summary=f"OK: bop_toolkit dataset-params entry {options.name!r} -> {out}")
