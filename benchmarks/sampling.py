"""Seconds to sample one scene (objects, resting poses, placement, rig poses), no rendering.

Cold: an empty stable-pose disk cache and a fresh catalogue, so every object's mesh is
generated and its stable poses computed on first use. Disk: a fresh catalogue and an empty
in-process cache, but the stable poses on disk (what a new worker process of a later run, or
a second worker of the same run, pays). Warm: the same objects again in the same process.
Prints a table and writes benchmarks/results/sampling.json.

    python benchmarks/sampling.py [--scenes 20]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from lvs6d.catalogue import build_catalogue
from lvs6d.config import build_config
from lvs6d.scene.sampler import sample_scene


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", type=int, default=20)
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "sampling.json"))
    a = p.parse_args()
    os.environ["LVS6D_CACHE_DIR"] = tempfile.mkdtemp(prefix="lvs6d-bench-cache-")  # empty
    from lvs6d.scene.placement import _stable_poses_cached
    cfg = build_config(None)
    rows = {}
    for phase in ("cold", "disk", "warm"):
        if phase != "warm":
            cat = build_catalogue(cfg.objects)
            _stable_poses_cached.cache_clear()
        times, stages, n_obj, dropped = [], {}, [], 0
        for i in range(a.scenes):
            t = time.perf_counter()
            s = sample_scene(cfg, cat, 0, i)
            times.append(time.perf_counter() - t)
            for k, v in s.info["timings"].items():
                stages.setdefault(k, []).append(v)
            n_obj.append(len(s.objects))
            dropped += s.dropped
        rows[phase] = {"s_per_scene_mean": float(np.mean(times)), "s_per_scene_median": float(np.median(times)),
                       "s_per_scene_max": float(np.max(times)),
                       "stages_mean_s": {k: float(np.mean(v)) for k, v in stages.items()},
                       "objects_mean": float(np.mean(n_obj)), "dropped_total": dropped}
    from rich.console import Console
    from rich.table import Table
    t = Table(title=f"scene sampling, {a.scenes} scenes, 3-12 objects, {cfg.scene.frames_per_scene} frames")
    for c in ("phase", "mean s", "median s", "max s", "assets s", "placement s", "cameras s", "objects", "dropped"):
        t.add_column(c, justify="right")
    for ph, r in rows.items():
        st = r["stages_mean_s"]
        t.add_row(ph, f"{r['s_per_scene_mean']:.3f}", f"{r['s_per_scene_median']:.3f}", f"{r['s_per_scene_max']:.3f}",
                  f"{st['load_assets_s']:.3f}", f"{st['placement_s']:.3f}", f"{st['cameras_s']:.4f}",
                  f"{r['objects_mean']:.1f}", str(r["dropped_total"]))
    Console(width=160).print(t)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps({"args": vars(a), "results": rows}, indent=2) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
