"""``lvs6d export DIR --format NAME``: a dataset's annotations for another tool.

The formats are the entries of :data:`lvs6d.config.exporters.EXPORTERS`; each one's options
are flags of this command (one flag per option field, ``min_visible_px`` -> ``--min-visible-px``;
a field several formats share is one flag) and ``--set KEY=VALUE``, validated by the config
mechanism (:func:`lvs6d.config.fields.build`).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import typing

from lvs6d.config.exporters import EXPORTERS
from lvs6d.config.fields import ConfigError, build, parse_overrides
from lvs6d.optional import MissingDependencyError


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _option_fields() -> dict[str, tuple[dataclasses.Field, type, list[str]]]:
    """Option field name -> (its field, its type, the formats that have it), over every exporter."""
    out: dict[str, tuple[dataclasses.Field, type, list[str]]] = {}
    for fmt, cls in EXPORTERS.option_sections():
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if f.name in out:
                out[f.name][2].append(fmt)
            else:
                out[f.name] = (f, hints[f.name], [fmt])
    return out


def register(sub: argparse._SubParsersAction) -> None:
    formats = "; ".join(f"{n}: {d}" for n, d in EXPORTERS.docs())
    p = sub.add_parser("export", help="export annotations for another tool (COCO, UniPR's layout, bop_toolkit, "
                                      "webdataset shards)",
                       description=f"Formats: {formats}. coco writes OUT/coco_SPLIT_left.json and "
                                   "coco_SPLIT_right.json, file names relative to DIR; unipr writes "
                                   "OUT/lvs6d_SPLIT/s3d_data_{left,right}/ with the images and "
                                   "coco_annotations.json, plus category_info.json, lvs6d_scale.npz and "
                                   "lvs6d_pc_center.npz, as UniPR's data converter reads them (coco and "
                                   "unipr need pycocotools); bop-params prints (or writes to --out) the "
                                   "source lines to add to bop_toolkit's dataset_params.py for DIR; webdataset "
                                   "writes OUT/SPLIT-000000.tar, ... (one key per stereo pair), SPLIT-meta.json "
                                   "and, last, SPLIT-index.json (docs/format.md, Shards). See docs/exports.md.")
    p.add_argument("dir", metavar="DIR", help="dataset folder")
    p.add_argument("--format", required=True, choices=EXPORTERS.choices(), help="output format")
    p.add_argument("--out", default=None,
                   help="export folder (default: DIR_coco, DIR_unipr or DIR_shards beside DIR); bop-params: a "
                        "file to write the entry to (default: print it)")
    p.add_argument("--split", default="train",
                   help="split folder to export (default train; bop-params covers every split)")
    for name, (f, hint, fmts) in _option_fields().items():
        doc = f"{', '.join(fmts)}: {f.metadata.get('doc', '')}"
        if hint is bool:
            p.add_argument(_flag(name), dest=f"opt_{name}", action="store_true", default=None, help=doc)
        else:
            default = f.default if f.default is not dataclasses.MISSING else None
            p.add_argument(_flag(name), dest=f"opt_{name}", type=hint, default=None,
                           help=f"{doc} (default {default})")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="set an option of the format (the fields above, e.g. --set min_visible_px=200)")
    p.set_defaults(func=run)


def _options(args: argparse.Namespace):
    """The chosen format's options from its flags and ``--set``; a warning for flags it has not."""
    entry = EXPORTERS.get(args.format)
    given = {k[4:]: v for k, v in vars(args).items() if k.startswith("opt_") and v is not None}
    names = {f.name for f in dataclasses.fields(entry.options)} if entry.options is not None else set()
    other = [_flag(k) for k in given if k not in names]
    if other:
        print(f"warning: {', '.join(other)} do not apply to --format {args.format}", file=sys.stderr)
    values = {k: v for k, v in given.items() if k in names}
    values.update(parse_overrides(args.overrides))
    if entry.options is None:
        if values:
            raise ConfigError(f"--format {args.format}: has no options (got {', '.join(values)})")
        return entry, None
    try:
        return entry, build(entry.options, values)
    except ConfigError as e:
        raise ConfigError(f"--format {args.format}: {e}") from None


def run(args: argparse.Namespace) -> int:
    entry, options = _options(args)
    try:
        rep = entry.load()(args.dir, args.out, split=args.split, options=options)
    except MissingDependencyError as e:  # pycocotools missing: a message, not a traceback
        print(f"lvs6d export: error: {e}", file=sys.stderr)
        return 2
    if rep.text is not None:
        print(rep.text, end="")
        return 0
    for note in rep.notes:
        print(f"warning: {note}")
    if rep.summary:
        print(rep.summary)
        return 0
    placed = ", ".join(f"{n} {how}" for how, n in sorted(rep.placed.items()))
    anns = ", ".join(f"{v} {n}" for v, n in rep.n_annotations.items())
    left_out = f" ({rep.n_frames_left_out} left out)" if rep.n_frames_left_out else ""
    print(f"OK: {rep.format} export of split {args.split!r}: {rep.n_images} stereo pairs{left_out}, "
          f"annotations {anns}{'; images ' + placed if placed else ''} -> {rep.out_dir}")
    return 0
