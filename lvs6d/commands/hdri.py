"""``lvs6d hdri fetch MANIFEST --out DIR`` and ``lvs6d hdri check DIR``."""

from __future__ import annotations

import argparse

from lvs6d.config import SplitsConfig, check_seed
from lvs6d.hdri.fetch import LOCK_NAME, fetch_manifest
from lvs6d.hdri.library import HdriLibrary
from lvs6d.hdri.manifest import load_manifest


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("hdri", help="fetch HDRIs of a manifest, or check a folder of HDRIs",
                       description="fetch: download a manifest's HDRIs (resume, checksum, lock file, "
                                   "decode check). check: decode every .hdr / .exr of a folder.")
    inner = p.add_subparsers(dest="hdri_command", metavar="ACTION")
    f = inner.add_parser("fetch", help="download the HDRIs of MANIFEST into --out")
    f.add_argument("manifest", metavar="MANIFEST", help="manifest file, or a name in hdri_manifests/")
    f.add_argument("--out", required=True, help="folder for the files and hdri.lock.json")
    f.add_argument("--only", action="append", default=[], metavar="NAME", help="fetch only this item (repeatable)")
    f.add_argument("--timeout", type=float, default=60.0, help="seconds per connection (default 60)")
    f.add_argument("--retries", type=int, default=3, help="resumed retries per item (default 3)")
    f.set_defaults(func=run_fetch)
    c = inner.add_parser("check", help="decode every HDRI of a folder; list the train / test split")
    c.add_argument("folder", metavar="DIR")
    c.add_argument("--test-fraction", type=float, default=None, help="default: splits.hdri_test_fraction")
    c.add_argument("--seed", type=int, default=None, help="default: splits.seed")
    c.set_defaults(func=run_check)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def run_fetch(args: argparse.Namespace) -> int:

    manifest = load_manifest(args.manifest)
    names = tuple(args.only)
    unknown = sorted(set(names) - {i.name for i in manifest.items})
    if unknown:
        raise ValueError(f"{manifest.path}: no items named {unknown}")
    results = fetch_manifest(manifest, args.out, timeout_s=args.timeout, retries=args.retries, names=names)
    for r in results:
        print(f"{r.status:<10} {r.name:<40} " + (f"{r.bytes:>10} B  sha256 {r.sha256[:16]}..." if r.sha256 else r.error))
    failed = [r for r in results if r.status == "failed"]
    print(f"{len(results) - len(failed)} of {len(results)} HDRIs in {args.out} (checksums in {LOCK_NAME}); "
          f"{len(failed)} failed")
    return 1 if failed else 0


def run_check(args: argparse.Namespace) -> int:

    if args.seed is not None:
        check_seed(args.seed)
    d = SplitsConfig()
    lib = HdriLibrary(args.folder, test_fraction=d.hdri_test_fraction if args.test_fraction is None else args.test_fraction,
                      seed=d.seed if args.seed is None else args.seed)
    problems = lib.check_all()
    for n in lib.names:
        status = f"CORRUPT: {problems[n]}" if n in problems else lib.split[n]
        print(f"{n:<60} {status}")
    good = [n for n in lib.names if n not in problems]
    print(f"{len(good)} usable ({sum(lib.split[n] == 'train' for n in good)} train, "
          f"{sum(lib.split[n] == 'test' for n in good)} test), {len(problems)} corrupt")
    return 1 if problems else 0
