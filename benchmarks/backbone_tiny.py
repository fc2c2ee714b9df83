"""The ``tiny`` preset with each backbone at the same small training budget, side by side.

One shared VAE (``--vae``, a ``lvs6d train-vae`` checkpoint), then per backbone the detector for
``--steps`` steps with the same seed, data and schedule; each is measured by
``benchmarks/train_tiny.py --measure-only`` (centre errors, precision / recall within 10 cm on
the train and test splits, ``lvs6d predict --dataset`` + ``lvs6d eval`` AP). Backbones:

- ``vit``: the from-scratch ViT (4 x 96, conv stem), trained;
- ``efficientnet``: the frozen ImageNet EfficientNet-Lite0 up to block 10 (stride 16), tiny's default;
- ``efficientnet_ms``: the same with blocks 4 and 10 (strides 8 and 16) and the per-plane
  multi-scale deformable stereo attention (4 pillar points per plane).

Prints a table and writes benchmarks/results/backbone_tiny.json. Runs already in ``--work``
(``RUN/det/checkpoint.pt`` and ``RUN/measure.json``) are reused.

    python benchmarks/backbone_tiny.py --dataset DIR --vae VAE.pt [--steps 300] [--work DIR]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

VARIANTS = {
    "vit": ["detector.backbone=vit", "detector.backbone_layers=[]", "detector.backbone_frozen=false"],
    "efficientnet": [],
    "efficientnet_ms": ["detector.backbone_layers=[4,10]", "detector.pillar_points_planes=[4,4,4]"],
}
KEYS = ("train_s", "train_median_cm", "test_median_cm", "test_du_px", "test_dv_px", "test_dd_px", "test_recall_5cm",
        "test_recall_10cm", "test_precision_10cm_at_threshold", "test_recall_10cm_at_threshold",
        "train_precision_10cm_at_threshold", "train_recall_10cm_at_threshold")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", required=True)
    p.add_argument("--vae", required=True, help="VAE checkpoint (its folder's log.csv is copied too)")
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--work", default="/tmp/lvs6d-backbone-tiny")
    p.add_argument("--variants", nargs="+", default=list(VARIANTS))
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "backbone_tiny.json"))
    a = p.parse_args()
    rows = {}
    for name in a.variants:
        run = Path(a.work) / name
        (run / "vae").mkdir(parents=True, exist_ok=True)
        for f in ("checkpoint.pt", "log.csv"):
            shutil.copy2(Path(a.vae).parent / f, run / "vae" / f)
        if not (run / "det" / "checkpoint.pt").is_file():
            sets = [x for s in VARIANTS[name] for x in ("--set", s)]
            subprocess.run([sys.executable, "-m", "lvs6d", "train", a.dataset, "--vae", str(run / "vae" / "checkpoint.pt"),
                            "--out", str(run / "det"), "--preset", "tiny", "--steps", str(a.steps), "--threads",
                            str(a.threads), "--quiet", *sets], check=True)
        if not (run / "measure.json").is_file():
            subprocess.run([sys.executable, str(Path(__file__).parent / "train_tiny.py"), "--measure-only", "--work",
                            str(run), "--dataset", a.dataset, "--threads", str(a.threads), "--out",
                            str(run / "measure.json")], check=True)
        r = json.loads((run / "measure.json").read_text())["row"]
        rows[name] = {**{k: r.get(k) for k in KEYS}, "eval_test": r.get("eval_test")}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps({"dataset": a.dataset, "steps": a.steps, "rows": rows}, indent=2) + "\n")
    print("| quantity | " + " | ".join(rows) + " |\n|---|" + "---|" * len(rows))
    for k in KEYS + ("eval_test",):
        vals = [rows[n][k] for n in rows]
        print(f"| {k} | " + " | ".join(json.dumps(v) if isinstance(v, dict) else f"{v:.3f}" if isinstance(v, float)
                                        else str(v) for v in vals) + " |")
    print(f"\nwrote {a.out}")


if __name__ == "__main__":
    main()
