"""``lvs6d merge-shards DIR [--split S]``: write the one ``SPLIT-index.json`` over the shards that
the writers of a run rendered with ``output.layout: webdataset`` wrote (``DIR/shards``), with
the meta file and the shape points (:func:`lvs6d.export.shard_stream.merge_shards`).

Each writer (``--shard I/N``) merges when it completes and finds the others complete; this
command does it by hand: after ``lvs6d shapes DIR`` (to add the shape points), or when the
writers finished on machines that could not see one another's progress in time."""

from __future__ import annotations

import argparse

from lvs6d.export.shard_stream import merge_shards
from lvs6d.untrusted import check_name


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("merge-shards", help="write the shard index over the shards of all writers of a run",
                       description="For a dataset rendered with --set output.layout=webdataset (possibly as "
                                   "several --shard I/N runs): once every writer of the split is complete, "
                                   "write DIR/shards/SPLIT-index.json over all their shards, with the meta file "
                                   "and the shape points from DIR/shapes. Exit status 1 while writers are missing.")
    p.add_argument("dir", help="dataset folder rendered with output.layout webdataset")
    p.add_argument("--split", default="train", help="split (default train)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_name(args.split, "--split")
    rep = merge_shards(args.dir, args.split)
    for note in rep.notes:
        print(f"note: {note}")
    print(("OK: " if rep.index is not None else "waiting: ") + rep.summary)
    return 0 if rep.index is not None else 1
