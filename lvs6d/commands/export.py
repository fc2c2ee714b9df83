"""``lvs6d export DIR --format coco|unipr|bop-params``: a dataset's annotations for another tool."""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from lvs6d.optional import MissingDependencyError

FORMATS = ("coco", "unipr", "bop-params")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="export annotations as COCO instances or UniPR's layout, "
                                      "or print bop_toolkit's dataset-params entry",
                       description="coco: OUT/coco_SPLIT_left.json and coco_SPLIT_right.json, COCO "
                                   "instance annotations with RLE visible masks, file names relative "
                                   "to DIR. unipr: OUT/lvs6d_SPLIT/s3d_data_{left,right}/ with the "
                                   "images and coco_annotations.json, plus category_info.json, "
                                   "lvs6d_scale.npz and lvs6d_pc_center.npz, as UniPR's data "
                                   "converter reads them (coco and unipr need pycocotools). "
                                   "bop-params: the source lines to add to bop_toolkit's "
                                   "dataset_params.py for DIR (every split), printed or written to "
                                   "--out. See docs/exports.md.")
    p.add_argument("dir", metavar="DIR", help="dataset folder")
    p.add_argument("--format", required=True, choices=FORMATS, help="output format")
    p.add_argument("--out", default=None,
                   help="export folder (default: DIR_coco or DIR_unipr beside DIR); bop-params: a "
                        "file to write the entry to (default: print it)")
    p.add_argument("--split", default="train",
                   help="split folder to export (default train; bop-params covers every split)")
    p.add_argument("--name", default="lvs6d",
                   help="bop-params: the dataset's name in bop_toolkit, i.e. its folder under "
                        "bop_toolkit's datasets path (default lvs6d)")
    p.add_argument("--min-visible-px", type=int, default=1,
                   help="export objects with at least this many visible pixels (coco: in that "
                        "view; unipr: in both views, and a stereo pair with none is left out) "
                        "(default 1; UniPR's converter drops < 200)")
    how = p.add_mutually_exclusive_group()
    how.add_argument("--copy", action="store_true",
                     help="unipr: copy the images (default: hard link when on the same "
                          "filesystem, else copy)")
    how.add_argument("--symlink", action="store_true", help="unipr: symlink the images (relative links)")
    p.add_argument("--voxels", action="store_true",
                   help="unipr: also write voxels/voxel_NAME.npz (query points, occupancy) from shapes/")
    p.add_argument("--overwrite", action="store_true",
                   help="unipr: replace an earlier export of the split in --out (its images and "
                        "coco_annotations.json; nothing else there is touched); without it such a folder is refused")
    p.set_defaults(func=run)


# What a unipr export of one split writes under OUT/lvs6d_SPLIT/s3d_data_VIEW (lvs6d.export.unipr).
UNIPR_VIEW_FILES = ("coco_annotations.json",)
UNIPR_IMAGE = re.compile(r"\d{6,}_\d{6,}\.png")


def _unipr_view_dirs(out_dir: Path, split: str) -> list[Path]:
    return [out_dir / f"lvs6d_{split}" / f"s3d_data_{v}" for v in ("left", "right")]


def earlier_unipr_export(out_dir: Path, split: str) -> list[Path]:
    """The files of an earlier unipr export of ``split`` in ``out_dir``: each view's annotations
    and its images (rgb/SCENE_IMID.png)."""
    found = []
    for d in _unipr_view_dirs(out_dir, split):
        found += [d / n for n in UNIPR_VIEW_FILES if (d / n).is_file()]
        if (d / "rgb").is_dir():
            found += [p for p in sorted((d / "rgb").iterdir())
                      if UNIPR_IMAGE.fullmatch(p.name) and (p.is_file() or p.is_symlink())]
    return found


def clear_unipr_export(out_dir: Path, split: str) -> None:
    """Remove :func:`earlier_unipr_export`'s files, and the folders that leaves empty."""
    for p in earlier_unipr_export(out_dir, split):
        p.unlink()
    for d in _unipr_view_dirs(out_dir, split):
        for folder in (d / "rgb", d, d.parent):
            if folder.is_dir() and not any(folder.iterdir()):
                folder.rmdir()


def run(args: argparse.Namespace) -> int:
    if args.format == "bop-params":
        return _bop_params(args)
    try:
        rep = _export(args)
    except MissingDependencyError as e:  # pycocotools missing: a message, not a traceback
        print(f"lvs6d export: error: {e}", file=sys.stderr)
        return 2
    for note in rep.notes:
        print(f"warning: {note}")
    placed = ", ".join(f"{n} {how}" for how, n in sorted(rep.placed.items()))
    anns = ", ".join(f"{v} {n}" for v, n in rep.n_annotations.items())
    left_out = f" ({rep.n_frames_left_out} left out)" if rep.n_frames_left_out else ""
    print(f"OK: {rep.format} export of split {args.split!r}: {rep.n_images} stereo pairs{left_out}, "
          f"annotations {anns}{'; images ' + placed if placed else ''} -> {rep.out_dir}")
    return 0


def _bop_params(args: argparse.Namespace) -> int:
    from lvs6d.atomic import atomic_write_bytes
    from lvs6d.export.bop_params import bop_params_text

    if args.copy or args.symlink or args.voxels or args.min_visible_px != 1:
        print("warning: --copy, --symlink, --voxels and --min-visible-px do not apply to "
              "--format bop-params", file=sys.stderr)
    text = bop_params_text(args.dir, args.name)
    if args.out is None:
        print(text, end="")
    else:
        atomic_write_bytes(Path(args.out), text.encode())
        print(f"OK: bop_toolkit dataset-params entry {args.name!r} -> {args.out}")
    return 0


def _export(args: argparse.Namespace):
    if args.format == "coco":
        from lvs6d.export.coco import export_coco
        if args.copy or args.symlink or args.voxels:
            print("warning: --copy, --symlink and --voxels apply to --format unipr only")
        rep = export_coco(args.dir, args.out, split=args.split, min_visible_px=args.min_visible_px)
    else:
        from lvs6d.export.unipr import default_unipr_out, export_unipr
        out_dir = Path(args.out) if args.out is not None else default_unipr_out(args.dir)
        found = earlier_unipr_export(out_dir, args.split)
        if found and not args.overwrite:
            n_img = sum(p.suffix == ".png" for p in found)
            raise ValueError(f"{out_dir / f'lvs6d_{args.split}'}: holds an earlier export of split {args.split!r} "
                             f"({n_img} images), which would stay beside the new one; pass --overwrite to "
                             "replace it, or give another --out")
        if found:
            clear_unipr_export(out_dir, args.split)
        link = "copy" if args.copy else "symlink" if args.symlink else "auto"
        rep = export_unipr(args.dir, args.out, split=args.split, link=link,
                           min_visible_px=args.min_visible_px, voxels=args.voxels)
    return rep
