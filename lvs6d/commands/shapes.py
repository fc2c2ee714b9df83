"""``lvs6d shapes DIR``: write ``shapes/obj_OBJID.npz`` for every model of a dataset folder."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from lvs6d.config import check_seed
from lvs6d.dataset.files import model_path
from lvs6d.dataset.shape_samples import load_shape_samples, shape_path, shapes_dir
from lvs6d.shapes.dataset_shapes import ShapeSampleError, ShapeSampling, load_model_m, write_shapes
from lvs6d.shapes.generate import prepare_shape
from lvs6d.shapes.preview import save_preview


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("shapes", help="write the shape samples of every model (shapes/obj_OBJID.npz)",
                       description="Sample each model of DIR/models in its spherical voxel space "
                                   "(surface points with normals, labelled query points) into "
                                   "DIR/shapes/obj_OBJID.npz, as the lvs6d dataset contract says. "
                                   "Existing files are kept unless --overwrite.")
    p.add_argument("dir", metavar="DIR", help="dataset folder (with models/ and objects.json)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="processes, one core each (default: all cores)")
    p.add_argument("--seed", type=int, default=0,
                   help="run seed; a model's samples depend on (seed, obj_id) only (default 0)")
    p.add_argument("--n-surface", type=int, default=2048, help="surface points (default 2048, minimum)")
    p.add_argument("--n-uniform", type=int, default=100_000,
                   help="query points uniform in the unit ball (default 100000)")
    p.add_argument("--n-near", type=int, default=50_000,
                   help="near-surface query points per noise level, 0.005 and 0.05 of the radius "
                        "(default 50000)")
    p.add_argument("--method", choices=("auto", "rays", "capped", "winding", "exact"), default="auto",
                   help="inside test: auto = ray crossings on closed meshes, capped generalised "
                        "winding numbers on open ones (default auto; see docs/shapes.md)")
    p.add_argument("--preview", type=int, default=None, metavar="OBJID",
                   help="only this model: write its npz if missing, then a PNG of its surface "
                        "points and occupancy slices")
    p.add_argument("--preview-out", default=None, metavar="PNG",
                   help="where the preview goes (default DIR/shapes/obj_OBJID_preview.png)")
    p.add_argument("--overwrite", action="store_true", help="rewrite existing npz files")
    p.add_argument("--quiet", action="store_true", help="print failures and the summary only")
    p.set_defaults(func=run)


def _preview(args: argparse.Namespace) -> int:

    obj_id = int(args.preview)
    model = model_path(args.dir, obj_id)
    if not model.exists():
        raise ShapeSampleError(f"{model}: no such model")
    shape = prepare_shape(load_model_m(model), method=args.method)
    samples = load_shape_samples(shape_path(args.dir, obj_id))
    out = Path(args.preview_out) if args.preview_out else (
        shapes_dir(args.dir) / f"obj_{obj_id:06d}_preview.png")
    save_preview(out, samples, shape, title=f"obj {obj_id:06d}")
    print(f"preview: {out}")
    return 0


def run(args: argparse.Namespace) -> int:

    check_seed(args.seed)
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")

    def report(r) -> None:
        if r.status == "failed":
            print(f"error: {r.error}", file=sys.stderr)
        elif not args.quiet:
            extra = f" {r.method}, {r.n_points} points, {r.seconds:.2f} s" if r.status == "written" else ""
            print(f"obj {r.obj_id:06d}: {r.status}{extra}")
        for note in r.notes:
            print(f"warning: obj {r.obj_id:06d}: {note}", file=sys.stderr)

    try:
        results = write_shapes(
            args.dir, seed=args.seed, workers=1 if args.preview is not None else args.workers,
            sampling=ShapeSampling(n_surface=args.n_surface, n_uniform=args.n_uniform,
                                   n_near_per_level=args.n_near, method=args.method),
            overwrite=args.overwrite,
            obj_ids=[args.preview] if args.preview is not None else None, on_result=report)
        failed = [r for r in results if r.status == "failed"]
        written = sum(r.status == "written" for r in results)
        skipped = sum(r.status == "skipped" for r in results)
        print(f"{'FAILED' if failed else 'OK'}: {written} written, {skipped} skipped, "
              f"{len(failed)} failed in {Path(args.dir) / 'shapes'}")
        if failed:
            return 1
        return _preview(args) if args.preview is not None else 0
    except ShapeSampleError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
