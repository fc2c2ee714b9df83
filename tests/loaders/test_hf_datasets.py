"""Hugging Face ``datasets`` reads an exported shard set through its own ``webdataset`` builder
(offline, a fresh cache): the same keys, the same member bytes, and pair by pair the folder
loader's items."""

from __future__ import annotations

import os

import pytest

# Before datasets is imported: it reads these once.
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
datasets = pytest.importorskip("datasets")
torch = pytest.importorskip("torch")

from shards_cases import EVERYTHING, assert_items_equal, export  # noqa: E402

from lvs6d.dataset import shards as S  # noqa: E402
from lvs6d.loaders import ShardStereoDataset, StereoSceneDataset  # noqa: E402
from lvs6d.loaders.hf_datasets import first_record, load_shards_with_datasets, row_sample, shard_features  # noqa: E402
from lvs6d.loaders.items import item_tensors  # noqa: E402


@pytest.fixture(scope="module")
def shards(multi, tmp_path_factory):
    out = tmp_path_factory.mktemp("hf_shards")
    export(multi, out, shard_size=4)        # 6 pairs: shards of 4 and 2
    return out


def test_load_dataset_webdataset_gives_the_members_and_the_folder_items(multi, shards, tmp_path):
    files = [str(shards / "train-000000.tar"), str(shards / "train-000001.tar")]
    # The plain builder call; the columns are every member a pair of up to 6 objects can have.
    rows = datasets.load_dataset("webdataset", data_files={"train": files}, split="train",
                                 features=shard_features(6, stereo_gt=True, record=first_record(files[0])),
                                 cache_dir=str(tmp_path / "cache"))
    members = {s["__key__"]: s for f in files for s in S.shard_samples(f)}
    assert [r["__key__"] for r in rows] == sorted(members) and len(rows) == 6
    folder = StereoSceneDataset(multi, contents=EVERYTHING, min_visible_px=0)
    where = {(folder.frame(i).scene_id, folder.frame(i).im_id): i for i in range(len(folder))}
    builder = ShardStereoDataset(shards, contents=EVERYTHING, min_visible_px=0)._builder
    for row in rows:
        sample = row_sample(row)
        want = members[row["__key__"]]
        n = len(S.parse_json(want["json"], "json")["scene_gt_lvs6d"])
        assert sorted(k for k in sample if not k.startswith("__")) == S.required_suffixes(n, stereo_gt=True)
        for k, v in want.items():          # every PNG member byte for byte, the JSON as its values
            if k.endswith(".png"):
                assert sample[k] == v, k
        assert sample["json"] == S.parse_json(want["json"], "json")     # numbers exact (float64 fields)
        pair = S.ShardPair(sample)
        assert_items_equal(item_tensors(builder.arrays(pair)), folder[where[(pair.scene_id, pair.im_id)]],
                           f"pair {row['__key__']}")


def test_load_shards_with_datasets_reads_the_index_and_meta(shards, tmp_path):
    rows = load_shards_with_datasets(shards, cache_dir=tmp_path / "cache")
    assert [r["__key__"] for r in rows] == [S.pair_key(s, i) for s in range(3) for i in range(2)]
    assert "mask_visib_right.000005.png" in rows.features      # small.yaml: scene.objects_max 6
