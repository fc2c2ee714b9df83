"""lvs6d: LVS6D-style stereo datasets for object pose and shape."""

__version__ = "0.1.0"
