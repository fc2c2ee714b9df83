"""The ``lvs6d`` command line: one subcommand per module of :mod:`lvs6d.commands`."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from lvs6d import __version__
from lvs6d.config import ConfigError

# Subcommand modules, in the order ``lvs6d --help`` lists them. A module that cannot be
# imported (a missing optional extra) is left out of the list rather than breaking the CLI.
COMMANDS = ("render", "sample", "validate", "shapes", "split", "stats", "preview", "export", "eval",
            "baseline", "status", "sim", "catalogue", "shape_pool",
            "train_vae", "train", "train_classifier", "predict", "describe",
            "assets", "hdri", "view", "merge_shards")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lvs6d", description="LVS6D-style stereo datasets for object pose and shape.")
    p.add_argument("--version", action="version", version=f"lvs6d {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            mod = importlib.import_module(f"lvs6d.commands.{name}")
        except ModuleNotFoundError as e:
            if e.name and e.name.startswith("lvs6d.commands"):
                continue  # not built yet
            raise
        mod.register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (ConfigError, ValueError, FileNotFoundError, RuntimeError, OSError) as e:
        if os.environ.get("LVS6D_DEBUG"):
            raise  # full traceback for developers
        print(f"lvs6d {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"lvs6d {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
