"""The paper's three ablations at the ``tiny`` scale: stereo vs monocular, pose-aware vs canonical,
spherical vs cubic.

Every arm is trained with the same budget and seed on the same data and evaluated on the same
test split (unseen instances):

- ``full``: the ``tiny`` preset (stereo, pose-aware, spherical);
- ``monocular``: the detector sees the left view only (same VAE as ``full``);
- ``canonical``: the VAE and the targets in canonical, unrotated shapes (its own VAE);
- ``cube``: cubic instead of spherical normalisation (its own VAE).

Each arm: ``lvs6d train-vae`` (skipped for ``monocular``), ``lvs6d train``, ``lvs6d predict
--dataset DIR --split test --refine none`` at a low score threshold (AP needs the ranked
low-confidence detections too; no stereo refinement, so the network's own geometry is
compared), ``lvs6d eval`` (lvs6d protocol), twice: with the model's own names (the latent
bank), and with every detection given the category of the nearest ground-truth object, so that
AP, APE and the shape metrics measure geometry alone (at this scale the names are near chance
for every arm). The table gives what the paper's Tables 4-6 compare: AP25 / APE and, overall
and on the Hard categories, the Chamfer distance of matched pairs (the paper's ACD) and F@1cm;
with the VAE's own IoU (seen / unseen instances) beside them. Training steps are skipped when
the run folder has its checkpoint, predictions when the predictions file exists.
Prints a Markdown table and writes benchmarks/results/ablations_tiny.json.

    python benchmarks/ablations_tiny.py --dataset DIR [--test-dataset T] [--work W] [--vae-steps 1200] [--steps 800]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ARMS = {  # arm -> (ablation flags, VAE of which arm)
    "full": ([], "full"),
    "monocular": (["--ablation", "monocular"], "full"),
    "canonical": (["--ablation", "canonical"], "canonical"),
    "cube": (["--ablation", "cube"], "cube"),
}
METRICS = ("AP25", "AP50", "APE_cm", "CD_m", "F@1cm")


def _run(cmd: list[str]) -> float:
    print("$", " ".join(cmd), flush=True)
    t0 = time.time()
    subprocess.run(cmd, check=True)
    return time.time() - t0


def _fmt(v) -> str:
    return "-" if v is None else (f"{v:.4f}" if abs(v) < 1 else f"{v:.2f}")


def with_nearest_names(pred: Path, dataset: Path) -> Path:
    """A copy of a predictions file in which every detection takes the category of the nearest
    ground-truth object of its frame: AP and the shape metrics then measure geometry alone
    (placement, extent, shape), which is what the ablations change; the names are the same
    problem for every arm."""
    import numpy as np

    from lvs6d.eval.ground_truth import load_ground_truth

    gt = load_ground_truth(dataset, "test")
    data = json.loads(pred.read_text())
    for f in data["frames"]:
        gts = gt.frames.get((f["scene_id"], f["im_id"]), [])
        for o in f["objects"]:
            if gts:
                o["category"] = min(gts, key=lambda g: float(np.linalg.norm(np.asarray(o["center_m"]) - g.center_m))).category
    out = pred.with_name("predictions_nearest_names.json")
    out.write_text(json.dumps(data))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", required=True, help="dataset with train and test splits and shapes/")
    p.add_argument("--test-dataset", default="", help="dataset whose test split is scored (default: --dataset)")
    p.add_argument("--work", default="/tmp/lvs6d-ablations")
    p.add_argument("--vae-steps", type=int, default=1200)
    p.add_argument("--steps", type=int, default=800, help="detector steps per arm")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--arms", default=",".join(ARMS), help="comma-separated subset of " + ",".join(ARMS))
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "ablations_tiny.json"))
    a = p.parse_args()
    work, data = Path(a.work), Path(a.dataset)
    test_data = Path(a.test_dataset) if a.test_dataset else data
    lv, th = [sys.executable, "-m", "lvs6d"], ["--threads", str(a.threads)]
    rows = {}
    for arm in a.arms.split(","):
        flags, vae_arm = ARMS[arm]
        vae_dir, det_dir = work / f"vae_{vae_arm}", work / f"det_{arm}"
        row = {"vae": vae_arm}
        if not (vae_dir / "vae_report.json").is_file():
            row["train_vae_s"] = _run(lv + ["train-vae", str(data), "--out", str(vae_dir), "--preset", "tiny",
                                            "--steps", str(a.vae_steps), "--unseen-shapes", str(test_data), "--quiet"]
                                  + flags + th)
        if not (det_dir / "checkpoint.pt").is_file():
            row["train_s"] = _run(lv + ["train", str(data), "--vae", str(vae_dir / "checkpoint.pt"), "--out",
                                        str(det_dir), "--preset", "tiny", "--steps", str(a.steps), "--quiet"]
                                  + flags + th)
        pred = work / f"pred_{arm}" / "predictions.json"
        if not pred.is_file():  # the network's own geometry: no stereo refinement
            _run(lv + ["predict", "--dataset", str(test_data), "--split", "test", "--checkpoint",
                       str(det_dir / "checkpoint.pt"), "--out", str(pred.parent), "--score-threshold", "0.05",
                       "--names", "bank", "--refine", "none"] + th)
        for tag, path in (("named", pred), ("geometry", with_nearest_names(pred, test_data))):
            stem = work / f"eval_{arm}_{tag}"
            _run(lv + ["eval", str(test_data), "--predictions", str(path), "--split", "test", "--out", str(stem)])
            method = json.loads(stem.with_name(stem.name + ".json").read_text())["methods"][0]
            row[tag] = {"overall": {k: method["overall"].get(k) for k in METRICS},
                        "hard": {k: method["subsets"].get("hard", {}).get(k) for k in METRICS}}
        vrep = json.loads((vae_dir / "vae_report.json").read_text())
        unseen = vrep.get("iou_unseen")
        if (unseen is None or unseen != unseen) and test_data != data:  # measured without --unseen-shapes (NaN: older files)
            from lvs6d.model.report.vae_report import report_and_choose_iso

            vrep = report_and_choose_iso(data, vae_dir / "checkpoint.pt", test_data).to_json()
        row.update({"vae_iou_seen": vrep.get("iou_seen"), "vae_iou_unseen": vrep.get("iou_unseen"),
                    "iso_logit": vrep.get("iso_logit")})
        rows[arm] = row
    info = {"machine": platform.processor() or platform.machine(), "cores": os.cpu_count(), "dataset": str(data),
            "test_dataset": str(test_data),
            "vae_steps": a.vae_steps, "detector_steps": a.steps, "seed": "the preset's (0)", "threads": a.threads}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps({"info": info, "rows": rows}, indent=2) + "\n")
    print("\n| arm | AP25 (names) | AP25 (nearest names) | APE cm | CD m (all) | F@1cm (all) | CD m (Hard) | "
          "F@1cm (Hard) | VAE IoU seen / unseen |")
    print("|---|---|---|---|---|---|---|---|---|")
    for arm, r in rows.items():
        o, h = r["geometry"]["overall"], r["geometry"]["hard"]
        print(f"| {arm} | {_fmt(r['named']['overall']['AP25'])} | {_fmt(o['AP25'])} | {_fmt(o['APE_cm'])} | "
              f"{_fmt(o['CD_m'])} | {_fmt(o['F@1cm'])} | {_fmt(h['CD_m'])} | {_fmt(h['F@1cm'])} | "
              f"{_fmt(r['vae_iou_seen'])} / {_fmt(r['vae_iou_unseen'])} |")
    print(f"\nwrote {a.out}")


if __name__ == "__main__":
    main()
