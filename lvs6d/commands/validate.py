"""``lvs6d validate DIR``: check a dataset against the contract, or a shard set against its index;
exit status 1 on a problem, as for a dataset folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from lvs6d.dataset.layout import SHARDS_DIR
from lvs6d.dataset.shards import is_shard_set, validate_shard_set

MAX_PRINTED = 200


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("validate", help="check a dataset folder against the contract, or a shard set",
                       description="Check layout, fields, units, stereo extrinsics, mask areas and "
                                   "re-projection of the models with the annotated poses. Given a shard set "
                                   "(lvs6d export --format webdataset: a folder of SPLIT-index.json files, or "
                                   "one of them), check every shard's size, sha256 and members against the "
                                   "index and each pair's JSON. Exit status 1 when a problem is found (either kind).")
    p.add_argument("dir", help="dataset folder, or a shard set (a folder holding SPLIT-index.json, or the index)")
    p.add_argument("--max-scenes", type=int, default=None, help="check at most this many scenes per split")
    p.set_defaults(func=run)


def _print_problems(errors: list[str], warnings: list[str]) -> None:
    for w in warnings:
        print(f"warning: {w}")
    for e in errors[:MAX_PRINTED]:
        print(f"error: {e}")
    if len(errors) > MAX_PRINTED:
        print(f"... and {len(errors) - MAX_PRINTED} more errors")


def run(args: argparse.Namespace) -> int:
    if is_shard_set(args.dir):
        return run_shards(args)
    from lvs6d.dataset.validate import validate_dataset

    rep = validate_dataset(args.dir, args.max_scenes)
    shards = Path(args.dir) / SHARDS_DIR
    rendered_shards = is_shard_set(shards)
    warnings = rep.warnings
    if rendered_shards and not rep.scenes_checked:
        # output.layout webdataset: the scenes are in DIR/shards, not in split folders.
        warnings = [w for w in warnings if not w.endswith("no complete scene found")]
    _print_problems(rep.errors, warnings)
    status = "OK" if rep.ok else "FAILED"
    print(f"{status}: {rep.scenes_checked} scenes, {rep.images_checked} images, "
          f"{rep.points_checked} model points re-projected; {len(rep.errors)} errors, {len(warnings)} warnings")
    if rendered_shards:
        args.dir = str(shards)
        return max(0 if rep.ok else 1, run_shards(args))
    return 0 if rep.ok else 1


def run_shards(args: argparse.Namespace) -> int:
    rep = validate_shard_set(args.dir)
    _print_problems(rep.errors, rep.warnings)
    status = "OK" if rep.ok else "FAILED"
    print(f"{status}: shard set {args.dir}: {rep.indexes} index(es), {rep.shards} shards, {rep.pairs} pairs, "
          f"{rep.members} members, {rep.bytes / 1e6:.1f} MB (sizes, sha256, member names and counts, pair JSON); "
          f"{len(rep.errors)} errors, {len(rep.warnings)} warnings")
    return 0 if rep.ok else 1
