"""``lvs6d status DIR``: how far a (possibly running, possibly sharded) render has got."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lvs6d.dataset.progress import dataset_progress


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("status", help="scenes done, in progress and missing; pairs/s; ETA",
                       description="Report a dataset folder's progress per split, from the folder "
                                   "alone (works while runs on other machines write to it).")
    p.add_argument("dir", help="dataset folder")
    p.add_argument("--scenes", type=int, default=None,
                   help="the run's scene count (default: the highest index seen + 1)")
    p.add_argument("--split", action="append", default=None, help="only this split (repeatable)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=run)


def _duration(s: float | None) -> str:
    if s is None:
        return "-"
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}:{m:02d}:{sec:02d}"


def run(args: argparse.Namespace) -> int:

    if args.scenes is not None and args.scenes < 0:
        raise ValueError(f"--scenes: must be 0 or more, got {args.scenes}")
    rep = dataset_progress(Path(args.dir), args.scenes, args.split)
    if args.json:
        print(json.dumps(rep.to_dict(), indent=2))
        return 0
    if not rep.splits:
        print(f"{args.dir}: no scenes yet")
        return 0
    # Columns wide enough for runs of 10^9 scenes, each after a space so that they never merge.
    print(f"{'split':<8} {'scenes':>10} {'done':>10} {'running':>8} {'missing':>10} {'pairs':>10}"
          f" {'pairs/s':>8} {'ETA':>12}")
    for s in rep.splits:
        rate = f"{s.pairs_per_s:.2f}" if s.pairs_per_s else "-"
        eta = _duration(s.eta_s) if s.missing or s.in_progress else "done"
        print(f"{s.split:<8} {s.n_scenes:>10} {len(s.done):>10} {len(s.in_progress):>8} {len(s.missing):>10}"
              f" {s.pairs_done:>10} {rate:>8} {eta:>12}")
    return 0
