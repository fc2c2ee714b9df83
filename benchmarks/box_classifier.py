"""Closed-set naming: the box classifier on the frozen EfficientNet-Lite0, accuracy on unseen instances.

Fits :class:`lvs6d.model.classifier.BoxClassifier`'s head on the training split's objects
(projected bounding-sphere boxes, >= 200 visible pixels) and reports its top-1 accuracy on the
test split (unseen instances of the same categories) against the most frequent category's share.
Prints a table and writes benchmarks/results/box_classifier.json.

    python benchmarks/box_classifier.py --dataset DIR [--epochs 60] [--threads 1]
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
    p.add_argument("--epochs", type=int, default=60)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "box_classifier.json"))
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    from lvs6d.model.classifier import train_box_classifier

    t0 = time.time()
    r = train_box_classifier(a.dataset, epochs=a.epochs)
    row = {"test_accuracy": r.accuracy, "majority_share": r.majority, "train_objects": r.n_train,
           "test_objects": r.n_test, "categories": len(r.category_names), "epochs": a.epochs,
           "seconds": time.time() - t0}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps({"dataset": a.dataset, "row": row}, indent=2) + "\n")
    print("| quantity | value |\n|---|---|")
    for k, v in row.items():
        print(f"| {k} | {v:.3f} |" if isinstance(v, float) else f"| {k} | {v} |")
    print(f"\nwrote {a.out}")


if __name__ == "__main__":
    main()
