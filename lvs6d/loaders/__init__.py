"""Reading an lvs6d dataset folder for training: the stereo torch dataset and its collate.

The folder itself is read through :mod:`lvs6d.dataset.reader` (typed records). Modules, in
dependency order: :mod:`~lvs6d.loaders.resize` (images, masks, depth, K and boxes resized together),
:mod:`~lvs6d.loaders.optional_torch`, :mod:`~lvs6d.loaders.collate` (``collate_stereo``),
:mod:`~lvs6d.loaders.items` (one pair's item, shared by both datasets),
:mod:`~lvs6d.loaders.stereo_dataset` (``StereoSceneDataset``, a dataset folder),
:mod:`~lvs6d.loaders.shards` (``ShardStereoDataset``, a shard set streamed by the ``webdataset``
library). Importing this package does not import torch or webdataset; using the datasets does
(the ``model`` and ``shards`` extras).
"""

from lvs6d.loaders.collate import collate_stereo
from lvs6d.loaders.shards import ShardStereoDataset, StreamOptions
from lvs6d.loaders.stereo_dataset import ItemContents, StereoSceneDataset, build_stereo_dataset

__all__ = ["ItemContents", "ShardStereoDataset", "StereoSceneDataset", "StreamOptions", "build_stereo_dataset",
           "collate_stereo"]
