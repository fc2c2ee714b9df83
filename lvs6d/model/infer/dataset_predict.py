"""Predicting every frame of a dataset split into one ``lvs6d-predictions`` file for ``lvs6d eval``."""

from __future__ import annotations

from pathlib import Path

from lvs6d.dataset.bop_io import save_png
from lvs6d.dataset.predictions import PredFrame, Predictions, save_predictions
from lvs6d.dataset.reader import iter_frames, load_dataset_meta
from lvs6d.model.infer.detections import StereoPair
from lvs6d.model.infer.outputs import frame_objects
from lvs6d.model.infer.predict import PredictOptions, overlay, predict_pair

# Overlays written for the first frames only (they are for looking at, not for eval).
N_OVERLAYS = 8


def predict_dataset(model, cfg, root: str | Path, split: str, out_dir: str | Path, *, max_frames: int | None = None,
                    options: PredictOptions = PredictOptions(), extra: dict | None = None) -> tuple[Path, int, int]:
    """Predict ``root/split`` (``options``, ``extra``: as :func:`predict_pair`'s); returns
    (predictions path, frames, objects)."""
    root, out_dir = Path(root), Path(out_dir)
    meta = load_dataset_meta(root)
    frames, n_obj = [], 0
    for ref, rec in iter_frames(root, split):
        if max_frames is not None and len(frames) >= max_frames:
            break
        left, right = rec.rgb(ref.im_id, "left"), rec.rgb(ref.im_id, "right")
        K = rec.camera(ref.im_id, "left").K
        objects = predict_pair(model, cfg, StereoPair(left, right, K, meta.baseline_m), options, extra=extra)
        frames.append(PredFrame(scene_id=ref.scene_id, im_id=ref.im_id,
                                objects=tuple(frame_objects(out_dir, objects, ref.scene_id, ref.im_id))))
        if len(frames) <= N_OVERLAYS:
            save_png(out_dir / "overlays" / f"{ref.scene_id:06d}_{ref.im_id:06d}.png", overlay(left, objects, K))
        n_obj += len(objects)
    if not frames:
        raise ValueError(f"{root}/{split}: no frames")
    path = out_dir / "predictions.json"
    save_predictions(path, Predictions(method="unipr", dataset=str(root), split=split, frames=tuple(frames)))
    return path, len(frames), n_obj
