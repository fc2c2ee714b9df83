"""``lvs6d view DIR [--split S] [--scene N] [--predictions P.json] [--out FILE.rrd] [--spawn]``:
a 3D recording of one scene (and a predictions file's objects) for the Rerun viewer."""

from __future__ import annotations

import argparse
from pathlib import Path

from lvs6d.viewer import record_scene


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="record a scene in 3D for the Rerun viewer (needs the view extra)",
                       description="Log both views, depth (as an image and as a point cloud), visible "
                                   "masks, and the objects' 3D boxes and meshes in the world and camera "
                                   "frames, with a predictions file's boxes and meshes beside the ground "
                                   "truth, to a .rrd file (open it with `rerun FILE.rrd`) or a live viewer. "
                                   "See docs/viewer.md.")
    p.add_argument("dir", help="dataset folder")
    p.add_argument("--split", default="train", help="split folder (default train)")
    p.add_argument("--scene", type=int, default=None, help="scene id (default: the first complete one)")
    p.add_argument("--frames", type=int, nargs="*", default=None, help="stereo pairs of the scene (default: all)")
    p.add_argument("--predictions", default=None, help="lvs6d-predictions JSON whose objects to show beside the truth")
    p.add_argument("--out", default=None,
                   help="the .rrd file (default: DIR_SPLIT_SCENE.rrd beside DIR, unless --spawn alone)")
    p.add_argument("--spawn", action="store_true", help="also stream to a native Rerun viewer (needs a display)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    out = args.out
    if out is None and not args.spawn:
        root = Path(args.dir)
        out = root.with_name(f"{root.name}_{args.split}_{'first' if args.scene is None else args.scene}.rrd")
    rep = record_scene(args.dir, split=args.split, scene_id=args.scene, predictions=args.predictions, out=out,
                       spawn=args.spawn, frames=args.frames)
    where = f" -> {rep.path} (open it with `rerun {rep.path}`)" if rep.path else " -> the viewer"
    print(f"OK: scene {rep.scene_id} of split {rep.split!r}: {rep.frames} stereo pairs, {rep.gt_objects} annotated "
          f"objects, {rep.predicted_objects} predicted{where}")
    return 0
