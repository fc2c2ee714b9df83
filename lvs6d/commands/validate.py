"""``lvs6d validate DIR``: check a dataset against the contract; non-zero exit on problems."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("validate", help="check a dataset folder against the contract",
                       description="Check layout, fields, units, stereo extrinsics, mask areas and "
                                   "re-projection of the models with the annotated poses.")
    p.add_argument("dir", help="dataset folder")
    p.add_argument("--max-scenes", type=int, default=None, help="check at most this many scenes per split")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from lvs6d.dataset.validate import validate_dataset

    rep = validate_dataset(args.dir, args.max_scenes)
    for w in rep.warnings:
        print(f"warning: {w}")
    for e in rep.errors[:200]:
        print(f"error: {e}")
    if len(rep.errors) > 200:
        print(f"... and {len(rep.errors) - 200} more errors")
    status = "OK" if rep.ok else "FAILED"
    print(f"{status}: {rep.scenes_checked} scenes, {rep.images_checked} images, "
          f"{rep.points_checked} model points re-projected; {len(rep.errors)} errors, {len(rep.warnings)} warnings")
    return 0 if rep.ok else 1
