"""``lvs6d split DIR``: Easy / Medium / Hard categories, seen / unseen instances, HDRI split."""

from __future__ import annotations

import argparse

from lvs6d.config import ConfigError, check_seed
from lvs6d.dataset.files import dataset_file


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("split", help="score categories (Easy/Medium/Hard), split instances and HDRIs",
                       description="Score each category of DIR in [0, 1], by shape complexity (concavity, "
                                   "irregularity, thinness, part diversity, spread within the category) or "
                                   "by reconstruction difficulty (the shape VAE's error on the category's "
                                   "unseen instances), assign Easy / Medium / Hard, split instances into "
                                   "seen (train) / unseen (test) and HDRIs into train / test with the "
                                   "dataset's splits config; write DIR/splits/ and the subset / split "
                                   "fields of categories.json and objects.json (docs/splits.md).")
    p.add_argument("dir", metavar="DIR", help="dataset folder")
    p.add_argument("--score", choices=("complexity", "reconstruction"), default=None,
                   help="what categories are scored on (default: the dataset's splits.score)")
    p.add_argument("--metric", choices=("chamfer", "iou"), default=None,
                   help="reconstruction score: Chamfer distance or 1 - IoU (default: "
                        "splits.reconstruction_metric)")
    p.add_argument("--vae", metavar="PATH", default=None,
                   help="reconstruction score: a vae or unipr checkpoint (read safely: tensors and plain data "
                        "only), or 'bundled' for the packaged model's VAE; default: train a small VAE on the "
                        "seen instances here")
    p.add_argument("--vae-steps", type=int, default=None,
                   help="reconstruction score without --vae: training steps of the VAE (default 300)")
    p.add_argument("--method", choices=("tertiles", "thresholds"), default=None,
                   help="how scores become subsets (default: the dataset's splits.subset_method)")
    p.add_argument("--easy-max-score", type=float, default=None,
                   help="thresholds method: scores up to this are Easy (default: splits.easy_max_score)")
    p.add_argument("--hard-min-score", type=float, default=None,
                   help="thresholds method: scores from this are Hard (default: splits.hard_min_score)")
    p.add_argument("--samples", type=int, default=None,
                   help="complexity score: surface samples per model for the measures (default 1024)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the measurement samples and of the split VAE (default 0)")
    p.add_argument("--dry-run", action="store_true", help="print the table, write nothing")
    p.add_argument("--quiet", action="store_true", help="print the summary line only")
    p.set_defaults(func=run)


def print_table(result, console=None) -> None:
    """A rich table of the categories, sorted by score, with their measures."""
    from rich import box
    from rich.console import Console
    from rich.table import Table

    if console is None:
        console = Console()
        if not console.is_terminal:
            console = Console(width=150)  # logs and pipes: one row per category
    colour = {"easy": "green", "medium": "yellow", "hard": "red"}
    if result.settings.get("score") == "reconstruction":
        title = (f"reconstruction difficulty ({result.settings.get('reconstruction_metric')}): the VAE's "
                 "error on unseen instances (rank-normalised difficulty across categories)")
    else:
        title = "category complexity: raw measure (rank-normalised across categories)"
    measures = list(next(iter(result.categories.values())).measures) if result.categories else []
    t = Table(title=title, box=box.SIMPLE_HEAD)
    for col in ["category", "subset", "score", "n"] + measures:
        t.add_column(col, justify="left" if col in ("category", "subset") else "right", no_wrap=True)

    def cell(v, m):
        x = v.measures[m]
        return f"{x:.3f} ({v.normalised[m]:.2f})" if m in v.normalised else f"{x:g}"

    for c, v in sorted(result.categories.items(), key=lambda kv: (kv[1].score, kv[0])):
        sub = result.subsets[c]
        t.add_row(c, f"[{colour[sub]}]{sub}[/]", f"{v.score:.3f}", str(v.n_instances),
                  *(cell(v, m) for m in measures))
    console.print(t)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from lvs6d.splits.dataset_splits import compute_splits, resolve_splits_config, write_splits

    check_seed(args.seed)
    root = Path(args.dir)
    if not dataset_file(root, "objects").is_file():
        raise FileNotFoundError(f"{dataset_file(root, 'objects')}: missing (is {root} a dataset folder?)")
    overrides = {k: v for k, v in (("subset_method", args.method), ("easy_max_score", args.easy_max_score),
                                   ("hard_min_score", args.hard_min_score), ("score", args.score),
                                   ("reconstruction_metric", args.metric)) if v is not None}
    cfg = resolve_splits_config(root, overrides)
    reconstruct = None
    if cfg.score == "reconstruction":
        from lvs6d.model.report.split_vae import VAE_STEPS, build_reconstructor

        if args.vae_steps is not None and (args.vae is not None or args.vae_steps < 1):
            raise ConfigError("--vae-steps: a positive number of steps, and only without --vae")
        reconstruct = build_reconstructor(seed=args.seed, steps=args.vae_steps or VAE_STEPS, checkpoint=args.vae)
    elif args.vae is not None or args.vae_steps is not None:
        raise ConfigError("--vae / --vae-steps apply to the reconstruction score (--score reconstruction "
                          "or splits.score=reconstruction)")
    kwargs = {"n_samples": args.samples} if args.samples is not None else {}
    result = compute_splits(root, splits_cfg=cfg, seed=args.seed, reconstruct=reconstruct, **kwargs)
    if not args.quiet:
        print_table(result)
    counts = {s: sum(v == s for v in result.subsets.values()) for s in ("easy", "medium", "hard")}
    unseen = sum(v == "test" for v in result.instances.values())
    print(f"{len(result.categories)} categories ({counts['easy']} easy, {counts['medium']} medium, "
          f"{counts['hard']} hard, {result.settings['subset_method']}) by {result.settings['score']}; {unseen} of "
          f"{len(result.instances)} instances unseen; {len(result.hdri)} HDRIs; "
          f"measured in {result.seconds:.1f} s")
    if args.dry_run:
        print("dry run: nothing written")
        return 0
    paths = write_splits(root, result)
    print(f"wrote {', '.join(str(p.relative_to(root)) for p in paths)} in {root}")
    return 0
