"""The predictions file (``lvs6d-predictions``, version 1): its records, reader and writer.

The one definition of the file (docs/evaluation.md): the baselines, the model and ``lvs6d
predict`` write it with :func:`save_predictions`, ``lvs6d eval`` and ``lvs6d sim`` read it with
:func:`load_predictions`, all through the records below (:class:`PredObject` one object,
:class:`PredFrame` one image, :class:`Predictions` the file).

One JSON file per method and split::

    {"format": "lvs6d-predictions", "version": 1, "method": str, "dataset": str,
     "split": str, "frames": [{"scene_id": int, "im_id": int, "objects": [OBJ, ...]}, ...]}

Every geometric field is in the LEFT camera frame (OpenCV: x right, y down, z forward) and in
metres. ``mesh_path`` is relative to the folder of the predictions file.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import NoReturn, cast

import numpy as np

from lvs6d.dataset.bop_io import load_json
from lvs6d.untrusted import path_under

FORMAT = "lvs6d-predictions"
VERSION = 1
ROTATION_TOL = 1e-4   # max |R R^T - I| of an accepted R_cam_from_obj (JSON floats round-trip far better)


@dataclass(frozen=True)
class PredObject:
    """One predicted object.

    Attributes
    ----------
    score : float
        Confidence in [0, 1].
    category : str
        Category name as in ``categories.json``.
    center_m : (3,) tuple of float
        Object centre (model origin), metres, left camera frame.
    scale_m : float
        Bounding-sphere radius, metres.
    size_m : (3,) tuple of float or None
        Box extents along the object axes, metres (None: not predicted).
    R_cam_from_obj : (9,) tuple of float or None
        Rotation, row-major (None: the method predicts no rotation).
    mesh_path : str or None
        Mesh in the left camera frame, metres, relative to the predictions file.
    R_cam_from_box : (9,) tuple of float or None
        Axes of the box the method puts around its reconstruction, row-major, when it predicts
        no rotation (None: camera axes). Not a pose: only the 3D IoU uses it.
    points_m : (N, 3) tuple of tuples or None
        Reconstructed points, metres, left camera frame (alternative to ``mesh_path``).
    latent : tuple of float or None
        Shape latent code (not scored; kept for the method's own use).
    """

    score: float
    category: str
    center_m: tuple[float, float, float]
    scale_m: float
    size_m: tuple[float, float, float] | None = None
    R_cam_from_obj: tuple[float, ...] | None = None
    mesh_path: str | None = None
    points_m: tuple[tuple[float, float, float], ...] | None = None
    latent: tuple[float, ...] | None = None
    R_cam_from_box: tuple[float, ...] | None = None


def load_prediction_mesh(base_dir: str | Path, mesh_path: str, where: str):
    """The mesh a prediction's ``mesh_path`` names (relative to ``base_dir``, the predictions
    file's folder; a path leading outside it is refused naming ``where``) as a trimesh.Trimesh,
    metres, left camera frame; ValueError naming the file when it cannot be read."""
    import trimesh

    path = path_under(base_dir, mesh_path, where)
    try:
        return trimesh.load(path, force="mesh", process=False)
    except Exception as e:  # trimesh raises many kinds
        raise ValueError(f"{path}: cannot read predicted mesh ({e})") from None


def floats(values) -> tuple[float, ...] | None:
    """``values`` (a sequence or array of any shape, e.g. a (3, 3) rotation) as the flat,
    row-major tuple of floats a :class:`PredObject` field holds; None stays None."""
    return None if values is None else tuple(float(v) for v in np.asarray(values, np.float64).ravel())


def point_rows(points) -> tuple[tuple[float, float, float], ...] | None:
    """(N, 3) points as the tuple of 3-tuples of floats of ``PredObject.points_m``; None stays None."""
    return None if points is None else tuple(map(tuple, np.asarray(points, np.float64).reshape(-1, 3).tolist()))


@dataclass(frozen=True)
class PredFrame:
    """The predictions of one image: ``scene_id``, ``im_id`` and its objects."""

    scene_id: int
    im_id: int
    objects: tuple[PredObject, ...] = ()


@dataclass(frozen=True)
class Predictions:
    """A whole predictions file.

    Attributes
    ----------
    method : str
        Name of the method, shown in tables.
    dataset : str
        Path or name of the dataset the predictions are for.
    split : str
        Split name ("test", "train", ...).
    frames : tuple of PredFrame
        One entry per predicted image (an image with no entry has no predictions).
    base_dir : str
        Folder that relative ``mesh_path`` values resolve against (not written to the file).
    """

    method: str
    dataset: str
    split: str
    frames: tuple[PredFrame, ...] = ()
    base_dir: str = field(default=".", compare=False)


def _object_to_json(o: PredObject) -> dict:
    return {"score": float(o.score), "category": o.category,
            "center_m": [float(v) for v in o.center_m], "scale_m": float(o.scale_m),
            "size_m": None if o.size_m is None else [float(v) for v in o.size_m],
            "R_cam_from_obj": None if o.R_cam_from_obj is None else [float(v) for v in o.R_cam_from_obj],
            "mesh_path": o.mesh_path,
            "points_m": None if o.points_m is None else [[float(v) for v in p] for p in o.points_m],
            "latent": None if o.latent is None else [float(v) for v in o.latent],
            # optional (written only when set, so files without it are unchanged)
            **({} if o.R_cam_from_box is None else {"R_cam_from_box": [float(v) for v in o.R_cam_from_box]})}


def predictions_to_json(preds: Predictions) -> dict:
    """The JSON-ready dict of ``preds`` (a new dict; ``preds`` is not changed)."""
    return {"format": FORMAT, "version": VERSION, "method": preds.method, "dataset": preds.dataset,
            "split": preds.split,
            "frames": [{"scene_id": int(f.scene_id), "im_id": int(f.im_id),
                        "objects": [_object_to_json(o) for o in f.objects]} for f in preds.frames]}


def save_predictions(path: str | Path, preds: Predictions) -> None:
    """Write ``preds`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = json.dumps(predictions_to_json(preds), allow_nan=False).encode()
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class _Checker:
    """Field checks that raise ValueError naming the file and the field."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, where: str, msg: str) -> NoReturn:
        raise ValueError(f"{self.path}: {where}: {msg}")

    def number(self, d: dict, key: str, where: str, lo: float | None = None, hi: float | None = None) -> float:
        v = d.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self.fail(f"{where}.{key}", f"expected a finite number, got {v!r}")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            self.fail(f"{where}.{key}", f"{v} outside [{lo}, {hi}]")
        return float(v)

    def vector(self, d: dict, key: str, where: str, n: int | None, optional: bool) -> tuple | None:
        v = d.get(key)
        if v is None:
            if optional:
                return None
            self.fail(f"{where}.{key}", "missing")
        if not isinstance(v, list) or (n is not None and len(v) != n):
            self.fail(f"{where}.{key}", f"expected a list of {n if n is not None else 'any number of'} numbers")
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                self.fail(f"{where}.{key}[{i}]", f"expected a finite number, got {x!r}")
        return tuple(float(x) for x in v)


def _points(c: _Checker, pts: list, where: str) -> tuple:
    """``points_m`` as a tuple of 3-tuples; a bad point fails with its index (checked one by one
    only when the fast whole-array check fails)."""
    try:
        arr = np.array(pts, dtype=float)  # (N, 3) when well formed
        ok = arr.ndim == 2 and arr.shape[1] == 3 and bool(np.isfinite(arr).all()) and \
            all(isinstance(p, list) and all(type(x) in (int, float) for x in p) for p in pts)  # no bools, strings
    except (TypeError, ValueError):
        ok = False
    if ok:
        return tuple(map(tuple, arr.tolist()))
    return tuple(c.vector({"p": p}, "p", f"{where}[{i}]", 3, False) for i, p in enumerate(pts))


def _load_object(c: _Checker, d, where: str) -> PredObject:
    if not isinstance(d, dict):
        c.fail(where, "expected an object")
    cat = d.get("category")
    if not isinstance(cat, str) or not cat:
        c.fail(f"{where}.category", f"expected a non-empty string, got {cat!r}")
    pts = d.get("points_m")
    if pts is not None:
        if not isinstance(pts, list) or not pts:
            c.fail(f"{where}.points_m", "expected a non-empty list of [x, y, z] or null")
        pts = _points(c, pts, f"{where}.points_m")
    mesh = d.get("mesh_path")
    if mesh is not None and not isinstance(mesh, str):
        c.fail(f"{where}.mesh_path", f"expected a string or null, got {mesh!r}")
    size = c.vector(d, "size_m", where, 3, True)
    if size is not None and min(size) <= 0:
        c.fail(f"{where}.size_m", f"extents must be positive, got {list(size)}")
    scale = c.number(d, "scale_m", where, 0.0)
    if scale <= 0:
        c.fail(f"{where}.scale_m", f"the bounding-sphere radius must be positive, got {scale}")
    R, R_box = (c.vector(d, key, where, 9, True) for key in ("R_cam_from_obj", "R_cam_from_box"))
    for key, value in (("R_cam_from_obj", R), ("R_cam_from_box", R_box)):
        if value is not None:
            m = np.asarray(value).reshape(3, 3)
            err = float(np.abs(m @ m.T - np.eye(3)).max())
            if err > ROTATION_TOL or np.linalg.det(m) < 0:
                c.fail(f"{where}.{key}", "not a rotation (row-major 3 x 3 with R R^T = I and det +1; "
                       f"|R R^T - I| = {err:.3g}, det = {np.linalg.det(m):.3g})")
    return PredObject(score=c.number(d, "score", where, 0.0, 1.0), category=cat,
                      center_m=cast(tuple[float, float, float], c.vector(d, "center_m", where, 3, False)),
                      scale_m=scale, size_m=size,
                      R_cam_from_obj=R,
                      mesh_path=mesh, points_m=pts, latent=c.vector(d, "latent", where, None, True),
                      R_cam_from_box=R_box)


def load_predictions(path: str | Path) -> Predictions:
    """Read and validate a predictions file.

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    ValueError
        Not JSON, wrong format/version, or a bad field; the message names the file and the
        field (e.g. ``frames[3].objects[0].score``).
    """
    path = Path(path)
    c = _Checker(path)
    data = load_json(path)  # names the file when missing or not JSON
    if not isinstance(data, dict):
        c.fail("top level", "expected an object")
    if data.get("format") != FORMAT:
        c.fail("format", f"expected {FORMAT!r}, got {data.get('format')!r}")
    if data.get("version") != VERSION:
        c.fail("version", f"expected {VERSION}, got {data.get('version')!r}")
    for key in ("method", "dataset", "split"):
        if not isinstance(data.get(key), str):
            c.fail(key, f"expected a string, got {data.get(key)!r}")
    frames_in = data.get("frames")
    if not isinstance(frames_in, list):
        c.fail("frames", "expected a list")
    frames, seen = [], set()
    for i, f in enumerate(frames_in):
        where = f"frames[{i}]"
        if not isinstance(f, dict):
            c.fail(where, "expected an object")
        ids = []
        for key in ("scene_id", "im_id"):
            v = f.get(key)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                c.fail(f"{where}.{key}", f"expected a non-negative integer, got {v!r}")
            ids.append(v)
        if tuple(ids) in seen:
            c.fail(where, f"duplicate frame scene_id={ids[0]} im_id={ids[1]}")
        seen.add(tuple(ids))
        objs = f.get("objects")
        if not isinstance(objs, list):
            c.fail(f"{where}.objects", "expected a list")
        frames.append(PredFrame(ids[0], ids[1], tuple(_load_object(c, o, f"{where}.objects[{j}]")
                                                      for j, o in enumerate(objs))))
    return Predictions(method=data["method"], dataset=data["dataset"], split=data["split"],
                       frames=tuple(frames), base_dir=str(path.parent))
