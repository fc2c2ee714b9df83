"""``lvs6d train-classifier DIR --out RUN/cls``: the closed-set box classifier that names objects
(and, in crop mode, corrects the detector's boxes)."""

from __future__ import annotations

import argparse
from pathlib import Path

from lvs6d.commands.config_args import parse_size
from lvs6d.commands.train_vae import require_model_extra


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train-classifier", help="train the closed-set box classifier (needs the model extra)",
                       description="Fit the category classifier on the frozen EfficientNet-Lite0 features of "
                                   "each object's projected bounding-sphere box in DIR/SPLIT (crop mode: "
                                   "the box cut out and resized; also jittered boxes, with the corrections "
                                   "that move them back); writes OUT/checkpoint.pt (for lvs6d predict "
                                   "--classifier) and prints the accuracy on DIR/TEST_SPLIT when that split "
                                   "exists.")
    p.add_argument("dir", help="dataset folder")
    p.add_argument("--out", required=True, help="output folder (checkpoint.pt)")
    p.add_argument("--split", default="train", help="split to train on (default train)")
    p.add_argument("--test-split", default="test", help="held-out split to report accuracy on (default test; "
                                                        "skipped when DIR has no such folder)")
    p.add_argument("--epochs", type=int, default=30, help="passes over the training objects (default 30)")
    p.add_argument("--input-hw", default="300x480", metavar="HxW",
                   help="size the images are resized to before the boxes are read (default 300x480)")
    p.add_argument("--mode", default="crop", choices=("crop", "roi"),
                   help="crop (default): each box cut out at 112 x 112 through EfficientNet-Lite0 to "
                        "block 10, with box corrections; roi: pooled from block 10 of the whole image, "
                        "names only (the earlier classifier)")
    p.add_argument("--copies", type=int, default=3,
                   help="boxes per training object: its true one, then jittered ones (default 3)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (default: torch's choice)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    root = Path(args.dir)
    if args.epochs < 1:
        raise ValueError(f"--epochs {args.epochs}: must be >= 1")
    if not 1 <= args.copies <= 16:
        raise ValueError(f"--copies {args.copies}: must be 1-16")
    input_hw = parse_size(args.input_hw)
    if input_hw is None or not all(16 <= v <= 4096 for v in input_hw):
        raise ValueError(f"--input-hw {args.input_hw!r}: expected HxW with each side 16-4096 pixels, e.g. 300x480")
    if not (root / args.split).is_dir():
        raise FileNotFoundError(f"{root / args.split}: no such split folder")
    require_model_extra("lvs6d train-classifier", args.threads)
    from lvs6d.model.train.classifier_train import (
        DEFAULT_ARCH,
        ROI_ARCH,
        ClassifierTraining,
        save_box_classifier,
        train_box_classifier,
    )

    training = ClassifierTraining(epochs=args.epochs, seed=args.seed, copies=args.copies, input_hw=input_hw)
    res = train_box_classifier(root, train_split=args.split, test_split=args.test_split, training=training,
                               arch=DEFAULT_ARCH if args.mode == "crop" else ROI_ARCH,
                               progress=None if args.quiet else print)
    path = save_box_classifier(Path(args.out) / "checkpoint.pt", res)
    if res.accuracy is None:
        print(f"train-classifier: {res.n_train} objects, {len(res.category_names)} categories, "
              f"no {args.test_split!r} split to evaluate -> {path}")
    else:
        print(f"train-classifier: {res.n_train} objects, {len(res.category_names)} categories; "
              f"{args.test_split} accuracy {res.accuracy:.3f} on {res.n_test} objects "
              f"(most frequent category {res.majority:.3f}), {res.accuracy_jittered:.3f} on jittered boxes"
              + ("" if res.centre_error_before is None else
                 f"; box centre error {res.centre_error_before:.3f} -> {res.centre_error_after:.3f} radii")
              + f" -> {path}")
    return 0
