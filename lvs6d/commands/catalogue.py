"""``lvs6d catalogue``: list the categories and instances, or export a category's meshes."""

from __future__ import annotations

import argparse
from pathlib import Path

from lvs6d.commands.config_args import add_config_args, config_from_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("catalogue", help="list the object catalogue or export meshes",
                       description="List categories with instance counts and sizes; "
                                   "--export CATEGORY writes its meshes as PLY.")
    add_config_args(p)
    p.add_argument("--export", metavar="CATEGORY", default=None, help="category to export")
    p.add_argument("--out", default="catalogue_export", help="export folder")
    p.add_argument("--sizes", action="store_true", help="also load every mesh and print sizes")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from lvs6d.catalogue import build_catalogue

    cfg = config_from_args(args)
    cat = build_catalogue(cfg.objects)
    if args.export:
        from lvs6d.catalogue.procedural import export_category
        paths = export_category(cat, args.export, Path(args.out))
        for p in paths:
            print(p)
        return 0
    print(f"{'category':<18} {'instances':>9}" + ("  largest extent (mm) min-max   faces" if args.sizes else ""))
    total = 0
    for c in cat.categories():
        keys = cat.instances(c)
        total += len(keys)
        line = f"{c:<18} {len(keys):>9}"
        if args.sizes:
            assets = [cat.load(k) for k in keys]
            ext = [1000 * a.size_m.max() for a in assets]
            faces = [len(a.mesh.faces) for a in assets]
            line += f"  {min(ext):8.1f} - {max(ext):8.1f}   {min(faces)}-{max(faces)}"
        print(line)
    print(f"{len(cat.categories())} categories, {total} objects")
    return 0
