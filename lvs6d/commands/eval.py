"""``lvs6d eval DIR --predictions P``: score predictions per category, per subset and overall."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from lvs6d.config.evaluators import EVALUATORS
from lvs6d.config.fields import ConfigError, build, parse_overrides
from lvs6d.eval.ground_truth import DEFAULT_MIN_VISIBLE_PX, DEFAULT_N_POINTS, load_ground_truth
from lvs6d.eval.objects import outcome_rows, write_outcomes_csv
from lvs6d.eval.summary import build_evaluator, evaluate_predictions
from lvs6d.eval.tables import gt_rows, table_rows, to_markdown


def register(sub: argparse._SubParsersAction) -> None:

    p = sub.add_parser("eval", help="score a predictions file against a dataset split",
                       description="Detection AP at 3D IoU 0.25/0.5/0.75, APE, Chamfer distance, "
                                   "F-Score, SPE and pose accuracy (protocol lvs6d), or the UniPR "
                                   "authors' metric loop (protocol unipr: AP at IoU 0.5 of hits, APE, "
                                   "squared Chamfer x 100, pooled per subset). See docs/evaluation.md.")
    p.add_argument("dir", help="dataset folder")
    p.add_argument("--predictions", required=True, help="lvs6d-predictions JSON file")
    p.add_argument("--split", default="test", help="split to evaluate (default: test)")
    p.add_argument("--protocol", choices=EVALUATORS.choices(), default="lvs6d",
                   help="; ".join(f"{n}: {d}" for n, d in EVALUATORS.docs()))
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="an option of the protocol, e.g. --set fscore_threshold_m=0.02 (lvs6d); "
                        + "; ".join(f"{n}: {', '.join(f.name for f in dataclasses.fields(c))}"
                                    for n, c in EVALUATORS.option_sections()))
    p.add_argument("--out", default=None, help="output stem; writes OUT.json and OUT.md "
                                               "(default: beside the predictions, PRED_eval_PROTOCOL)")
    p.add_argument("--compare", nargs="*", default=[], metavar="P", help="more predictions files, side by side")
    p.add_argument("--min-visible-px", type=int, default=DEFAULT_MIN_VISIBLE_PX,
                   help="visibility threshold of the ground truth: lvs6d ignores objects with fewer "
                        "visible pixels in the left view, unipr leaves out objects with fewer in the "
                        f"left or the right view (default: {DEFAULT_MIN_VISIBLE_PX})")
    p.add_argument("--per-category", action="store_true",
                   help="also print one row per category, and the ground truth each group keeps")
    p.add_argument("--objects", action="store_true",
                   help="also write OUT_objects.csv: one row per ground-truth object and method (scored or "
                        "why not, the prediction matched to it, that pair's errors; docs/evaluation.md)")
    p.add_argument("--n-points", type=int, default=DEFAULT_N_POINTS,
                   help=f"points sampled per mesh (default: {DEFAULT_N_POINTS})")
    p.set_defaults(func=run)


def print_tables(summaries: list, per_category: bool = False) -> None:
    """Print the scores of ``summaries`` (:class:`~lvs6d.eval.summary.EvalSummary`, one per
    method) on the terminal with rich; with ``per_category`` also the ground truth each group
    keeps. The rows are :mod:`lvs6d.eval.tables`'."""
    from rich.console import Console
    from rich.table import Table


    # Wide enough for the 13 metric columns even when stdout is not a terminal (80 columns).
    console = Console()
    console = Console(width=max(console.width, 160))
    tables = [(f"protocol {summaries[0].protocol}, split {summaries[0].split}", table_rows(summaries, per_category))]
    if per_category:
        tables.append(("ground truth scored (first reason that applies)", gt_rows(summaries[0], True)))
    for title, (header, rows) in tables:
        t = Table(title=title)
        for h in header:
            t.add_column(h, justify="left" if h in ("group", "method") else "right")
        for r in rows:
            t.add_row(*r)
        console.print(t)


def protocol_options(protocol: str, overrides: list[str]):
    """The options section of ``protocol`` with ``--set`` applied (None: it has none), or a
    :class:`~lvs6d.config.ConfigError` naming the key."""
    entry = EVALUATORS.get(protocol)
    values = parse_overrides(overrides)
    if entry.options is None:
        if values:
            raise ConfigError(f"--protocol {protocol}: has no options (got {', '.join(values)})")
        return None
    try:
        return build(entry.options, values)
    except ConfigError as e:
        raise ConfigError(f"--protocol {protocol}: {e}") from None


def run(args: argparse.Namespace) -> int:

    options = protocol_options(args.protocol, args.overrides)
    gt = load_ground_truth(args.dir, args.split, args.min_visible_px)
    paths = [Path(args.predictions), *[Path(p) for p in args.compare]]
    evaluator = build_evaluator(args.protocol, min_visible_px=args.min_visible_px, n_points=args.n_points,
                                options=options)
    summaries = [evaluate_predictions(args.dir, p, split=args.split, protocol=evaluator,
                                      min_visible_px=args.min_visible_px, n_points=args.n_points, gt=gt)
                 for p in paths]
    print_tables(summaries, per_category=args.per_category)
    first = paths[0]
    stem = Path(args.out) if args.out else first.with_name(f"{first.stem}_eval_{args.protocol}")
    stem.parent.mkdir(parents=True, exist_ok=True)
    report = {"dataset": str(args.dir), "split": args.split, "protocol": args.protocol,
              "min_visible_px": args.min_visible_px, "predictions": [str(p) for p in paths],
              "methods": [s.to_json() for s in summaries]}
    json_path, md_path = stem.with_name(stem.name + ".json"), stem.with_name(stem.name + ".md")
    json_path.write_text(json.dumps(report, indent=1))
    md_path.write_text(to_markdown(summaries, per_category=True))
    print(f"wrote {json_path} and {md_path}")
    if args.objects:
        csv_path = stem.with_name(stem.name + "_objects.csv")
        rows = [row for s in summaries for row in outcome_rows(s.protocol, s.method, s.objects, gt.categories)]
        write_outcomes_csv(csv_path, rows)
        print(f"wrote {csv_path} ({len(rows)} rows)")
    return 0
