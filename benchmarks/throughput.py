"""Throughput of a render run: local pools of 1 and 2 workers and Ray with 2; pairs/s, speed-up.

A fixed workload (default 100 scenes x 2 pairs at 960 x 600, scenes/small.yaml otherwise, one
instance per category) is rendered into a fresh folder once per row, timed from the first
scene handed out to the last one written (the dataset-level files and worker start-up are
inside the timing: that is what a user pays). A warm-up run first fills the stable-pose disk
cache, so no row pays that analysis and the rows compare rendering alone.

Rows: ``local 1`` is a pool of one worker process pinned to one core (the baseline: the same
per-worker share of the machine as in the other rows), ``local 2`` two workers pinned to a core
each, ``ray 2`` two Ray tasks at
a time on a local Ray instance (its start-up inside the timing), ``inline`` the default
``--workers 1`` (in this process, not pinned: its rasteriser and PNG threads use every core).
Each row checks that its dataset equals the first one, byte for byte (timings and dates aside).

Speed-up = rate / rate(local 1); efficiency = speed-up / workers. Prints a table and writes
benchmarks/results/throughput.json with the load average, since other jobs take cores away.

    python benchmarks/throughput.py [--scenes 100] [--frames 2] [--resolution 960x600] [--rows local1 local2 ray2 inline]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from lvs6d.commands.render import resolution_overrides
from lvs6d.config import build_config
from lvs6d.dataset.digest import dataset_digest
from lvs6d.executors import build_executor
from lvs6d.pipeline import RunParts, render_dataset

ROOT = Path(__file__).resolve().parents[1]


ROWS = {"local1": ("local", 1), "local2": ("local", 2), "ray2": ("ray", 2), "inline": ("inline", 1)}


def _executor(kind: str, workers: int):
    from lvs6d.executors import InlineExecutor, LocalExecutor
    if kind == "inline":
        return InlineExecutor()
    if kind == "local":
        # A pool even for 1 worker, on ``workers`` cores: each worker gets one core in every
        # row, so the rows differ only in how many workers there are (strong scaling).
        return LocalExecutor(workers=workers, cores=sorted(os.sched_getaffinity(0))[:workers])
    return build_executor("ray", workers=workers)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=100)
    ap.add_argument("--frames", type=int, default=2)
    ap.add_argument("--resolution", default="960x600")
    ap.add_argument("--rows", nargs="+", default=["local1", "local2", "ray2"], choices=list(ROWS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "throughput.json"))
    a = ap.parse_args()

    over = {"scene": {"frames_per_scene": a.frames}, "objects": {"instances_per_category": 1},
            "render": {"renderer": "pyrender"}}
    base = build_config(str(ROOT / "scenes" / "small.yaml"), over)
    over["camera"] = resolution_overrides(a.resolution, base.camera)
    cfg = build_config(str(ROOT / "scenes" / "small.yaml"), over)

    rows, ref = [], None
    with tempfile.TemporaryDirectory() as tmp:
        render_dataset(Path(tmp) / "warm-up", cfg, a.seed, a.scenes, parts=RunParts(executor=_executor("local", 2)))
        for name in a.rows:
            kind, n = ROWS[name]
            out = Path(tmp) / name
            t0 = time.perf_counter()
            rep = render_dataset(out, cfg, a.seed, a.scenes, parts=RunParts(executor=_executor(kind, n)))
            wall = time.perf_counter() - t0
            d = dataset_digest(out)
            ref = ref or d
            rows.append({"row": name, "executor": kind, "workers": n, "pairs": rep.pairs,
                         "wall_s": round(wall, 3), "pairs_per_s": round(rep.pairs / wall, 4),
                         "same_bytes_as_first": d == ref,
                         "stage_s": {k: round(v, 3) for k, v in rep.stage_s.items()}})
    base_rate = next((r["pairs_per_s"] for r in rows if r["row"] == "local1"), rows[0]["pairs_per_s"])
    for r in rows:
        r["speedup"] = round(r["pairs_per_s"] / base_rate, 3)
        r["efficiency"] = round(r["speedup"] / r["workers"], 3)

    print(f"workload: {a.scenes} scenes x {a.frames} pairs at {a.resolution} "
          f"({os.cpu_count()} cores, load {os.getloadavg()[0]:.2f})")
    print(f"{'row':>8}{'workers':>8}{'pairs':>7}{'wall s':>9}{'pairs/s':>9}{'speed-up':>10}{'effic.':>8}  same bytes")
    for r in rows:
        print(f"{r['row']:>8}{r['workers']:>8}{r['pairs']:>7}{r['wall_s']:>9.2f}{r['pairs_per_s']:>9.3f}"
              f"{r['speedup']:>10.2f}{r['efficiency']:>8.0%}  {r['same_bytes_as_first']}")
    result = {"workload": {"scenes": a.scenes, "frames_per_scene": a.frames, "resolution": a.resolution,
                           "config": "scenes/small.yaml", "seed": a.seed},
              "machine": {"cpus": os.cpu_count(), "loadavg": os.getloadavg(), "python": platform.python_version()},
              "rows": rows}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(result, indent=2))
    print(f"wrote {a.out}")
    return 0 if all(r["same_bytes_as_first"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
