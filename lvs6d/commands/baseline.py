"""``lvs6d baseline DIR --method oracle|sgbm``: write a baseline's predictions file."""

from __future__ import annotations

import argparse
from pathlib import Path

from lvs6d.baselines.runner import BaselineOptions, method_name, run_baseline


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("baseline", help="write predictions of a baseline (oracle, sgbm)",
                       description="Oracle: ground truth copied (all metrics perfect). sgbm: OpenCV "
                                   "SGBM stereo depth, points above the known table, 3D connected "
                                   "components, a box and a convex hull each.")
    p.add_argument("dir", help="dataset folder")
    p.add_argument("--method", choices=("oracle", "sgbm"), required=True)
    p.add_argument("--split", default="test", help="split folder (default test)")
    p.add_argument("--out", default=None,
                   help="predictions JSON (default DIR/predictions/METHOD_SPLIT.json); meshes go "
                        "to meshes/STEM/ beside it")
    p.add_argument("--category-from-gt", action="store_true",
                   help="sgbm: name each cluster after the nearest ground-truth object (an upper "
                        "bound on classification; reads ground truth)")
    p.add_argument("--min-visib-px", type=int, default=200,
                   help="oracle: leave out objects with fewer visible pixels (default 200)")
    p.add_argument("--no-meshes", action="store_true",
                   help="write no meshes (oracle gives points_m instead; sgbm gives no shape)")
    p.add_argument("--max-frames", type=int, default=None, help="process at most N frames")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:

    out = args.out or str(Path(args.dir) / "predictions"
                          / f"{method_name(args.method, args.category_from_gt)}_{args.split}.json")
    quiet = getattr(args, "quiet", False)
    options = BaselineOptions(category_from_gt=args.category_from_gt,
                              min_visib_px=getattr(args, "min_visib_px", 200),
                              write_meshes=not getattr(args, "no_meshes", False))
    res = run_baseline(args.dir, args.method, out, split=args.split, options=options,
                       max_frames=args.max_frames, progress=None if quiet else print)
    print(f"{args.method}: {res.frames} frames, {res.objects} objects in {res.seconds:.1f} s -> {res.path}")
    return 0
