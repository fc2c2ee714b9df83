"""Seconds per stereo pair on the raster backend, split by stage, and peak memory.

Renders scenes of exactly N objects (default 8) with full ground truth for both views at
1920 x 1200 and 960 x 600 and writes them, timing each stage: sampling, RGB (pyrender),
ground truth (the shared geometry pass), writing (PNG + JSON). With ``--repeats N`` each
resolution is run N times in a row (fresh renderer each) and the table shows the median and
the minimum per stage: on a shared machine single runs vary by tens of per cent. Prints a
table and writes benchmarks/results/render_raster.json (with the load average). The writer
encodes PNGs in its threads while the next pair renders, so that work shows partly in the
next pair's RGB and ground-truth times: compare totals. "CPU-s" is the process's CPU time
per pair (all threads), which other jobs on a shared machine disturb much less than wall time.

    python benchmarks/render_raster.py [--scenes 3] [--frames 2] [--objects 8] [--gl auto] [--repeats 1]
        [--resolutions 960x600 1920x1200]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

from lvs6d.catalogue import build_catalogue
from lvs6d.commands.render import resolution_overrides
from lvs6d.config import build_config
from lvs6d.pipeline import render_scene
from lvs6d.render import build_renderer
from lvs6d.render.groundtruth import build_groundtruth_pass


def thread_cpu_s() -> dict[str, float]:
    """CPU-seconds (user + sys) of this process's live threads, summed by kind: "main" (Python:
    sampling, numpy, the GL calls and their read-backs), "llvmpipe" (Mesa's rasteriser threads)
    and "other". Linux only ({} elsewhere)."""
    tick = os.sysconf("SC_CLK_TCK")
    out: dict[str, float] = {}
    try:
        tasks = os.listdir("/proc/self/task")
    except OSError:
        return out
    for tid in tasks:
        try:
            with open(f"/proc/self/task/{tid}/comm") as f:
                name = f.read().strip()
            with open(f"/proc/self/task/{tid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:       # the thread ended meanwhile
            continue
        kind = "main" if int(tid) == os.getpid() else "llvmpipe" if name.startswith("llvmpipe") else "other"
        out[kind] = out.get(kind, 0.0) + (int(fields[11]) + int(fields[12])) / tick
    return out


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
    with tempfile.TemporaryDirectory() as tmp, tempfile.TemporaryDirectory() as warm:
        # Warm-up scene (GL start-up, shader compilation, first mesh generation) not counted;
        # in its own folder, so that it does not make the first measured scene "already done".
        render_scene(Path(warm), cfg, 1000, 0, catalogue, renderer, gt_pass.frame)
        cpu0, threads0 = time.process_time(), thread_cpu_s()
        for i in range(args.scenes):
            t = render_scene(Path(tmp), cfg, 0, i, catalogue, renderer, gt_pass.frame)
            if "sampling" not in t:
                raise RuntimeError(f"scene {i} was not rendered ({t}): the benchmark's folder is not fresh")
            n = len(json.loads((Path(tmp) / "train" / f"{i:06d}" / "scene_gt.json").read_text())["0"])
            for k, v in t.items():
                totals[k] = totals.get(k, 0.0) + v
            pairs += args.frames
            objects += n * args.frames
        cpu_s = time.process_time() - cpu0
        threads1 = thread_cpu_s()
    renderer.close()
    gt_pass.close()
    per_pair = {k: v / pairs for k, v in totals.items()}
    per_pair["cpu"] = cpu_s / pairs     # CPU-s of this process, all threads (encoders included)
    # Where the CPU goes: the live threads' share; the PNG encoders (the writer's pool, whose
    # threads end with each scene) and any other ended thread are the rest of the total.
    live = {k: (threads1.get(k, 0.0) - threads0.get(k, 0.0)) / pairs for k in ("main", "llvmpipe", "other")}
    cpu_split = dict(live, encoders=max(0.0, per_pair["cpu"] - sum(live.values())))
    return {"resolution": resolution, "pairs": pairs, "objects_per_pair": objects / pairs,
            "s_per_pair": per_pair, "cpu_s_per_pair_by_thread": cpu_split,
            "gt_s_per_object_per_view": totals["ground_truth"] / (2 * objects),
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", type=int, default=3)
    p.add_argument("--frames", type=int, default=2)
    p.add_argument("--objects", type=int, default=8)
    p.add_argument("--gl", default="auto")
    p.add_argument("--repeats", type=int, default=1, help="runs per resolution (median, min)")
    p.add_argument("--resolutions", nargs="+", default=["960x600", "1920x1200"])
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "render_raster.json"))
    args = p.parse_args()
    load_before = os.getloadavg()
    rows = []
    for res in args.resolutions:
        runs = [bench(res, args) for _ in range(max(1, args.repeats))]
        stages = runs[0]["s_per_pair"]
        rows.append(dict(runs[0], runs=len(runs),
                         s_per_pair={k: float(np.median([r["s_per_pair"][k] for r in runs])) for k in stages},
                         s_per_pair_min={k: min(r["s_per_pair"][k] for r in runs) for k in stages},
                         s_per_pair_runs=[r["s_per_pair"] for r in runs],
                         gt_s_per_object_per_view=float(np.median([r["gt_s_per_object_per_view"] for r in runs])),
                         cpu_s_per_pair_by_thread={k: float(np.median([r["cpu_s_per_pair_by_thread"][k] for r in runs]))
                                                   for k in runs[0]["cpu_s_per_pair_by_thread"]},
                         peak_rss_mb=max(r["peak_rss_mb"] for r in runs)))
    from rich.console import Console
    from rich.table import Table
    t = Table(title=f"raster backend, {args.objects} objects, s per stereo pair (both views), "
                    f"median (min) of {max(1, args.repeats)} run(s)")
    for c in ("resolution", "sampling", "rgb", "ground truth", "writing", "total", "CPU-s", "GT s/obj/view",
              "peak RSS MB"):
        t.add_column(c, justify="right")
    for r in rows:
        s, m = r["s_per_pair"], r["s_per_pair_min"]
        t.add_row(r["resolution"], *(f"{s[k]:.3f} ({m[k]:.3f})"
                                     for k in ("sampling", "rgb", "ground_truth", "writing", "total", "cpu")),
                  f"{r['gt_s_per_object_per_view']:.4f}", f"{r['peak_rss_mb']:.0f}")
    Console(width=180).print(t)
    t = Table(title="CPU-s per pair by thread (median): main = Python, numpy and GL calls; llvmpipe = Mesa's "
                    "rasteriser; encoders = the PNG writer's threads")
    for c in ("resolution", "main", "llvmpipe", "encoders", "other", "total"):
        t.add_column(c, justify="right")
    for r in rows:
        c = r["cpu_s_per_pair_by_thread"]
        t.add_row(r["resolution"], *(f"{c[k]:.3f}" for k in ("main", "llvmpipe", "encoders", "other")),
                  f"{sum(c.values()):.3f}")
    Console(width=180).print(t)
    print(f"load average (1 min) before {load_before[0]:.2f}, after {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    out = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                       "loadavg_1_5_15_before": load_before, "loadavg_1_5_15_after": os.getloadavg()},
           "args": vars(args), "results": rows, "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
