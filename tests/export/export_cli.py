"""Run ``lvs6d export ...`` through the command module itself (independent of cli.COMMANDS)."""

from __future__ import annotations

import argparse


def run_export(argv: list[str]) -> int:
    from lvs6d.commands import export

    parser = argparse.ArgumentParser(prog="lvs6d")
    export.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["export", *argv])
    return int(args.func(args))
