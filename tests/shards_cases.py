"""Shared by the shard tests (tests/export/test_webdataset.py, tests/loaders/test_shards.py,
tests/dataset/test_shards.py): a 3-scene dataset with stereo ground truth and camera effects
(no shape samples), rendered once per session, an export helper and exact item comparison."""

from __future__ import annotations

from pathlib import Path

from lvs6d.config.exporters import WebdatasetOptions
from lvs6d.export.webdataset import export_webdataset
from lvs6d.loaders.items import ItemContents

REPO = Path(__file__).resolve().parents[1]

# Everything a pair can give but shape samples: what the loader comparisons read.
EVERYTHING = ItemContents(with_masks=True, with_depth=True, with_stereo_gt=True, with_camera_effects=True,
                          with_shape_points=False)


def render_multi_dataset(base: Path) -> Path:
    """3 scenes x 2 pairs, 320 x 200, output.stereo_gt and effects.enabled, into ``base/multi_lvs6d``
    unless a previous fixture of this session did."""
    from lvs6d.cli import main

    root = base / "multi_lvs6d"
    if (root / ".fixture_ready").is_file():
        return root
    assert main(["render", "--config", str(REPO / "scenes" / "small.yaml"), "--out", str(root), "--scenes", "3",
                 "--quiet", "--set", "objects.instances_per_category=1", "--set", "output.stereo_gt=true",
                 "--set", "effects.enabled=true"]) == 0
    (root / ".fixture_ready").write_text("ok\n")
    return root


def export(root: Path, out: Path, split: str = "train", **options):
    return export_webdataset(root, out, split=split, options=WebdatasetOptions(**options))


def assert_items_equal(a, b, where: str = "item") -> None:
    """Exactly equal items: the same keys, and per tensor the same dtype, shape and values."""
    import torch

    if isinstance(a, dict):
        assert isinstance(b, dict) and sorted(a) == sorted(b), f"{where}: keys {sorted(a)} != {sorted(b)}"
        for k in a:
            assert_items_equal(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor), where
        assert a.dtype == b.dtype and a.shape == b.shape, f"{where}: {a.dtype} {tuple(a.shape)} != {b.dtype} {tuple(b.shape)}"
        assert torch.equal(a, b), f"{where}: values differ"
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"
