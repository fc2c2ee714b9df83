"""Seconds per stereo pair with the Blender (Cycles) backend, lvs6d's overhead against the bare
render, and the worker's resident memory over many scenes.

Part 1, speed: for each resolution x samples x denoising setting, one default-config scene
(seed 0, scene 0: 9 objects on a table, the procedural environment) is rendered, with its
ground truth, through the real pipeline (``lvs6d.pipeline.render_scene``: sampling, RGB, ground
truth, PNG + JSON writing) for ``--frames`` stereo pairs, with a fresh worker per setting. The
table splits each pair into

- ``bare``: the time inside ``bpy.ops.render.render`` (Cycles' scene sync, path tracing,
  denoising, its EXR write) summed over both views, what a bare bpy script also spends;
- ``overhead``: everything else of the pair (sampling the scene, building it in Blender,
  the EXR read back, compositing, transfer between the processes, ground truth, writing),
  and its ratio to ``bare`` (the goal: within 10 %); the worker's start (bpy import, once per
  ``blender_restart_every`` scenes) is listed on its own;
- ``cpu``: Cycles' CPU seconds (all threads) per pair, which varies less than the wall time on
  a shared machine.

Part 2, memory: ``--memory-scenes`` tiny scenes (96 x 60, 1 sample) through one renderer
restarted every ``--restart-every`` scenes, and through one never restarted; the worker's
resident memory (VmRSS) after each scene.

Prints tables and writes benchmarks/results/render_blender.json (with the load average).

    python benchmarks/render_blender.py [--resolutions 1920x1200 960x600] [--samples 16 32]
        [--denoise off on] [--frames 1] [--threads 0] [--device auto] [--memory-scenes 30]
        [--restart-every 10] [--skip-speed] [--skip-memory] [--append]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from lvs6d.catalogue import build_catalogue
from lvs6d.commands.render import resolution_overrides
from lvs6d.config import build_config
from lvs6d.pipeline import render_scene
from lvs6d.render.blender_backend import build_blender_renderer
from lvs6d.render.groundtruth import build_groundtruth_pass


def _config(resolution: str, render: dict, frames: int):
    base = build_config(None)
    over = {"camera": resolution_overrides(resolution, base.camera), "scene": {"frames_per_scene": frames},
            "render": {"renderer": "blender", "blender": render}}
    return build_config(None, over)


def bench_speed(resolution: str, samples: int, denoise: bool, args) -> dict:
    cfg = _config(resolution, {"samples": samples, "denoise": denoise, "threads": args.threads,
                               "device": args.device}, args.frames)
    catalogue = build_catalogue(cfg.objects)
    gt_pass = build_groundtruth_pass(cfg.render, cfg.camera)
    renderer = build_blender_renderer(cfg.render, cfg.camera)
    with tempfile.TemporaryDirectory() as tmp:
        # The worker starts (bpy import, device set-up) before the clock: once per K scenes.
        t0 = time.perf_counter()
        renderer._ensure_worker()
        start_s = time.perf_counter() - t0
        t = render_scene(Path(tmp), cfg, 0, 0, catalogue, renderer, gt_pass.frame)
    device = renderer.device
    rt = dict(renderer.timings_s)
    renderer.close()
    gt_pass.close()
    pairs = cfg.scene.frames_per_scene
    total, bare = t["total"] / pairs, rt["render"] / pairs
    return {"resolution": resolution, "samples": samples, "denoise": denoise, "device": device,
            "threads": args.threads, "pairs": pairs, "worker_start_s": start_s,
            "s_per_pair": {"total": total, "bare_render": bare, "overhead": total - bare,
                           "sampling": t["sampling"] / pairs, "rgb_stage": t["rgb"] / pairs,
                           "blender_build": rt["build"] / pairs, "exr_read": rt["read"] / pairs,
                           "composite": rt["composite"] / pairs,
                           "transfer": (rt["request"] - rt["render"] - rt["read"] - rt["composite"]) / pairs,
                           "ground_truth": t["ground_truth"] / pairs, "writing": t["writing"] / pairs,
                           "cycles_cpu": rt["render_cpu"] / pairs},
            "overhead_fraction": (total - bare) / bare}


def bench_memory(n_scenes: int, restart_every: int, args) -> dict:
    """Worker RSS after each of ``n_scenes`` tiny scenes (96 x 60, 1 sample, one pair each)."""
    cfg = _config("96x60", {"samples": 1, "denoise": False, "threads": args.threads,
                            "blender_restart_every": restart_every, "device": args.device}, 1)
    catalogue = build_catalogue(cfg.objects)
    gt_pass = build_groundtruth_pass(cfg.render, cfg.camera)
    renderer = build_blender_renderer(cfg.render, cfg.camera)
    rss, pids = [], []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(n_scenes):
            render_scene(Path(tmp), cfg, 0, i, catalogue, renderer, gt_pass.frame)
            rss.append(renderer.worker_rss_mb[-1])
            pids.append(renderer.worker_pid)
    seconds = time.perf_counter() - t0
    starts = renderer.worker_starts
    renderer.close()
    gt_pass.close()
    return {"restart_every": restart_every, "scenes": n_scenes, "worker_starts": starts,
            "seconds": seconds, "rss_mb_after_each_scene": rss, "worker_pid_of_each_scene": pids}


def _print_speed(rows: list[dict]) -> None:
    print(f"\nseconds per stereo pair, through the pipeline ({rows[0]['pairs']} pair(s) per setting):")
    print(f"{'resolution':>10} {'spp':>4} {'OIDN':>4} {'device':>6} {'total':>7} {'bare':>7} {'overhd':>7} "
          f"{'ratio':>6} {'build':>6} {'gt':>5} {'write':>5} {'cpu':>7} {'start':>5}")
    for r in rows:
        s = r["s_per_pair"]
        print(f"{r['resolution']:>10} {r['samples']:>4} {'on' if r['denoise'] else 'off':>4} {r['device']:>6} "
              f"{s['total']:7.1f} {s['bare_render']:7.1f} {s['overhead']:7.2f} {100 * r['overhead_fraction']:5.1f}% "
              f"{s['blender_build']:6.2f} {s['ground_truth']:5.2f} {s['writing']:5.2f} {s['cycles_cpu']:7.1f} "
              f"{r['worker_start_s']:5.1f}")


def _print_memory(runs: list[dict]) -> None:
    for m in runs:
        rss = m["rss_mb_after_each_scene"]
        k = m["restart_every"] or len(rss)
        print(f"\nworker RSS (MB) after each of {m['scenes']} scenes, restart every {m['restart_every'] or 'never'} "
              f"({m['worker_starts']} worker start(s), {m['seconds']:.0f} s):")
        print("  " + " ".join(f"{v:.0f}" for v in rss))
        print(f"  first {rss[0]:.0f}, max {max(rss):.0f}, last {rss[-1]:.0f}; max of each run of {k}: "
              + ", ".join(f"{max(rss[i:i + k]):.0f}" for i in range(0, len(rss), k)))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--resolutions", nargs="+", default=["1920x1200", "960x600"])
    p.add_argument("--samples", nargs="+", type=int, default=[16, 32])
    p.add_argument("--denoise", nargs="+", choices=("off", "on"), default=["off", "on"])
    p.add_argument("--frames", type=int, default=1, help="stereo pairs per setting (one scene build)")
    p.add_argument("--threads", type=int, default=0, help="Cycles CPU threads (0: one per core)")
    p.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda", "optix"))
    p.add_argument("--memory-scenes", type=int, default=30)
    p.add_argument("--restart-every", type=int, default=10)
    p.add_argument("--skip-speed", action="store_true")
    p.add_argument("--skip-memory", action="store_true")
    p.add_argument("--append", action="store_true", help="add the speed rows to those already in --out")
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "render_blender.json"))
    args = p.parse_args()
    load_before = os.getloadavg()
    rows, memory = [], []
    if not args.skip_speed:
        for res in args.resolutions:
            for spp in args.samples:
                for den in args.denoise:
                    rows.append(bench_speed(res, spp, den == "on", args))
                    _print_speed(rows[-1:])
        _print_speed(rows)
    if not args.skip_memory:
        memory = [bench_memory(args.memory_scenes, args.restart_every, args),
                  bench_memory(args.memory_scenes, 0, args)]
        _print_memory(memory)
    out = {"speed": rows, "memory": memory, "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                                                        "processor": platform.processor()},
           "loadavg_before": load_before, "loadavg_after": os.getloadavg(),
           "date": time.strftime("%Y-%m-%dT%H:%M:%S")}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    if Path(args.out).exists() and (args.skip_speed or args.skip_memory or args.append):   # keep the rest
        old = json.loads(Path(args.out).read_text())
        out["speed"] = (old.get("speed", []) + out["speed"]) if args.append else (out["speed"] or old.get("speed", []))
        out["memory"] = out["memory"] or old.get("memory", [])
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(f"\nwrote {args.out}; load average before {load_before[0]:.1f}, after {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
