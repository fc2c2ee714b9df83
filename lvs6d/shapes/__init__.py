"""Shape samples in UniPR's spherical voxel space, and the dataset that serves them.

Modules, in dependency order: :mod:`~lvs6d.shapes.normalise` (the spherical and cubic
spaces), :mod:`~lvs6d.shapes.mesh_check` (closed or open), :mod:`~lvs6d.shapes.rays`,
:mod:`~lvs6d.shapes.winding` and :mod:`~lvs6d.shapes.capped` (the inside tests),
:mod:`~lvs6d.shapes.occupancy` (their interface and the choice),
:mod:`~lvs6d.shapes.sampling` (the samplers), :mod:`~lvs6d.shapes.generate` (``sample_shape``),
:mod:`~lvs6d.shapes.dataset_shapes` (a dataset folder over a process pool), :mod:`~lvs6d.shapes.preview` (a PNG to check by eye),
:mod:`~lvs6d.loaders.shape_dataset` (torch). The npz record and its I/O are a dataset file kind:
:mod:`lvs6d.dataset.shape_samples` (re-exported here).
"""

from lvs6d.dataset.shape_samples import ShapeSamples, load_shape_samples, save_shape_samples, shape_path
from lvs6d.shapes.generate import prepare_shape, sample_shape

__all__ = ["ShapeSamples", "load_shape_samples", "prepare_shape", "sample_shape",
           "save_shape_samples", "shape_path"]
