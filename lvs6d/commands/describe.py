"""``lvs6d describe --preset NAME [--set KEY=VALUE ...] [--json]``: what a model preset builds.

Parts with trainable / frozen parameter counts (built on torch's meta device: no weights, no
memory), the input size, every loss weight, the matcher costs and the optimiser settings, and
the post-processing pipeline of ``lvs6d predict`` (its stages in order, each ``auto`` / ``on`` /
``off``, what ``auto`` waits for, its parameters; ``--set postprocess.KEY=VALUE`` as predict
takes it) (:mod:`lvs6d.model.report.summary`), as tables or as JSON.
"""

from __future__ import annotations

import argparse
import json

from lvs6d.commands.train_vae import model_config, require_model_extra
from lvs6d.model.infer.postprocess_config import SECTION, build_postprocess_config


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("describe", help="parameters and settings of a model preset (needs the model extra)",
                       description="Describe a UniPR model preset: parts with trainable / frozen parameter counts, "
                                   "input size, loss weights, matcher costs and optimiser settings.")
    p.add_argument("--preset", default="tiny", help="model preset: tiny or paper (default tiny)")
    p.add_argument("--ablation", action="append", default=[], choices=("monocular", "canonical", "cube"),
                   help="switch on one of the paper's ablations (repeatable)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a model config field, e.g. --set detector.n_queries=50, or a post-processing "
                        "option as lvs6d predict takes it, e.g. --set postprocess.box_fit=off (repeatable)")
    p.add_argument("--json", action="store_true", help="print JSON instead of tables")
    p.set_defaults(func=run, steps=None, batch_size=None)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return str(v)


def print_tables(rep: dict, console=None) -> None:
    """Rich tables of :func:`lvs6d.model.report.summary.describe_config`'s report."""
    from rich import box
    from rich.console import Console
    from rich.table import Table

    console = console or Console()
    t = Table(title=f"preset {rep['preset']}: parts", box=box.SIMPLE_HEAD)
    for col in ("part", "trainable", "frozen"):
        t.add_column(col, justify="left" if col == "part" else "right")
    for name, n in rep["parts"].items():
        t.add_row(name, f"{n['trainable']:,}", f"{n['frozen']:,}")
    t.add_row("detector (all but vae)", f"{rep['detector_trainable']:,}", f"{rep['detector_frozen']:,}")
    console.print(t)
    s = Table(title="settings", box=box.SIMPLE_HEAD)
    s.add_column("setting")
    s.add_column("value", justify="right")
    for k, v in rep.items():
        if k not in ("parts", "preset", "detector_trainable", "detector_frozen", "postprocess"):
            s.add_row(k, _fmt(v))
    console.print(s)
    p = Table(title="post-processing of lvs6d predict, in order (--set postprocess.STAGE=auto|on|off)",
              box=box.SIMPLE_HEAD)
    for col in ("#", "stage", "mode", "auto runs it", "does", "parameters"):
        p.add_column(col, overflow="fold", no_wrap=col in ("#", "stage", "mode"))
    for i, st in enumerate(rep.get("postprocess", []), 1):
        p.add_row(str(i), st["stage"], st["mode"], f"with {st['needs']}" if st["needs"] else "always", st["doc"],
                  " ".join(f"{k}={_fmt(v)}" for k, v in st["params"].items()))
    console.print(p)


def run(args: argparse.Namespace) -> int:

    pp_sets = [s for s in args.set if s.strip().startswith(f"{SECTION}.")]
    args.set = [s for s in args.set if s not in pp_sets]
    postprocess = build_postprocess_config(pp_sets)
    cfg = model_config(args, "train")
    require_model_extra("lvs6d describe", 0)
    from lvs6d.model.report.summary import describe_config

    rep = describe_config(cfg, postprocess=postprocess)
    if args.json:
        print(json.dumps(rep, indent=2))
    else:
        print_tables(rep)
    return 0
