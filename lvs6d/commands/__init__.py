"""Subcommands of the ``lvs6d`` CLI: each module has ``register(subparsers)``."""
