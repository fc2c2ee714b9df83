"""What the support-plane box fit costs and gives, per frame of a rendered split.

    python benchmarks/box_fit.py --dataset DIR [--split test] [--frames 20] [--max-width-px 0] [--out JSON]

``--max-width-px W``: block-match a wider pair at a fraction of its size no wider than W
(``lvs6d.model.infer.refine.RefineParams.max_width_px``; 0, the default: at its own size).

Each ground-truth object (>= 200 visible pixels) becomes a round mesh of its radius, 1 cm off
its centre (what a briefly trained decoder gives thin objects); the block-matched depth of the
pair (`lvs6d.model.infer.refine.measured_depth_m`) and `lvs6d.model.infer.boxfit.fit_boxes` then fit the
boxes with the dataset's own category proportions. Prints the seconds per frame of the matching
and of the fit, the support plane's angle to the true table normal, and the mean 3D IoU of the
objects' boxes before and after; writes them as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", required=True)
    p.add_argument("--split", default="test")
    p.add_argument("--frames", type=int, default=20)
    p.add_argument("--max-width-px", type=int, default=0)
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "box_fit.json"))
    a = p.parse_args()

    import trimesh

    from lvs6d.boxes3d import box_from_points, build_box
    from lvs6d.dataset.reader import iter_frames, load_dataset_meta
    from lvs6d.eval.boxes import iou_3d
    from lvs6d.eval.ground_truth import load_ground_truth
    from lvs6d.model.infer.boxfit import BoxFitParams, extent_prior_of, fit_boxes, fit_support_plane
    from lvs6d.model.infer.detections import PredictedObject
    from lvs6d.model.infer.refine import RefineParams, measured_depth_m
    from lvs6d.stereo_depth import backproject

    meta = load_dataset_meta(a.dataset)
    gt = load_ground_truth(a.dataset, a.split)
    prior = {c: np.asarray(e) for c, e in extent_prior_of(a.dataset, "train").items()}
    ball = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    t_match, t_fit, angles, before, after, n_frames = [], [], [], [], [], 0
    for ref, rec in iter_frames(a.dataset, a.split):
        if n_frames >= a.frames:
            break
        n_frames += 1
        K = rec.camera(ref.im_id, "left").K
        t0 = time.perf_counter()
        depth = measured_depth_m(rec.rgb(ref.im_id, "left"), rec.rgb(ref.im_id, "right"), K, meta.baseline_m,
                                 RefineParams(max_width_px=a.max_width_px))
        t1 = time.perf_counter()
        gts = [g for g in gt.frames[(ref.scene_id, ref.im_id)] if not g.ignore]
        objs = [PredictedObject(score=1.0, category=g.category, center_m=g.center_m + [0.01, 0, 0],
                                scale_m=float(g.scale_m), R_cam_from_obj=None, latent=np.zeros(1, np.float32),
                                vertices_m=g.center_m + [0.01, 0, 0] + g.scale_m * ball.vertices,
                                faces=np.asarray(ball.faces)) for g in gts]
        t2 = time.perf_counter()
        out = fit_boxes(objs, depth, K, prior)
        t3 = time.perf_counter()
        t_match.append(t1 - t0)
        t_fit.append(t3 - t2)
        up = rec.camera(ref.im_id, "left").R_w2c @ [0.0, 0.0, 1.0]      # the world's z, camera frame
        plane = fit_support_plane(backproject(depth, K)[0], np.random.default_rng(BoxFitParams().seed))
        if plane is not None:
            angles.append(float(np.degrees(np.arccos(min(1.0, abs(plane.normal @ up))))))
        for g, o, f in zip(gts, objs, out):
            truth = build_box(g.center_m, g.size_m, g.R_cam_from_obj)
            before.append(iou_3d(box_from_points(o.vertices_m), truth))
            fitted = f.R_cam_from_box is not None
            after.append(iou_3d(build_box(f.center_m, f.size_m, f.R_cam_from_box), truth) if fitted else before[-1])
    h, w = rec.rgb(ref.im_id, "left").shape[:2]
    row = {"frames": n_frames, "image_px": f"{w}x{h}", "objects": len(before),
           "sgbm_s_per_frame": float(np.mean(t_match)), "box_fit_s_per_frame": float(np.mean(t_fit)),
           "plane_angle_deg_median": float(np.median(angles)) if angles else None,
           "plane_angle_deg_max": float(np.max(angles)) if angles else None,
           "mean_iou_blob": float(np.mean(before)), "mean_iou_fitted": float(np.mean(after)),
           "iou25_blob": float(np.mean(np.array(before) >= 0.25)), "iou25_fitted": float(np.mean(np.array(after) >= 0.25))}
    print("| quantity | value |\n|---|---|")
    for k, v in row.items():
        print(f"| {k} | {v:.4f} |" if isinstance(v, float) else f"| {k} | {v} |")
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps({"dataset": str(a.dataset), "split": a.split, "row": row}, indent=2) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
