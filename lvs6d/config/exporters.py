"""The export formats of ``lvs6d export --format``: each name, its implementation, its options.

An exporter is a function ``export(root, out, *, split, options) -> ExportReport``
(:class:`lvs6d.export.report.ExportReport`; ``out`` None: its default place) and its options
dataclass is filled from the command's flags of the same name (``--min-visible-px`` ->
``min_visible_px``) and from ``--set KEY=VALUE``. To add a format, write its module and add one
``EXPORTERS.add`` line here (``docs/architecture.md``, "How to add an export format").
"""

from __future__ import annotations

from dataclasses import dataclass

from lvs6d.config.fields import option
from lvs6d.config.registry import Registry

EXPORTERS = Registry("export format", "--format")


@dataclass(frozen=True)
class CocoOptions:
    """``--format coco``."""

    min_visible_px: int = option(1, "export objects with at least this many visible pixels in that view", 1, 10**9)


@dataclass(frozen=True)
class UniprOptions:
    """``--format unipr``."""

    min_visible_px: int = option(1, "export objects with at least this many visible pixels in both views; a "
                                    "stereo pair with none is left out (UniPR's converter drops < 200)", 1, 10**9)
    copy: bool = option(False, "copy the images (default: hard link on the same filesystem, else copy)")
    symlink: bool = option(False, "symlink the images (relative links)")
    voxels: bool = option(False, "also write voxels/voxel_NAME.npz (query points, occupancy) from shapes/")
    overwrite: bool = option(False, "replace an earlier export of the split in --out")


@dataclass(frozen=True)
class BopParamsOptions:
    """``--format bop-params``."""

    name: str = option("lvs6d", "the dataset's name in bop_toolkit (its folder under the datasets path)")


@dataclass(frozen=True)
class WebdatasetOptions:
    """``--format webdataset``."""

    shard_size: int = option(1000, "stereo pairs per shard at most", 1, 10**9)
    max_shard_bytes: int = option(2**30, "bytes per shard at most (a pair larger than that gets a shard of its "
                                         "own); 0: no limit", 0, 2**62)


EXPORTERS.add("coco", "lvs6d.export.coco:run_coco_export", options=CocoOptions,
              doc="COCO instances per view, RLE visible masks (needs pycocotools)", default_out="DIR_coco")
EXPORTERS.add("unipr", "lvs6d.export.unipr:run_unipr_export", options=UniprOptions,
              doc="the UniPR authors' layout: s3d_data_{left,right}/, category_info.json, npz files",
              default_out="DIR_unipr")
EXPORTERS.add("bop-params", "lvs6d.export.bop_params:run_bop_params_export", options=BopParamsOptions,
              doc="bop_toolkit's dataset_params.py entry for DIR (every split), printed or written to --out",
              default_out="stdout")
EXPORTERS.add("webdataset", "lvs6d.export.webdataset:export_webdataset", options=WebdatasetOptions,
              doc="the split as tar shards for the webdataset library (one key per stereo pair, an index with "
                  "sha256 per shard; resumable)", default_out="DIR_shards")
