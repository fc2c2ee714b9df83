"""``lvs6d predict`` with the bundled model on one stereo pair: wall seconds per stage and peak memory.

    python benchmarks/predict_speed.py [--repeat 3] [--threads 2] [--sizes 960x600 1920x1200]
        [--dataset DIR] [--out benchmarks/results/predict_speed.json]

Per size, a fresh process renders (or takes from ``--dataset``, resized) one pair of the default
scene (pyrender, seed 20261224), loads the bundled detector and box classifier as ``lvs6d
predict`` does, predicts once to warm up and then ``--repeat`` times, and reports the median
wall seconds of each stage of :func:`lvs6d.model.infer.predict.predict_pair` (network, then the
post-processing stages duplicates, meshes, box_refine, depth, refine, free_space, segments, complete, naming,
box_fit), the whole call, the start-up (imports and loading), the objects found and the
process's peak resident memory. ``--device cuda`` runs it
on a GPU where there is one.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
STAGES = ("network", "duplicates", "meshes", "box_refine", "depth", "refine", "free_space", "segments", "complete", "naming",
          "box_fit")


def _pair(size: str, dataset: str | None, tmp: Path):
    """(left, right, K, baseline) of one pair at ``size`` ("WxH")."""
    import numpy as np

    from lvs6d.cli import main
    from lvs6d.dataset import files as F
    from lvs6d.loaders.resize import resize_image, resize_K

    w, h = (int(v) for v in size.split("x"))
    if dataset is None:
        dataset = str(tmp / "ds")
        assert main(["render", "--out", dataset, "--scenes", "1", "--frames-per-scene", "1", "--renderer", "pyrender",
                     "--resolution", size, "--seed", "20261224", "--quiet"]) == 0
    root = Path(dataset) / "train" / "000000"
    K = np.asarray(F.load_scene_camera(root)[0].cam_K, float).reshape(3, 3)
    left, right = F.load_rgb(root, 0, "left"), F.load_rgb(root, 0, "right")
    H, W = left.shape[:2]
    if (H, W) != (h, w):
        K = resize_K(K, (H, W), (h, w))
        left, right = resize_image(left, (h, w)), resize_image(right, (h, w))
    return left, right, K, F.load_camera_stereo(dataset).baseline_m


def child(a) -> dict:
    """One size in this process (run by :func:`main` in a fresh one)."""
    t0 = time.perf_counter()
    import torch

    torch.set_num_threads(a.threads)
    try:
        from lvs6d.model.infer.naming import ClassifierNamer
        from lvs6d.model.infer.postprocess_config import PostprocessConfig
        from lvs6d.model.infer.predict import PredictOptions, StereoPair, predict_pair
        from lvs6d.model.io.bundled import build_bundled, bundled_checkpoint
        from lvs6d.model.io.checkpoint import load_classifier, load_unipr
    except ModuleNotFoundError:   # an lvs6d before the model package by role (a baseline run)
        from lvs6d.model.bundled import build_bundled, bundled_checkpoint
        from lvs6d.model.checkpoint import load_classifier, load_unipr
        from lvs6d.model.classifier import ClassifierNamer
        from lvs6d.model.predict import PredictOptions, StereoPair, predict_pair
        PostprocessConfig = None

    with tempfile.TemporaryDirectory() as tmp:
        left, right, K, baseline = _pair(a.size, a.dataset, Path(tmp))
    t_load = time.perf_counter()
    model, cfg, state = load_unipr(build_bundled("detector"))
    model.to(a.device)
    cls, cls_cfg, cls_state = load_classifier(str(bundled_checkpoint("classifier")))
    namer = ClassifierNamer(cls, cls_state["extra"]["category_names"], cls_cfg["input_hw"], device=a.device,
                            extent_prior=cls_state["extra"].get("extent_prior"))
    # what `lvs6d predict` runs by default: stereo refinement, the head's box correction, the box fit
    if PostprocessConfig is not None:
        extra = {} if a.focus_margin is None else {"stereo_focus_margin": a.focus_margin}
        completer = None   # the bundled shape-completion model, where this lvs6d ships one
        if "completer" in {f.name for f in dataclasses.fields(PredictOptions)} and bundled_checkpoint("shape"):
            from lvs6d.model.infer.complete import build_completer

            completer = build_completer(bundled_checkpoint("shape"), a.device)
        kw = {"completer": completer} if completer is not None else {}
        options = PredictOptions(namer=namer, device=a.device, **kw,
                                 postprocess=PostprocessConfig(stereo_max_width_px=a.stereo_max_width, **extra))
    else:
        wanted = dict(namer=namer, device=a.device, refine="stereo", box_refine=True, box_fit="plane",
                      stereo_max_width_px=a.stereo_max_width)
        known = {f.name for f in dataclasses.fields(PredictOptions)}   # an older lvs6d has fewer
        options = PredictOptions(**{k: v for k, v in wanted.items() if k in known})
    startup = time.perf_counter() - t_load
    pair = StereoPair(left, right, K, baseline)
    predict_pair(model, cfg, pair, options, extra=state["extra"])          # warm-up
    runs = []
    for _ in range(a.repeat):
        timings: dict[str, float] = {}
        t = time.perf_counter()
        try:
            objects = predict_pair(model, cfg, pair, options, extra=state["extra"], timings=timings)
        except TypeError:   # an lvs6d without per-stage timings: the total only
            objects = predict_pair(model, cfg, pair, options, extra=state["extra"])
        timings["total"] = time.perf_counter() - t
        runs.append(timings)
    med = {k: statistics.median(r.get(k, 0.0) for r in runs) for k in (*STAGES, "total")}
    return {"size": a.size, "threads": a.threads, "device": a.device, "repeat": a.repeat,
            "stereo_max_width": a.stereo_max_width, "focus_margin": a.focus_margin, "stages_s": med,
            "startup_s": startup, "process_s": time.perf_counter() - t0, "objects": len(objects),
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "cpu_count": os.cpu_count()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--device", default="cpu")
    p.add_argument("--stereo-max-width", type=int, default=0, help="predict --stereo-max-width")
    p.add_argument("--focus-margin", type=float, default=None,
                   help="--set postprocess.stereo_focus_margin (default: the pipeline's; 0: the whole depth range)")
    p.add_argument("--sizes", nargs="*", default=["960x600", "1920x1200"])
    p.add_argument("--dataset", default=None, help="take the pair from this dataset (train/000000, image 0)")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "predict_speed.json"))
    p.add_argument("--size", help=argparse.SUPPRESS)                       # the child's one size
    a = p.parse_args()
    if a.size:
        print(json.dumps(child(a)))
        return
    rows = []
    for size in a.sizes:
        cmd = [sys.executable, __file__, "--size", size, "--repeat", str(a.repeat), "--threads", str(a.threads),
               "--device", a.device, "--stereo-max-width", str(a.stereo_max_width)] + \
            (["--dataset", a.dataset] if a.dataset else []) + \
            (["--focus-margin", str(a.focus_margin)] if a.focus_margin is not None else [])
        res = subprocess.run(cmd, capture_output=True, text=True, check=True,
                             env={**os.environ, "PYTHONPATH": str(ROOT)})
        rows.append(json.loads(res.stdout.strip().splitlines()[-1]))
    head = f"{'size':>10} {'objects':>7} " + " ".join(f"{s:>10}" for s in (*STAGES, "total")) + \
        f" {'start-up':>9} {'peak MB':>8}"
    focus = "the pipeline's default" if a.focus_margin is None else a.focus_margin
    print(f"bundled model, {a.threads} threads, {a.device}, --stereo-max-width {a.stereo_max_width}, focus margin {focus}, "
          f"median of {a.repeat} (seconds)")
    print(head)
    for r in rows:
        print(f"{r['size']:>10} {r['objects']:7d} " + " ".join(f"{r['stages_s'][s]:10.3f}" for s in (*STAGES, "total"))
              + f" {r['startup_s']:9.2f} {r['peak_rss_mb']:8.0f}")
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps({"rows": rows}, indent=1) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
