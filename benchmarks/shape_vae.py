"""How well a shape VAE reconstructs shapes it never saw, from whole surfaces and from single views.

    python benchmarks/shape_vae.py DATASET [--checkpoint C] [--level L] [--json OUT.json]

Every shape of ``DATASET/shapes`` (``lvs6d shapes`` / ``render --shapes``), each in one fresh random
pose, is encoded twice: from its whole surface (2,048 points, its own sphere: what ``lvs6d
train-vae``'s report measures) and from a simulated single view in a completion frame
(``lvs6d.shapes.partial``, what the ``complete`` stage of ``lvs6d predict`` gives it); the decoded
occupancy at 4,096 uniform queries is compared with the stored labels (volume IoU at the
checkpoint's iso-level, or ``--level``). The table gives the mean per category and over the solid
and the thin categories (those filling less than 10 % of their ball, as ``vae_report``). Default
checkpoint: the bundled completion VAE (``lvs6d/model/weights/tiny_shape.pt``). With a pool-trained
VAE (``lvs6d shape-pool``, catalogue seed 1) every instance of a default render is unseen.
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
    p.add_argument("dataset", type=Path)
    p.add_argument("--checkpoint", default=None)
    p.add_argument("--level", type=float, default=None, help="iso-level (logit; default: the checkpoint's)")
    p.add_argument("--seed", type=int, default=77)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--json", type=Path, default=None)
    a = p.parse_args()
    import torch

    from lvs6d.dataset.files import load_objects
    from lvs6d.loaders.shape_dataset import ShapeSampleDataset, shape_sample_paths
    from lvs6d.model.io.bundled import build_bundled
    from lvs6d.model.io.checkpoint import load_vae
    from lvs6d.model.report.vae_report import N_UNIFORM, THIN_FRACTION
    from lvs6d.shapes.partial import PartialViews

    torch.set_num_threads(a.threads)
    ckpt = a.checkpoint or str(build_bundled("shape"))
    vae, cfg, _ = load_vae(ckpt)
    level = float(cfg.mesh_iso_logit) if a.level is None else a.level
    paths = shape_sample_paths(a.dataset)
    objects = load_objects(a.dataset)
    t0 = time.perf_counter()
    rows: dict[str, dict[str, list[float]]] = {}
    for mode, fraction in (("whole", 0.0), ("view", 1.0)):
        ds = ShapeSampleDataset(paths, seed=a.seed, n_surface=cfg.vae.n_surface, n_query=2 * N_UNIFORM,
                                partial=PartialViews(fraction, cfg.vae.partial_margin))
        with torch.no_grad():
            for i in range(len(ds)):
                x = ds[i]
                logits = vae(x["surface_points"][None], x["query_points"][None, :N_UNIFORM])["logits"][0]
                truth = x["occupancy"][:N_UNIFORM] > 0.5
                pred = logits > level
                iou = float((pred & truth).sum()) / max(1.0, float((pred | truth).sum()))
                info = objects.get(int(x["obj_id"]))
                r = rows.setdefault(info.category if info else "?", {"whole": [], "view": [], "occupied": []})
                r[mode].append(iou)
                if mode == "whole":
                    r["occupied"].append(float(truth.float().mean()))
    seconds = time.perf_counter() - t0
    table = []
    for cat, r in sorted(rows.items(), key=lambda kv: np.mean(kv[1]["occupied"])):
        table.append({"category": cat, "n": len(r["whole"]), "occupied_fraction": float(np.mean(r["occupied"])),
                      "thin": bool(np.mean(r["occupied"]) < THIN_FRACTION),
                      "iou_whole": float(np.mean(r["whole"])), "iou_view": float(np.mean(r["view"]))})
    summary = {}
    for label, thin in (("solid", False), ("thin", True), ("all", None)):
        sel = [t for t in table if thin is None or t["thin"] == thin]
        summary[label] = {k: float(np.mean([t[k] for t in sel])) if sel else None for k in ("iou_whole", "iou_view")}
    print("| category | shapes | occupied | IoU whole surface | IoU single view |\n|---|---|---|---|---|")
    for t in table:
        print(f"| {t['category']}{' (thin)' if t['thin'] else ''} | {t['n']} | {t['occupied_fraction']:.3f} | "
              f"{t['iou_whole']:.3f} | {t['iou_view']:.3f} |")
    for label, v in summary.items():
        print(f"| **{label}** | | | {v['iou_whole']:.3f} | {v['iou_view']:.3f} |")
    print(f"\n{len(paths)} shapes of {a.dataset}, level {level:g}, {ckpt}; {seconds:.0f} s")
    if a.json:
        a.json.write_text(json.dumps({"checkpoint": str(ckpt), "dataset": str(a.dataset), "level": level,
                                      "seconds": seconds, "categories": table, "summary": summary}, indent=2) + "\n")


if __name__ == "__main__":
    main()
