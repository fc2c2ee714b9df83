"""Checkpoint files and the bundled weights: reading them safely (``weights_only``), writing them
atomically, packing them for shipping. Above :mod:`lvs6d.model.nets` (it builds the networks a
file describes), below inference and training.
"""
