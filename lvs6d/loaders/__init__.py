"""Reading an lvs6d dataset folder for training: the stereo torch dataset and its collate.

The folder itself is read through :mod:`lvs6d.dataset.reader` (typed records). Modules, in
dependency order: :mod:`~lvs6d.loaders.resize` (images, masks, depth, K and boxes resized together),
:mod:`~lvs6d.loaders.optional_torch`, :mod:`~lvs6d.loaders.collate` (``collate_stereo``),
:mod:`~lvs6d.loaders.stereo_dataset` (``StereoSceneDataset``). Importing this package does not
import torch; using the dataset does (the ``model`` extra).
"""

from lvs6d.loaders.collate import collate_stereo
from lvs6d.loaders.stereo_dataset import ItemContents, StereoSceneDataset, build_stereo_dataset

__all__ = ["ItemContents", "StereoSceneDataset", "build_stereo_dataset", "collate_stereo"]
