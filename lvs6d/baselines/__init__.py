"""Baselines that write ``lvs6d-predictions`` files: an oracle (ground truth copied) and a
non-learned stereo method (SGBM depth, clusters above the table, a box and a hull each).

:data:`lvs6d.baselines.runner.BASELINES` maps a method name to its factory and
:func:`lvs6d.baselines.runner.run_baseline` runs one over a split.
"""
