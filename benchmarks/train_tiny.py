"""The ``tiny`` preset end to end on this machine: render, train the VAE and the detector, measure.

Renders a 480 x 300 dataset (``--train-scenes`` x 4 pairs for training, ``--test-scenes`` x 4
for testing, pyrender, shape samples), then times ``lvs6d train-vae`` and ``lvs6d train`` with
the ``tiny`` preset (the issue's budget: under 30 minutes of training on a 2-core CPU), and
measures what came out:

- the VAE (trained on the seen instances' shapes): IoU of the occupancy at 4,096 uniform queries
  per shape in fresh random poses, over the seen (train) and the unseen (test) instances, and for solid shapes (more than 10 % of the ball occupied)
  and thin ones (cups, bowls, plates: less);
- the detector, on the train and test frames: each ground-truth object (>= 200 visible pixels)
  matched one-to-one to a query (Hungarian on the distance between centres): median centre
  error and the per-axis errors in input pixels (u, v) and disparity pixels; the recall of
  confident detections (score > 0.3) within 5 and 10 cm; and, as ``lvs6d predict`` reports
  them (the preset's score threshold, duplicates suppressed), the class-agnostic precision and
  recall within 10 cm (each detection, best score first, takes the nearest free object);
- ``lvs6d predict --dataset`` + ``lvs6d eval`` on the test split (AP25 / AP50, APE).

Prints a table and writes benchmarks/results/train_tiny.json. ``--dataset DIR`` reuses a
rendered dataset (with ``train`` and ``test`` splits and ``shapes/``).

    python benchmarks/train_tiny.py [--work DIR] [--dataset DIR] [--threads 2]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch


def _run(cmd: list[str]) -> float:
    print("$", " ".join(cmd), flush=True)
    t0 = time.time()
    subprocess.run(cmd, check=True)
    return time.time() - t0


def _log_seconds(log_csv: Path) -> float:
    """A training run's own clock: the ``seconds`` of its log's last row (no process start-up)."""
    with open(log_csv) as f:
        return float(list(csv.DictReader(f))[-1]["seconds"])


def vae_iou(ckpt: Path, dataset: Path, objects: str) -> dict:
    from lvs6d.model.checkpoint import load_vae
    from lvs6d.shapes.dataset import ShapeSampleDataset, shape_sample_paths

    vae, cfg, _ = load_vae(ckpt)
    v = cfg.vae
    ds = ShapeSampleDataset(shape_sample_paths(dataset, objects), seed=123, n_surface=v.n_surface, n_query=8192,
                            pose_aware=v.pose_aware, normalisation=v.normalisation, samples_per_model=2)
    ious, occ = [], []
    with torch.no_grad():
        for i in range(len(ds)):
            x = ds[i]
            logits = vae(x["surface_points"][None], x["query_points"][None, :4096])["logits"][0]
            p, o = logits > 0, x["occupancy"][:4096] > 0.5
            ious.append(float((p & o).sum()) / max(1, int((p | o).sum())))
            occ.append(float(o.float().mean()))
    ious, occ = np.asarray(ious), np.asarray(occ)
    solid = occ > 0.1
    o = f"vae_{objects}"
    return {f"{o}_iou": float(ious.mean()), f"{o}_iou_solid": float(ious[solid].mean()) if solid.any() else None,
            f"{o}_iou_thin": float(ious[~solid].mean()) if (~solid).any() else None,
            f"{o}_shapes": int(len(ious) // 2), f"{o}_solid_fraction": float(solid.mean())}


def detector_errors(ckpt: Path, dataset: Path, split: str, max_frames: int = 64) -> dict:
    from scipy.optimize import linear_sum_assignment

    from lvs6d.data import StereoSceneDataset, collate_stereo
    from lvs6d.model.checkpoint import load_unipr
    from lvs6d.model.predict import suppress_duplicates
    from lvs6d.model.targets import build_target_builder
    from lvs6d.model.uvd import disparity_range_px

    model, cfg, _ = load_unipr(ckpt)
    model.eval()
    d = cfg.detector
    ds = StereoSceneDataset(dataset, split=split, resize=d.input_hw, n_shape_points=cfg.vae.n_surface)
    build = build_target_builder(cfg, model.vae, None)
    err, du, dv, dd, hit5, hit10, n_gt = [], [], [], [], 0, 0, 0
    n_det = n_tp = 0
    n = min(len(ds), max_frames)
    with torch.no_grad():
        for i in range(0, n, 4):
            batch = collate_stereo([ds[j] for j in range(i, min(i + 4, n))])
            targets = build(batch, np.random.default_rng(0))
            last = model(batch["image_left"], batch["image_right"], batch["K"], batch["baseline_m"])[-1]
            det = model.postprocess(last, batch["K"], batch["baseline_m"])
            dmin, dmax = disparity_range_px(batch["K"], batch["baseline_m"], d.z_min_m, d.z_max_m)
            for b, t in enumerate(targets):
                gt = t["center_m"].numpy()
                n_gt += len(gt)
                if not len(gt):
                    continue
                c, s = det.center_m[b].numpy(), det.scores[b].numpy()
                D = np.linalg.norm(c[:, None] - gt[None], axis=-1)                       # (Q, N)
                r, g = linear_sum_assignment(D)
                err += D[r, g].tolist()
                pu, tu = det.uvd[b].numpy()[r], t["uvd"].numpy()[g]
                du += (np.abs(pu[:, 0] - tu[:, 0]) * d.input_hw[1]).tolist()
                dv += (np.abs(pu[:, 1] - tu[:, 1]) * d.input_hw[0]).tolist()
                dd += (np.abs(pu[:, 2] - tu[:, 2]) * float(dmax[b] - dmin[b])).tolist()
                keep = s > 0.3
                if keep.any():
                    near = D[keep].min(0)
                    hit5 += int((near < 0.05).sum())
                    hit10 += int((near < 0.10).sum())
                order = [int(q) for q in np.argsort(-s) if s[q] >= cfg.score_threshold]
                free = np.ones(len(gt), bool)
                for q in suppress_duplicates(c.astype(np.float64), det.scale_m[b].numpy().astype(np.float64), order, 100):
                    n_det += 1
                    dq = np.where(free, D[q], np.inf)
                    if dq.min() < 0.10:
                        free[int(dq.argmin())] = False
                        n_tp += 1
    err = np.asarray(err)
    return {f"{split}_objects": n_gt, f"{split}_median_cm": float(np.median(err) * 100),
            f"{split}_du_px": float(np.median(du)), f"{split}_dv_px": float(np.median(dv)),
            f"{split}_dd_px": float(np.median(dd)), f"{split}_recall_5cm": hit5 / max(n_gt, 1),
            f"{split}_recall_10cm": hit10 / max(n_gt, 1), f"{split}_score_threshold": cfg.score_threshold,
            f"{split}_precision_10cm_at_threshold": n_tp / max(n_det, 1),
            f"{split}_recall_10cm_at_threshold": n_tp / max(n_gt, 1)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--work", default="/tmp/lvs6d-train-tiny", help="folder for the dataset and the runs")
    p.add_argument("--dataset", default="", help="reuse this dataset instead of rendering one")
    p.add_argument("--train-scenes", type=int, default=360)
    p.add_argument("--test-scenes", type=int, default=10)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--vae-steps", type=int, default=None, help="default: the preset's")
    p.add_argument("--steps", type=int, default=None, help="detector steps (default: the preset's)")
    p.add_argument("--reuse-vae", default="",
                   help="a VAE run folder (checkpoint.pt, log.csv) of this preset's VAE section to use instead of "
                        "training one; its log's clock counts as train_vae_s")
    p.add_argument("--measure-only", action="store_true",
                   help="skip rendering and training: measure the checkpoints already in --work")
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "train_tiny.json"))
    a = p.parse_args()
    work = Path(a.work)
    work.mkdir(parents=True, exist_ok=True)
    lv = [sys.executable, "-m", "lvs6d"]
    row: dict = {}
    data = Path(a.dataset) if a.dataset else work / "data"
    if a.measure_only:
        row = json.loads(Path(a.out).read_text())["row"] if Path(a.out).is_file() else {}
    elif not a.dataset:
        common = ["--resolution", "480x300", "--frames-per-scene", "4", "--renderer", "pyrender", "--shapes",
                  "--out", str(data), "--quiet"]
        row["render_s"] = _run(lv + ["render", "--scenes", str(a.train_scenes), "--split", "train"] + common) + \
            _run(lv + ["render", "--scenes", str(a.test_scenes), "--split", "test"] + common)
    threads = ["--threads", str(a.threads)]
    vae_steps = ["--steps", str(a.vae_steps)] if a.vae_steps else []
    det_steps = ["--steps", str(a.steps)] if a.steps else []
    if a.reuse_vae and not a.measure_only:
        (work / "vae").mkdir(exist_ok=True)
        for name in ("checkpoint.pt", "log.csv"):
            shutil.copy2(Path(a.reuse_vae) / name, work / "vae" / name)
        row["train_vae_s"] = _log_seconds(work / "vae" / "log.csv")
        row["vae_reused_from"] = str(a.reuse_vae)
    elif not a.measure_only:
        row["train_vae_s"] = _run(lv + ["train-vae", str(data), "--out", str(work / "vae"), "--preset", "tiny"]
                                  + vae_steps + threads + ["--quiet"])
    if not a.measure_only:
        row["train_s"] = _run(lv + ["train", str(data), "--vae", str(work / "vae" / "checkpoint.pt"), "--out",
                                    str(work / "det"), "--preset", "tiny"] + det_steps + threads + ["--quiet"])
    else:  # the training loops' own clocks (their last log row), without process start-up
        for key, run in (("train_vae_s", "vae"), ("train_s", "det")):
            if key not in row:
                row[key] = _log_seconds(work / run / "log.csv")
    row["training_min"] = (row["train_vae_s"] + row["train_s"]) / 60
    torch.set_num_threads(a.threads)
    for objects in ("train", "test"):
        row.update(vae_iou(work / "vae" / "checkpoint.pt", data, objects))
    for split in ("train", "test"):
        row.update(detector_errors(work / "det" / "checkpoint.pt", data, split))
    pred = work / "pred_test"
    ckpt = str(work / "det" / "checkpoint.pt")
    # AP wants the low-confidence detections too; the overlays (OUT/overlays_test) use the preset's threshold.
    _run(lv + ["predict", "--dataset", str(data), "--split", "test", "--checkpoint", ckpt, "--out", str(pred),
               "--score-threshold", "0.05"] + threads)
    _run(lv + ["predict", "--dataset", str(data), "--split", "test", "--checkpoint", ckpt, "--out",
               str(work / "overlays_test"), "--max-frames", "8"] + threads)
    _run(lv + ["eval", str(data), "--predictions", str(pred / "predictions.json"), "--split", "test",
               "--out", str(work / "eval_test")])
    overall = json.loads((work / "eval_test.json").read_text())["methods"][0]["overall"]
    row["eval_test"] = {k: v for k, v in overall.items() if isinstance(v, (int, float))}
    info = {"machine": platform.processor() or platform.machine(), "cores": os.cpu_count(),
            "torch": torch.__version__, "threads": a.threads, "dataset": str(data)}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps({"info": info, "row": row}, indent=2) + "\n")
    print("\n| quantity | value |\n|---|---|")
    for k, v in row.items():
        print(f"| {k} | {json.dumps(v) if isinstance(v, dict) else (f'{v:.3f}' if isinstance(v, float) else v)} |")
    print(f"\nwrote {a.out}")


if __name__ == "__main__":
    main()
