"""How each way of scoring categories agrees with the paper's Easy / Medium / Hard table.

Run: ``python benchmarks/split_agreement.py [--seeds 0] [--steps 300] [--no-bundled]
[--out benchmarks/results/split_agreement.json]``.

On the default procedural catalogue (seed 0, 8 instances per category, the default instance
split: 20 % unseen, split seed 0) it scores the 26 categories

- by shape complexity (``splits.score=complexity``, measurement seed 0),
- by reconstruction difficulty (``splits.score=reconstruction``): the error of a shape VAE on each
  category's unseen instances, Chamfer distance or 1 - IoU (``splits.reconstruction_metric``),
  with the VAE trained in-process on the seen instances (``--steps``, one run per ``--seeds``
  value) and with the bundled ``tiny`` model's VAE (trained on exactly those seen instances,
  4,000 steps),

cuts each into subsets by tertiles and by the default thresholds (0.33 / 0.66) and counts the
categories of the paper's table in its subset (:mod:`lvs6d.splits.paper`: exact on the 5 the
issue names, a guaranteed / expected / best-case count on all 13 shared ones). Time: wall
seconds of the scoring (catalogue generation excluded; the shape samples of the reconstruction
scores counted once per run, in ``samples_s``), on this machine, one torch thread.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from lvs6d.catalogue.procedural import ProceduralCatalogue  # noqa: E402
from lvs6d.config import SplitsConfig  # noqa: E402
from lvs6d.splits.assign import assign_subsets  # noqa: E402
from lvs6d.splits.complexity import score_catalogue  # noqa: E402
from lvs6d.splits.instances import instance_split  # noqa: E402
from lvs6d.splits.paper import N_SHARED, paper_agreement  # noqa: E402
from lvs6d.splits.reconstruction import catalogue_items, score_reconstruction  # noqa: E402


def rows_for(name: str, cats: dict, seconds: float, cfg: SplitsConfig, extra: dict | None = None) -> list[dict]:
    scores = {c: v.score for c, v in cats.items()}
    out = []
    for cut in ("tertiles", "thresholds"):
        subsets = assign_subsets(scores, method=cut, easy_max_score=cfg.easy_max_score,
                                 hard_min_score=cfg.hard_min_score)
        agreement = paper_agreement(subsets)
        out.append({"method": name, "cut": cut, "agreement": agreement.to_json(), "text": agreement.text(),
                    "time_s": round(seconds, 2), "subsets": subsets,
                    "scores": {c: round(s, 4) for c, s in scores.items()},
                    "measures": {c: {k: round(float(x), 4) for k, x in v.measures.items()} for c, v in cats.items()},
                    **(extra or {})})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0", help="comma-separated seeds of the in-process VAE runs")
    ap.add_argument("--steps", type=int, default=None, help="training steps of the in-process VAE")
    ap.add_argument("--no-bundled", action="store_true", help="skip the bundled VAE")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "split_agreement.json"))
    args = ap.parse_args(argv)

    from lvs6d.model.report.split_vae import VAE_STEPS, build_reconstructor

    steps = args.steps or VAE_STEPS
    cfg = SplitsConfig()
    t = time.perf_counter()
    catalogue = ProceduralCatalogue(seed=0, instances_per_category=8)
    keys = catalogue.keys()
    for k in keys:
        catalogue.load(k)
    print(f"catalogue: {len(keys)} models in {time.perf_counter() - t:.1f} s", flush=True)

    rows: list[dict] = []
    t = time.perf_counter()
    rows += rows_for("complexity", score_catalogue(catalogue, seed=0), time.perf_counter() - t, cfg)
    print(f"complexity: {rows[-2]['text']} ({rows[-2]['time_s']} s)", flush=True)

    t = time.perf_counter()
    split = instance_split(keys, unseen_fraction=cfg.unseen_fraction, seed=cfg.seed)
    items = catalogue_items(catalogue, split, seed=0)
    samples_s = time.perf_counter() - t
    print(f"shape samples: {len(items)} in {samples_s:.1f} s", flush=True)
    runs = [(f"reconstruction, VAE trained {steps} steps, seed {s}", build_reconstructor(seed=int(s), steps=steps))
            for s in args.seeds.split(",") if s.strip()]
    if not args.no_bundled:
        runs.append(("reconstruction, bundled tiny VAE", build_reconstructor(seed=0, checkpoint="bundled")))
    for label, rec in runs:
        t = time.perf_counter()
        errors = rec(items)
        seconds = time.perf_counter() - t + samples_s
        info = {k: v for k, v in rec.info.items() if k != "config"}
        for metric in ("chamfer", "iou"):
            rows += rows_for(f"{label}, {metric}", score_reconstruction(errors, metric=metric), seconds, cfg,
                             {"vae": info, "samples_s": round(samples_s, 2)})
            print(f"{label}, {metric}: {rows[-2]['text']} ({rows[-2]['time_s']} s)", flush=True)

    print()
    print(f"| method | cut | paper's 5 named | candidates in their subset (of 21) | agreement (of {N_SHARED}) "
          "| time s |")
    print("|---|---|---:|---:|---|---:|")
    for r in rows:
        a = r["agreement"]
        print(f"| {r['method']} | {r['cut']} | {a['named']}/{a['n_named']} | {a['candidates']}/{a['n_candidates']} "
              f"| {r['text']} | {r['time_s']} |")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"benchmark": "split_agreement", "machine": platform.platform(),
                               "cpu_count": os.cpu_count(), "catalogue": {"seed": 0, "instances_per_category": 8},
                               "splits": {"unseen_fraction": cfg.unseen_fraction, "seed": cfg.seed,
                                          "easy_max_score": cfg.easy_max_score, "hard_min_score": cfg.hard_min_score},
                               "rows": rows}, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
