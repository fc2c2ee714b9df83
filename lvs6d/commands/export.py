"""``lvs6d export DIR --format coco|unipr``: write a dataset's annotations in another tool's format."""

from __future__ import annotations

import argparse
import sys

FORMATS = ("coco", "unipr")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="export annotations as COCO instances or UniPR's layout",
                       description="coco: OUT/coco_SPLIT_left.json and coco_SPLIT_right.json, COCO "
                                   "instance annotations with RLE visible masks, file names relative "
                                   "to DIR. unipr: OUT/lvs6d_SPLIT/s3d_data_{left,right}/ with the "
                                   "images and coco_annotations.json, plus category_info.json, "
                                   "lvs6d_scale.npz and lvs6d_pc_center.npz, as UniPR's data "
                                   "converter reads them. Needs pycocotools. See docs/exports.md.")
    p.add_argument("dir", metavar="DIR", help="dataset folder")
    p.add_argument("--format", required=True, choices=FORMATS, help="output format")
    p.add_argument("--out", default=None,
                   help="export folder (default: DIR_coco or DIR_unipr beside DIR)")
    p.add_argument("--split", default="train", help="split folder to export (default train)")
    p.add_argument("--min-visible-px", type=int, default=1,
                   help="export objects with at least this many visible pixels (coco: in that "
                        "view; unipr: in both views) (default 1; UniPR's converter drops < 200)")
    how = p.add_mutually_exclusive_group()
    how.add_argument("--copy", action="store_true",
                     help="unipr: copy the images (default: hard link when on the same "
                          "filesystem, else copy)")
    how.add_argument("--symlink", action="store_true", help="unipr: symlink the images (relative links)")
    p.add_argument("--voxels", action="store_true",
                   help="unipr: also write voxels/voxel_NAME.npz (query points, occupancy) from shapes/")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        rep = _export(args)
    except ImportError as e:  # pycocotools missing: a message, not a traceback
        print(f"lvs6d export: error: {e}", file=sys.stderr)
        return 2
    for note in rep.notes:
        print(f"warning: {note}")
    placed = ", ".join(f"{n} {how}" for how, n in sorted(rep.placed.items()))
    anns = ", ".join(f"{v} {n}" for v, n in rep.n_annotations.items())
    print(f"OK: {rep.format} export of split {args.split!r}: {rep.n_images} stereo pairs, "
          f"annotations {anns}{'; images ' + placed if placed else ''} -> {rep.out_dir}")
    return 0


def _export(args: argparse.Namespace):
    if args.format == "coco":
        from lvs6d.export.coco import export_coco
        if args.copy or args.symlink or args.voxels:
            print("warning: --copy, --symlink and --voxels apply to --format unipr only")
        rep = export_coco(args.dir, args.out, split=args.split, min_visible_px=args.min_visible_px)
    else:
        from lvs6d.export.unipr import export_unipr
        link = "copy" if args.copy else "symlink" if args.symlink else "auto"
        rep = export_unipr(args.dir, args.out, split=args.split, link=link,
                           min_visible_px=args.min_visible_px, voxels=args.voxels)
    return rep
