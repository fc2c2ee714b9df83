"""Seconds per stereo pair on the raster backend, split by stage, and peak memory.

Renders scenes of exactly N objects (default 8) with full ground truth for both views at
1920 x 1200 and 960 x 600 and writes them, timing each stage: sampling, RGB (pyrender),
ground truth (the shared geometry pass), writing (PNG + JSON). Prints a table and writes
benchmarks/results/render_raster.json.

    python benchmarks/render_raster.py [--scenes 3] [--frames 2] [--objects 8] [--gl auto]
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import tempfile
import time
from pathlib import Path

from lvs6d.catalogue import build_catalogue
from lvs6d.commands.render import resolution_overrides
from lvs6d.config import build_config
from lvs6d.pipeline import render_scene
from lvs6d.render import build_renderer
from lvs6d.render.groundtruth import build_groundtruth_pass


def bench(resolution: str, args) -> dict:
    base = build_config(None)
    over = {"camera": resolution_overrides(resolution, base.camera),
            "scene": {"objects_min": args.objects, "objects_max": args.objects,
                      "frames_per_scene": args.frames},
            "render": {"renderer": "pyrender", "gl": args.gl}}
    cfg = build_config(None, over)
    catalogue = build_catalogue(cfg.objects)
    renderer = build_renderer(cfg.render, cfg.camera)
    gt_pass = build_groundtruth_pass(cfg.render, cfg.camera)
    totals: dict[str, float] = {}
    pairs = objects = 0
    with tempfile.TemporaryDirectory() as tmp:
        # Warm-up scene (GL start-up, shader compilation, first mesh generation) not counted.
        render_scene(Path(tmp), cfg, 1000, 0, catalogue, renderer, gt_pass.frame)
        for i in range(args.scenes):
            t = render_scene(Path(tmp), cfg, 0, i, catalogue, renderer, gt_pass.frame)
            n = len(json.loads((Path(tmp) / "train" / f"{i:06d}" / "scene_gt.json").read_text())["0"])
            for k, v in t.items():
                totals[k] = totals.get(k, 0.0) + v
            pairs += args.frames
            objects += n * args.frames
    renderer.close()
    gt_pass.close()
    per_pair = {k: v / pairs for k, v in totals.items()}
    return {"resolution": resolution, "pairs": pairs, "objects_per_pair": objects / pairs,
            "s_per_pair": per_pair,
            "gt_s_per_object_per_view": totals["ground_truth"] / (2 * objects),
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", type=int, default=3)
    p.add_argument("--frames", type=int, default=2)
    p.add_argument("--objects", type=int, default=8)
    p.add_argument("--gl", default="auto")
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "render_raster.json"))
    args = p.parse_args()
    rows = [bench(r, args) for r in ("960x600", "1920x1200")]
    from rich.console import Console
    from rich.table import Table
    t = Table(title=f"raster backend, {args.objects} objects, s per stereo pair (both views)")
    for c in ("resolution", "sampling", "rgb", "ground truth", "writing", "total", "GT s/obj/view", "peak RSS MB"):
        t.add_column(c, justify="right")
    for r in rows:
        s = r["s_per_pair"]
        t.add_row(r["resolution"], f"{s['sampling']:.3f}", f"{s['rgb']:.3f}", f"{s['ground_truth']:.3f}",
                  f"{s['writing']:.3f}", f"{s['total']:.3f}", f"{r['gt_s_per_object_per_view']:.4f}",
                  f"{r['peak_rss_mb']:.0f}")
    Console(width=160).print(t)
    out = {"machine": {"cpus": __import__("os").cpu_count(), "platform": platform.platform()},
           "args": vars(args), "results": rows, "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
