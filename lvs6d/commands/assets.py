"""``lvs6d assets check SOURCE``: prepare a folder of scanned meshes and report on every asset,
every mesh file or folder the layout left out, and every model whose category fell back to
"object"."""

from __future__ import annotations

import argparse
from pathlib import Path

from lvs6d.commands.config_args import add_config_args, config_from_args
from lvs6d.config.sources import SOURCES, is_scanned

# "auto" and every registered scanned source (lvs6d.config.sources).
LAYOUTS = SOURCES.choices("auto", where=is_scanned)


def detect_layout(root: Path) -> str:
    """"omni" when ``raw_scans/`` (or ``*/*/Scan/``) is there; "gso" when ``*/meshes/model.obj``
    is and no mesh file lies directly in ``root``; else "folder" (flat files, model folders,
    category folders: :mod:`lvs6d.catalogue.folder`)."""
    from lvs6d.catalogue.prepare import MESH_SUFFIXES

    if (root / "raw_scans").is_dir() or any(root.glob("*/*/Scan")):
        return "omni"
    flat = any(p.is_file() and p.suffix.lower() in MESH_SUFFIXES for p in root.iterdir())
    if any(root.glob("*/meshes/model.obj")) and not flat:
        return "gso"
    return "folder"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("assets", help="check a source of scanned meshes before a long run",
                       description="Prepare every asset of a source (unit, size, texture, decimation, "
                                   "watertightness; cached) and list what would be used or skipped.")
    inner = p.add_subparsers(dest="assets_command", metavar="ACTION")
    c = inner.add_parser("check", help="report on every asset of SOURCE")
    c.add_argument("source", metavar="SOURCE", help="folder of a GSO, OmniObject3D or plain-folder source")
    c.add_argument("--layout", choices=LAYOUTS, default="auto", help="source layout (default: detected)")
    add_config_args(c)
    c.set_defaults(func=run_check)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def run_check(args: argparse.Namespace) -> int:
    from lvs6d.catalogue.categories import yaml_key
    from lvs6d.catalogue.scanned import build_scanned_catalogue

    root = Path(args.source)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: not a folder")
    layout = detect_layout(root) if args.layout == "auto" else args.layout
    cfg = config_from_args(args, {"objects": {"catalogue": layout, layout: {"dir": str(root)}}})
    cat = build_scanned_catalogue(cfg.objects, layout)
    keys = cat.keys()
    print(f"{root}: {cat.layout or layout + ' layout'}, "
          f"{len(keys) + sum(p.action == 'skipped' for p in cat.problems())} assets")
    print(f"{'category':<18} {'instance':<44} {'unit':>4} {'size (mm)':>20} {'faces':>14} {'tex':>3} {'closed':>6}")
    for k in keys:
        m = cat.asset_meta(k)
        size = "x".join(f"{1000 * s:.0f}" for s in m["size_m"])
        faces = f"{m['n_faces']}" + (f"/{m['n_faces_source']}" if m["n_faces"] != m["n_faces_source"] else "")
        print(f"{k.category:<18} {k.instance[:44]:<44} {m['unit']:>4} {size:>20} {faces:>14} "
              f"{'yes' if m['textured'] else 'no':>3} {'yes' if m['watertight'] else 'no':>6}")
    problems = cat.problems()
    skipped = [p for p in problems if p.action == "skipped"]
    for p in problems:
        print(f"{p.action.upper()}: {p}")
    for u in cat.unused:
        print(f"UNUSED: {u}")
    fallbacks = cat.fallbacks()
    for e in fallbacks:
        print(f"OBJECT: {e.mesh_path}: {e.key.instance} is an 'object': {e.category_choice.describe()}; name its "
              f"category with `models: {{{yaml_key(e.key.instance)}: CATEGORY}}` in your objects.category_table")
    r = cat.report
    print(f"{len(keys)} usable, {len(skipped)} skipped, {len(problems) - len(skipped)} untextured, "
          f"{len(cat.unused)} files or folders not used, {len(fallbacks)} of category 'object'; "
          f"{r.prepared} prepared, {r.cached} from the cache in {r.seconds:.1f} s")
    return 1 if skipped or not keys else 0
