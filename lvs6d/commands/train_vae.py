"""``lvs6d train-vae DIR``: train the pose-aware shape VAE on a dataset's shape samples."""

from __future__ import annotations

import argparse

from lvs6d.config.fields import ConfigError, parse_overrides
from lvs6d.model.presets import build_preset
from lvs6d.optional import optional_import


def require_model_extra(what: str, threads: int = 0):
    """Import torch (and PyMCubes) or raise RuntimeError saying how to install them; ``threads`` > 0
    sets torch's intra-op threads (1 is fastest on a CPU shared with other jobs)."""
    torch = optional_import("torch", purpose=what, package="PyTorch", extra="model", pip="torch")
    optional_import("mcubes", purpose=what, package="PyMCubes", extra="model", pip="pymcubes")
    if threads > 0:
        torch.set_num_threads(threads)


def add_model_args(p: argparse.ArgumentParser) -> None:
    """Options shared by train-vae and train: preset, ablations, overrides, output, device."""
    p.add_argument("--out", required=True, help="output folder (checkpoint.pt, log.csv)")
    p.add_argument("--preset", default="tiny", help="model preset: tiny (CPU) or paper (default tiny)")
    p.add_argument("--ablation", action="append", default=[], choices=("monocular", "canonical", "cube"),
                   help="an ablation switch of the paper (repeatable)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a model config field, e.g. --set train.steps=500 --set detector.rotation_head=true")
    p.add_argument("--steps", type=int, default=None, help="optimiser steps (overrides the preset)")
    p.add_argument("--batch-size", type=int, default=None, help="items per step (overrides the preset)")
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    p.add_argument("--device", default="cpu", help="torch device (cpu, cuda, cuda:1)")
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (default: torch's choice)")
    p.add_argument("--quiet", action="store_true")


def model_config(args, section: str):
    """The ModelConfig the arguments describe (``section``: "train_vae" or "train")."""

    # --set is parsed as the run config's is (lvs6d.config.fields): dotted keys, YAML values.
    over = parse_overrides(args.set)
    sec = over.setdefault(section, {})
    if not isinstance(sec, dict):
        raise ConfigError(f"--set {section}=...: {section} is a section; set its keys, e.g. {section}.steps=10")
    steps_key, epochs_key = f"{section}.steps", f"{section}.epochs"
    given = "--steps" if args.steps is not None else f"--set {steps_key}" if "steps" in sec else None
    if args.steps is not None:
        sec["steps"] = args.steps
    if args.batch_size is not None:
        sec["batch_size"] = args.batch_size
    # train.epochs > 0 (the paper preset: 24) replaces train.steps: an explicit step count wins
    # over the preset's epochs, and is refused beside explicit epochs.
    epochs_given = "epochs" in sec
    if given and not epochs_given:
        sec["epochs"] = 0
    cfg = build_preset(args.preset, ablations=tuple(args.ablation), overrides=over)
    if given and epochs_given and getattr(cfg, section).epochs > 0:
        raise ValueError(f"{given} {sec['steps']} and --set {epochs_key}={getattr(cfg, section).epochs}: give one "
                         f"of them ({epochs_key} > 0 replaces {steps_key})")
    return cfg


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train-vae", help="train the shape VAE (needs the model extra)",
                       description="Train the pose-aware shape VAE on DIR/shapes (lvs6d shapes DIR first); "
                                   "writes OUT/checkpoint.pt and OUT/log.csv.")
    p.add_argument("dir", help="dataset folder with shapes/")
    p.add_argument("--objects", default="train", choices=("train", "test", "all"),
                   help="whose shapes to train on: the seen (train) instances of objects.json (default), "
                        "the unseen (test) ones, or every file in shapes/")
    p.add_argument("--unseen-shapes", default=None, metavar="DIR2",
                   help="dataset folder whose unseen (test) instances' shapes the report measures "
                        "(default: DIR's own, when it has them)")
    add_model_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    cfg = model_config(args, "train_vae")   # a bad --set fails before torch is loaded
    require_model_extra("lvs6d train-vae", args.threads)
    from lvs6d.model.train.engine import TrainRun, train_vae

    res = train_vae(args.dir, args.out, cfg, objects=args.objects,
                    run=TrainRun(resume=args.resume, device=args.device, progress=None if args.quiet else print))
    print(f"train-vae: {res.steps} steps in {res.seconds:.1f} s, loss {res.last_losses.get('loss', float('nan')):.4f} "
          f"-> {res.checkpoint}")
    from lvs6d.model.report.vae_report import report_and_choose_iso

    report = report_and_choose_iso(args.dir, res.checkpoint, args.unseen_shapes)
    print(report.table())
    return 0

