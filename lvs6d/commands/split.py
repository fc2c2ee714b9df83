"""``lvs6d split DIR``: Easy / Medium / Hard categories, seen / unseen instances, HDRI split."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("split", help="score categories (Easy/Medium/Hard), split instances and HDRIs",
                       description="Measure every model of DIR (concavity, irregularity, thinness, "
                                   "part diversity, spread within the category), score each category "
                                   "in [0, 1], assign Easy / Medium / Hard, split instances into seen "
                                   "(train) / unseen (test) and HDRIs into train / test with the "
                                   "dataset's splits config; write DIR/splits/ and the subset / split "
                                   "fields of categories.json and objects.json (docs/splits.md).")
    p.add_argument("dir", metavar="DIR", help="dataset folder")
    p.add_argument("--method", choices=("tertiles", "thresholds"), default=None,
                   help="how scores become subsets (default: the dataset's splits.subset_method)")
    p.add_argument("--easy-max-score", type=float, default=None,
                   help="thresholds method: scores up to this are Easy (default: splits.easy_max_score)")
    p.add_argument("--hard-min-score", type=float, default=None,
                   help="thresholds method: scores from this are Hard (default: splits.hard_min_score)")
    p.add_argument("--samples", type=int, default=None,
                   help="surface samples per model for the measures (default 1024)")
    p.add_argument("--seed", type=int, default=0, help="seed of the measurement samples (default 0)")
    p.add_argument("--dry-run", action="store_true", help="print the table, write nothing")
    p.add_argument("--quiet", action="store_true", help="print the summary line only")
    p.set_defaults(func=run)


def print_table(result, console=None) -> None:
    """A rich table of the categories, sorted by score, with their measures."""
    from rich import box
    from rich.console import Console
    from rich.table import Table

    from lvs6d.splits.complexity import MEASURES

    if console is None:
        console = Console()
        if not console.is_terminal:
            console = Console(width=150)  # logs and pipes: one row per category
    colour = {"easy": "green", "medium": "yellow", "hard": "red"}
    t = Table(title="category complexity: raw measure (rank-normalised across categories)",
              box=box.SIMPLE_HEAD)
    for col in ("category", "subset", "score", "n") + MEASURES:
        t.add_column(col, justify="left" if col in ("category", "subset") else "right", no_wrap=True)
    for c, v in sorted(result.categories.items(), key=lambda kv: (kv[1].score, kv[0])):
        sub = result.subsets[c]
        t.add_row(c, f"[{colour[sub]}]{sub}[/]", f"{v.score:.3f}", str(v.n_instances),
                  *(f"{v.measures[m]:.3f} ({v.normalised[m]:.2f})" for m in MEASURES))
    console.print(t)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from lvs6d.config import check_seed
    from lvs6d.splits.folder import build_dataset_splits, write_splits

    check_seed(args.seed)
    root = Path(args.dir)
    from lvs6d.dataset.files import dataset_file
    if not dataset_file(root, "objects").is_file():
        raise FileNotFoundError(f"{dataset_file(root, 'objects')}: missing (is {root} a dataset folder?)")
    overrides = {k: v for k, v in (("subset_method", args.method), ("easy_max_score", args.easy_max_score),
                                   ("hard_min_score", args.hard_min_score)) if v is not None}
    kwargs = {"n_samples": args.samples} if args.samples is not None else {}
    result = build_dataset_splits(root, overrides=overrides, seed=args.seed, **kwargs)
    if not args.quiet:
        print_table(result)
    counts = {s: sum(v == s for v in result.subsets.values()) for s in ("easy", "medium", "hard")}
    unseen = sum(v == "test" for v in result.instances.values())
    print(f"{len(result.categories)} categories ({counts['easy']} easy, {counts['medium']} medium, "
          f"{counts['hard']} hard, {result.settings['subset_method']}); {unseen} of "
          f"{len(result.instances)} instances unseen; {len(result.hdri)} HDRIs; "
          f"measured in {result.seconds:.1f} s")
    if args.dry_run:
        print("dry run: nothing written")
        return 0
    paths = write_splits(root, result)
    print(f"wrote {', '.join(str(p.relative_to(root)) for p in paths)} in {root}")
    return 0
