"""``lvs6d shape-pool OUT``: shape samples of many new procedural instances, for ``lvs6d train-vae OUT``."""

from __future__ import annotations

import argparse
import os

from lvs6d.catalogue.shape_pool import POOL_CATALOGUE_SEED, POOL_SAMPLING, write_shape_pool
from lvs6d.config import check_seed
from lvs6d.shapes.dataset_shapes import ShapeSampling


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("shape-pool", help="shape samples of N new procedural instances per category (VAE data, no renders)",
                       description="Draw N instances of every procedural category from their own catalogue "
                                   "seed and write OUT/shapes/obj_OBJID.npz and OUT/objects.json, a "
                                   "shape-only folder that `lvs6d train-vae OUT` trains on. Existing files "
                                   "are kept (an interrupted run resumes).")
    p.add_argument("out", metavar="OUT", help="pool folder")
    p.add_argument("--instances-per-category", type=int, required=True, metavar="N")
    p.add_argument("--catalogue-seed", type=int, default=POOL_CATALOGUE_SEED,
                   help=f"procedural catalogue seed (default {POOL_CATALOGUE_SEED}; renders use "
                        "objects.catalogue_seed, 0 by default, so their instances are not in the pool)")
    p.add_argument("--category", action="append", default=[], help="only this category (repeatable)")
    p.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    p.add_argument("--n-uniform", type=int, default=POOL_SAMPLING.n_uniform,
                   help=f"uniform query points per instance (default {POOL_SAMPLING.n_uniform})")
    p.add_argument("--n-near", type=int, default=POOL_SAMPLING.n_near_per_level,
                   help=f"near-surface query points per noise level (default {POOL_SAMPLING.n_near_per_level})")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="processes (default: all cores)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_seed(args.seed)
    check_seed(args.catalogue_seed)
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    sampling = ShapeSampling(n_uniform=args.n_uniform, n_near_per_level=args.n_near)
    results = write_shape_pool(args.out, instances_per_category=args.instances_per_category,
                               catalogue_seed=args.catalogue_seed, categories=tuple(args.category),
                               seed=args.seed, workers=args.workers, sampling=sampling,
                               on_result=None if args.quiet else (
                                   lambda r: print(f"obj {r.obj_id:06d} {r.info.category} {r.info.instance}: "
                                                   f"{'written' if r.written else 'kept'} {r.seconds:.2f} s")))
    written = sum(r.written for r in results)
    print(f"OK: {len(results)} instances ({written} written, {len(results) - written} kept) in {args.out}")
    return 0
