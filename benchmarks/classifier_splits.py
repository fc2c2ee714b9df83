"""Naming accuracy of box-classifier checkpoints on the objects of existing splits.

For each checkpoint (default: the bundled ``tiny_classifier.pt``) and each ``DATASET:SPLIT``,
:func:`lvs6d.model.train.classifier_train.split_accuracy`: top-1 accuracy on the objects' true
sphere boxes (>= 200 visible pixels) and on one jittered box each (a detector's misplacement),
the box centre error before and after the head's correction (projected radii), and the most
frequent confusions. The dataset's category ids must be the checkpoint's (the procedural
catalogue's). Prints a table and writes benchmarks/results/classifier_splits.json.

    python benchmarks/classifier_splits.py --split D1:test --split D2:test [--checkpoint C ...]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", action="append", default=[], help="classifier checkpoint (repeatable; "
                   "default: the bundled one)")
    p.add_argument("--split", action="append", required=True, metavar="DATASET:SPLIT", help="repeatable")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "classifier_splits.json"))
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    from lvs6d.model.io.bundled import bundled_checkpoint
    from lvs6d.model.io.checkpoint import load_classifier
    from lvs6d.model.train.classifier_train import split_accuracy

    ckpts = a.checkpoint or [str(bundled_checkpoint("classifier"))]
    rows = []
    for ck in ckpts:
        model, cfg, state = load_classifier(ck)
        names = state["extra"]["category_names"]
        for spec in a.split:
            ds, _, split = spec.rpartition(":")
            t0 = time.time()
            m = split_accuracy(model, ds, split, tuple(cfg["input_hw"]))
            top = sorted(m.pop("confusions").items(), key=lambda kv: -kv[1])[:5]
            rows.append(dict(checkpoint=ck, dataset=ds, split=split, seconds=time.time() - t0,
                             confusions=[f"{names[t]}->{names[n]} {c}" for (t, n), c in top], **m))
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps({"rows": rows}, indent=2) + "\n")
    print("| checkpoint | split | objects | accuracy (true boxes) | accuracy (jittered) "
          "| centre error before / after | most confused |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        ce = (f"{r['centre_error_before']:.3f} / {r['centre_error_after']:.3f}"
              if r.get("centre_error_after") is not None else "-")
        print(f"| {Path(r['checkpoint']).name} | {Path(r['dataset']).name}:{r['split']} | {r['n']} | "
              f"{r['accuracy']:.3f} | {r['accuracy_jittered']:.3f} | {ce} | {'; '.join(r['confusions'][:3])} |")
    print(f"\nwrote {a.out}")


if __name__ == "__main__":
    main()
