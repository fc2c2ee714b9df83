"""Closed-set naming: the box classifier on the frozen EfficientNet-Lite0, accuracy on unseen instances.

Fits :class:`lvs6d.model.nets.classifier.BoxClassifier`'s head on the training split's objects
(projected bounding-sphere boxes, >= 200 visible pixels) and reports its top-1 accuracy on the
test split (unseen instances of the same categories) on the true boxes and on jittered ones
(a detector's), against the most frequent category's share, and for a head with box deltas the
box centre error before and after them. ``--mode roi`` is the earlier classifier (block 10 of the
whole image), ``crop`` the default one. Prints a table and writes
benchmarks/results/box_classifier_<mode>.json.

    python benchmarks/box_classifier.py --dataset DIR [--mode crop] [--epochs 30] [--threads 1]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", required=True, help="a dataset with train and test splits")
    p.add_argument("--mode", default="crop", choices=("crop", "roi"))
    p.add_argument("--input-hw", default="300x480")
    p.add_argument("--copies", type=int, default=3)
    p.add_argument("--epochs", type=int, default=30)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", default="")
    a = p.parse_args()
    out = a.out or str(Path(__file__).parent / "results" / f"box_classifier_{a.mode}.json")
    torch.set_num_threads(a.threads)
    from lvs6d.commands.config_args import parse_size
    from lvs6d.model.train.classifier_train import DEFAULT_ARCH, ROI_ARCH, ClassifierTraining, train_box_classifier

    t0 = time.time()
    training = ClassifierTraining(epochs=a.epochs, input_hw=parse_size(a.input_hw), copies=a.copies)
    r = train_box_classifier(a.dataset, training=training, arch=DEFAULT_ARCH if a.mode == "crop" else ROI_ARCH)
    row = {"mode": a.mode, "test_accuracy": r.accuracy, "test_accuracy_jittered": r.accuracy_jittered,
           "majority_share": r.majority, "box_centre_error_before_radii": r.centre_error_before,
           "box_centre_error_after_radii": r.centre_error_after, "train_objects": r.n_train,
           "test_objects": r.n_test, "categories": len(r.category_names), "epochs": a.epochs, "copies": a.copies,
           "input_hw": a.input_hw, "seconds": time.time() - t0}
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_text(json.dumps({"dataset": a.dataset, "row": row}, indent=2) + "\n")
    print("| quantity | value |\n|---|---|")
    for k, v in row.items():
        print(f"| {k} | {v:.3f} |" if isinstance(v, float) else f"| {k} | {v} |")
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
