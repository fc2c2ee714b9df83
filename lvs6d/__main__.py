"""``python -m lvs6d``: the same command line as the ``lvs6d`` script."""

from lvs6d.cli import main

raise SystemExit(main())
