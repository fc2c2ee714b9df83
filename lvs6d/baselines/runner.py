"""Running a baseline over a dataset split and writing its predictions file."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from lvs6d.baselines.frames import iter_frames
from lvs6d.baselines.oracle import build_oracle
from lvs6d.baselines.sgbm import build_sgbm
from lvs6d.dataset.predictions import PredFrame, Predictions, save_predictions

# Method name -> factory(category_from_gt, min_visib_px, write_meshes).
BASELINES: dict[str, Callable] = {
    "oracle": lambda category_from_gt, min_visib_px, write_meshes:
        build_oracle(min_visib_px=min_visib_px, write_meshes=write_meshes),
    "sgbm": lambda category_from_gt, min_visib_px, write_meshes:
        build_sgbm(category_from_gt=category_from_gt, write_meshes=write_meshes),
}


@dataclass(frozen=True)
class BaselineOptions:
    """How a baseline predicts (what its factory in :data:`BASELINES` takes).

    Attributes
    ----------
    category_from_gt : bool
        SGBM: take each object's category from the ground truth (else the method guesses it).
    min_visib_px : int
        Oracle: predict only objects with at least this many visible pixels (BOP px_count_visib).
    write_meshes : bool
        Write each predicted object's mesh under ``meshes/<out stem>/``.
    """

    category_from_gt: bool = False
    min_visib_px: int = 200
    write_meshes: bool = True


@dataclass(frozen=True)
class BaselineRun:
    """What a run wrote.

    Attributes
    ----------
    path : Path
        The predictions file.
    frames, objects : int
        Frames processed and objects predicted.
    seconds : float
        Wall time, seconds.
    """

    path: Path
    frames: int
    objects: int
    seconds: float


def method_name(method: str, category_from_gt: bool) -> str:
    """The ``method`` field: "sgbm+gtcat" marks categories taken from ground truth."""
    return f"{method}+gtcat" if category_from_gt and method != "oracle" else method


def run_baseline(root: str | Path, method: str, out: str | Path, *, split: str = "test",
                 options: BaselineOptions = BaselineOptions(), max_frames: int | None = None,
                 progress: Callable[[str], None] | None = None) -> BaselineRun:
    """Run ``method`` over ``split`` of the dataset at ``root`` with ``options`` and write ``out``.

    Meshes go to ``meshes/<out stem>/`` beside ``out``; their paths in the file are relative
    to it.
    """
    if method not in BASELINES:
        raise ValueError(f"unknown baseline {method!r}; choose from {sorted(BASELINES)}")
    root, out = Path(root), Path(out)
    category_from_gt = options.category_from_gt
    baseline = BASELINES[method](category_from_gt, options.min_visib_px, options.write_meshes)
    mesh_subdir = f"meshes/{out.stem}"
    t0 = time.perf_counter()
    frames, n_obj = [], 0
    for fr in iter_frames(root, split, max_frames):
        objs = baseline.predict(fr, out.parent, mesh_subdir)
        frames.append(PredFrame(scene_id=fr.scene_id, im_id=fr.im_id, objects=tuple(objs)))
        n_obj += len(objs)
        if progress:
            progress(f"scene {fr.scene_id} im {fr.im_id}: {len(objs)} objects")
    if not frames:
        raise ValueError(f"{root}/{split}: no frames found")
    save_predictions(out, Predictions(method=method_name(method, category_from_gt), dataset=root.resolve().name,
                                      split=split, frames=tuple(frames)))
    return BaselineRun(path=out, frames=len(frames), objects=n_obj, seconds=time.perf_counter() - t0)
