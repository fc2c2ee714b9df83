"""The configuration options every run command shares: ``--config``, ``--set``, ``--seed``."""

from __future__ import annotations

import argparse
import re

from lvs6d.config import Config, build_config, merge, parse_overrides


def add_config_args(p: argparse.ArgumentParser) -> None:
    """Add ``--config`` and ``--set`` to a subcommand's parser."""
    p.add_argument("--config", default=None, metavar="YAML",
                   help="preset file (default: the embedded defaults, as in scenes/default.yaml)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override one config field, e.g. --set camera.baseline_m=0.12 (repeatable)")


def config_from_args(args: argparse.Namespace, extra: dict | None = None) -> Config:
    """The resolved config: preset, then ``extra`` (from dedicated flags), then ``--set``."""
    over = merge(extra or {}, parse_overrides(args.overrides))
    return build_config(args.config, over)


def parse_size(text: str) -> tuple[int, int] | None:
    """The two integers of an image-size option "AxB" (``--resolution 960x600``, ``--input-hw
    300x480``; spaces and a capital X allowed), or None when ``text`` is not of that form: the
    caller's message names its option and order."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    return (int(m.group(1)), int(m.group(2))) if m else None
