"""The ``tiny`` preset end to end on this machine: render, train the VAE and the detector, measure.

Renders a 480 x 300 dataset (``--train-scenes`` x 4 pairs for training, ``--test-scenes`` x 4
for testing, pyrender, shape samples), then times ``lvs6d train-vae`` and ``lvs6d train`` with
the ``tiny`` preset (seconds per step from the training logs), and measures what came out:

- the VAE (trained on the seen instances' shapes; :mod:`lvs6d.model.report.vae_report`): IoU of the
  occupancy at 4,096 uniform queries per shape in fresh random poses, seen and unseen instances,
  solid and thin categories, at the iso-level chosen from the seen shapes;
- **oracle pairing**, score-blind: each ground-truth object (>= 200 visible pixels) matched
  one-to-one to a query (Hungarian on the distance between centres), whatever the query's
  score: median centre error, per-axis errors in input pixels (u, v) and disparity pixels, the
  recall of queries with score > 0.3 within 5 and 10 cm; and at the preset's threshold
  (duplicates suppressed) the class-agnostic precision and recall within 10 cm;
- **what predict shows**, score-aware: ``lvs6d predict --dataset`` at the model's default
  threshold, then ``lvs6d eval`` (lvs6d protocol) on the test split: AP25 / AP50, APE, CD,
  F@1cm, per-subset AP25, and the category accuracy of the detections within 10 cm of an object;
  once with the latent bank's names and, with ``--classifier C``, once with the box
  classifier's.

``--test-dataset T`` scores the test split of another folder (e.g. 960 x 600 renders);
``--bundled`` measures the weights that ship with lvs6d instead of training (naming as
``lvs6d predict`` does by default). Prints a table and writes benchmarks/results/train_tiny.json.

    python benchmarks/train_tiny.py [--work DIR] [--dataset DIR] [--test-dataset T] [--threads 2]
    python benchmarks/train_tiny.py --bundled --test-dataset T --out benchmarks/results/bundled.json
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


def vae_report(ckpt: Path, dataset: Path, test_data: Path) -> dict:
    """The VAE's IoU (lvs6d.model.report.vae_report: seen / unseen instances, solid / thin categories,
    the iso-level chosen from the data), without the per-category rows."""
    from lvs6d.model.io.checkpoint import load_vae
    from lvs6d.model.report.vae_report import evaluate_vae

    vae, cfg, _ = load_vae(ckpt)
    rep = evaluate_vae(vae, cfg.vae, dataset, unseen_dir=None if test_data == dataset else test_data).to_json()
    return {k: v for k, v in rep.items() if k != "categories"}


def detector_errors(ckpt: Path, dataset: Path, split: str, max_frames: int = 64) -> dict:
    from scipy.optimize import linear_sum_assignment

    from lvs6d.loaders import StereoSceneDataset, collate_stereo
    from lvs6d.model.infer.detections import suppress_duplicates
    from lvs6d.model.io.checkpoint import load_unipr
    from lvs6d.model.nets.uvd import disparity_range_px
    from lvs6d.model.train.targets import build_target_builder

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


def name_accuracy(pred_json: Path, dataset: Path, split: str, radius_m: float = 0.10) -> dict:
    """Category accuracy of the detections of a predictions file: each ground-truth object (>= 200
    visible pixels) takes the best-scored free detection within ``radius_m`` of its centre,
    best scores first; the share of those pairs whose category is right."""
    from lvs6d.dataset.predictions import load_predictions
    from lvs6d.eval.ground_truth import load_ground_truth

    gt = load_ground_truth(dataset, split)
    preds = {(f.scene_id, f.im_id): f.objects for f in load_predictions(pred_json).frames}
    right = total = 0
    for key, gts in gt.frames.items():
        objs = sorted(preds.get(key, ()), key=lambda o: -o.score)
        free = [g for g in gts if not g.ignore]
        for o in objs:
            if not free:
                break
            dist = [float(np.linalg.norm(np.asarray(o.center_m) - g.center_m)) for g in free]
            k = int(np.argmin(dist))
            if dist[k] < radius_m:
                total += 1
                right += int(free[k].category == o.category)
                free.pop(k)
    return {"name_accuracy": right / max(total, 1), "named_pairs": total}


def score_aware(lv: list, ckpt: list, test_data: Path, work: Path, tag: str, threads: list, names: list) -> dict:
    """What `lvs6d predict` shows at the model's default threshold, scored by `lvs6d eval` (lvs6d
    protocol) on the test split, with the naming of ``names``."""
    pred = work / f"pred_{tag}"
    _run(lv + ["predict", "--dataset", str(test_data), "--split", "test", "--out", str(pred)] + ckpt + names + threads)
    _run(lv + ["eval", str(test_data), "--predictions", str(pred / "predictions.json"), "--split", "test",
               "--out", str(work / f"eval_{tag}")])
    method = json.loads((work / f"eval_{tag}.json").read_text())["methods"][0]
    out = {k: v for k, v in method["overall"].items() if isinstance(v, (int, float))}
    out.update(name_accuracy(pred / "predictions.json", test_data, "test"))
    out["subsets_AP25"] = {k: v.get("AP25") for k, v in method["subsets"].items()}
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--work", default="/tmp/lvs6d-train-tiny", help="folder for the dataset and the runs")
    p.add_argument("--dataset", default="", help="reuse this dataset instead of rendering one")
    p.add_argument("--test-dataset", default="", help="score the test split of this folder (default: the dataset's)")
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
    p.add_argument("--classifier", default="", help="a box classifier checkpoint to compare its names with the bank's")
    p.add_argument("--bundled", action="store_true",
                   help="measure the weights that ship with lvs6d (no training; needs --test-dataset or --dataset)")
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "train_tiny.json"))
    a = p.parse_args()
    work = Path(a.work)
    work.mkdir(parents=True, exist_ok=True)
    lv = [sys.executable, "-m", "lvs6d"]
    threads = ["--threads", str(a.threads)]
    torch.set_num_threads(a.threads)
    row: dict = {}
    data = Path(a.dataset) if a.dataset else work / "data"
    test_data = Path(a.test_dataset) if a.test_dataset else data
    if a.bundled:
        from lvs6d.model.io.bundled import build_bundled

        det_ckpt, ckpt = build_bundled("detector"), []
        row["weights"] = str(det_ckpt)
    else:
        det_ckpt = work / "det" / "checkpoint.pt"
        ckpt = ["--checkpoint", str(det_ckpt)]
        _train(a, lv, work, data, threads, row)
        row["vae"] = vae_report(work / "vae" / "checkpoint.pt", data, test_data)
        row.update(detector_errors(det_ckpt, data, "train"))
    # Oracle pairing (each object with its nearest query, whatever the score) ...
    row.update(detector_errors(det_ckpt, test_data, "test"))
    # ... and what predict shows (its default threshold), scored by lvs6d eval.
    names = {"bank": ["--names", "bank"]}
    if a.classifier:
        names["classifier"] = ["--classifier", a.classifier]
    if a.bundled:  # as predict runs by default (classifier names and box corrections, stereo refinement, box fit),
        # then without each
        names = {"default": [], "no_box_fit": ["--box-fit", "none"], "no_box_refinement": ["--box-refine", "none"],
                 "no_refinement": ["--refine", "none"], "bank": ["--names", "bank"]}
    for tag, flags in names.items():
        row[f"predict_{tag}"] = score_aware(lv, ckpt, test_data, work, tag, threads, flags)
    info = {"machine": platform.processor() or platform.machine(), "cores": os.cpu_count(),
            "torch": torch.__version__, "threads": a.threads, "dataset": str(data), "test_dataset": str(test_data)}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps({"info": info, "row": row}, indent=2) + "\n")
    print("\n| quantity | value |\n|---|---|")
    for k, v in row.items():
        print(f"| {k} | {json.dumps(v) if isinstance(v, dict) else (f'{v:.3f}' if isinstance(v, float) else v)} |")
    print(f"\nwrote {a.out}")


def _train(a, lv: list, work: Path, data: Path, threads: list, row: dict) -> None:
    """Render (unless --dataset), train the VAE and the detector (unless --measure-only); the
    training seconds and seconds per step into ``row``."""
    if a.measure_only:
        for key, run in (("train_vae_s", "vae"), ("train_s", "det")):
            row[key] = _log_seconds(work / run / "log.csv")
    else:
        if not a.dataset:
            common = ["--resolution", "480x300", "--frames-per-scene", "4", "--renderer", "pyrender", "--shapes",
                      "--out", str(data), "--quiet"]
            row["render_s"] = _run(lv + ["render", "--scenes", str(a.train_scenes), "--split", "train"] + common) + \
                _run(lv + ["render", "--scenes", str(a.test_scenes), "--split", "test"] + common)
        if a.reuse_vae:
            (work / "vae").mkdir(exist_ok=True)
            for name in ("checkpoint.pt", "log.csv"):
                shutil.copy2(Path(a.reuse_vae) / name, work / "vae" / name)
            row["train_vae_s"] = _log_seconds(work / "vae" / "log.csv")
            row["vae_reused_from"] = str(a.reuse_vae)
        else:
            vae_steps = ["--steps", str(a.vae_steps)] if a.vae_steps else []
            row["train_vae_s"] = _run(lv + ["train-vae", str(data), "--out", str(work / "vae"), "--preset", "tiny"]
                                      + vae_steps + threads + ["--quiet"])
        det_steps = ["--steps", str(a.steps)] if a.steps else []
        row["train_s"] = _run(lv + ["train", str(data), "--vae", str(work / "vae" / "checkpoint.pt"), "--out",
                                    str(work / "det"), "--preset", "tiny"] + det_steps + threads + ["--quiet"])
    row["training_min"] = (row["train_vae_s"] + row["train_s"]) / 60
    for key, run in (("vae", "vae"), ("detector", "det")):
        with open(work / run / "log.csv") as f:
            rows = list(csv.DictReader(f))
        row[f"{key}_steps"] = int(rows[-1]["step"])
        row[f"{key}_s_per_step"] = float(rows[-1]["seconds"]) / max(1, int(rows[-1]["step"]))


if __name__ == "__main__":
    main()
