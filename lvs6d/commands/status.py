"""``lvs6d status DIR``: how far a (possibly running, possibly sharded) render has got."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lvs6d.dataset.layout import SHARDS_DIR
from lvs6d.dataset.progress import dataset_progress
from lvs6d.export.shard_stream import writer_states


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


def shard_writers(root: Path, splits: list[str] | None) -> list[dict]:
    """Per writer of a run with output.layout webdataset: the shards and pairs it has written, the
    first scene not wholly in them, whether it is complete (its progress file in DIR/shards)."""
    out = []
    folder = root / SHARDS_DIR
    names = sorted({p.name.split("-")[0].lstrip(".") for p in folder.glob(".*-render.json")}) if folder.is_dir() else []
    for split in names:
        if splits and split not in splits:
            continue
        for w, st in sorted(writer_states(folder, split).items()):
            out.append({"split": split, "writer": list(w), "shards": len(st["shards"]),
                        "pairs": sum(int(e.get("pairs", 0)) for e in st["shards"]),
                        "next_scene": int(st.get("next", {}).get("scene", 0)), "complete": bool(st.get("complete"))})
    return out


def run(args: argparse.Namespace) -> int:

    if args.scenes is not None and args.scenes < 0:
        raise ValueError(f"--scenes: must be 0 or more, got {args.scenes}")
    rep = dataset_progress(Path(args.dir), args.scenes, args.split)
    shards = shard_writers(Path(args.dir), args.split)
    if args.json:
        print(json.dumps(dict(rep.to_dict(), shard_writers=shards), indent=2))
        return 0
    for w in shards:
        print(f"{w['split']} shards, writer {w['writer'][0]}/{w['writer'][1]}: {w['pairs']} pairs in {w['shards']} "
              f"written shards, next scene {w['next_scene']}{', complete' if w['complete'] else ''} (the split "
              "folder below holds only the scenes waiting for their shard)")
    if not rep.splits:
        print(f"{args.dir}: no scenes {'staged' if shards else 'yet'}")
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
