"""ShardStereoDataset: item for item the items of StereoSceneDataset, read by the webdataset
library from local paths, URL specs and http://; splitting over DataLoader workers and ranks
(every pair once), shuffle buffers, and orders fixed by the seed and epoch."""

from __future__ import annotations

import functools
import http.server
import threading
from collections import Counter

import numpy as np
import pytest

torch = pytest.importorskip("torch")
wds = pytest.importorskip("webdataset")

from shards_cases import EVERYTHING, assert_items_equal, export  # noqa: E402

from lvs6d.dataset import files as F  # noqa: E402
from lvs6d.dataset import shards as S  # noqa: E402
from lvs6d.dataset.layout import scene_dir  # noqa: E402
from lvs6d.loaders import ItemContents, ShardStereoDataset, StereoSceneDataset, StreamOptions  # noqa: E402
from lvs6d.loaders.items import item_tensors  # noqa: E402


@pytest.fixture(scope="module")
def multi_shards(multi, tmp_path_factory):
    """The 6 pairs of the 3-scene dataset, one pair per shard."""
    out = tmp_path_factory.mktemp("multi_shards")
    export(multi, out, shard_size=1)
    return out


@pytest.fixture(scope="module")
def tiny_shards(tiny_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny_shards")
    export(tiny_dataset, out, shard_size=1)
    return out


def _by_pair(ds: StereoSceneDataset) -> dict:
    return {(ds.frame(i).scene_id, ds.frame(i).im_id): i for i in range(len(ds))}


def _key(item) -> tuple[int, int]:
    return int(item["scene_id"]), int(item["im_id"])


def _compare_all(folder: StereoSceneDataset, shards: ShardStereoDataset) -> int:
    where = _by_pair(folder)
    seen = []
    for item in shards:
        seen.append(_key(item))
        assert_items_equal(item, folder[where[_key(item)]], f"pair {_key(item)}")
    assert sorted(seen) == sorted(where)
    return len(seen)


@pytest.mark.parametrize("resize", [None, (100, 160)])
def test_items_equal_the_folder_datasets_items(tiny_dataset, tiny_shards, resize):
    kw = dict(resize=resize, contents=ItemContents(with_masks=True, with_depth=True), min_visible_px=0,
              n_shape_points=512)
    shards = ShardStereoDataset(tiny_shards, **kw)
    assert isinstance(shards, torch.utils.data.IterableDataset) and shards.n_pairs == 2
    assert _compare_all(StereoSceneDataset(tiny_dataset, **kw), shards) == 2
    assert shards.image_size_hw == (resize or (200, 320))


def test_items_equal_with_stereo_ground_truth_and_camera_effects(multi, multi_shards):
    kw = dict(contents=EVERYTHING, min_visible_px=200, visible_in="both")
    assert _compare_all(StereoSceneDataset(multi, **kw), ShardStereoDataset(multi_shards, **kw)) == 6


def test_the_plain_webdataset_library_reads_the_members(multi, multi_shards):
    urls = [str(multi_shards / f"train-{i:06d}.tar") for i in range(6)]
    samples = list(wds.WebDataset(urls, shardshuffle=False).decode())    # the default decoders: json -> dict
    assert [s["__key__"] for s in samples] == [S.pair_key(s, i) for s in range(3) for i in range(2)]
    rgb8 = wds.imagehandler("rgb8")
    folder = StereoSceneDataset(multi, contents=EVERYTHING, min_visible_px=0)
    shards = ShardStereoDataset(multi_shards, contents=EVERYTHING, min_visible_px=0)
    where = _by_pair(folder)
    for s in samples:
        rec = s["json"]
        sdir = scene_dir(multi, "train", rec["scene_id"])
        n = len(rec["scene_gt_lvs6d"])
        assert sorted(k for k in s if not k.startswith("__")) == S.required_suffixes(n, stereo_gt=True)
        left = rgb8("png", s["left.png"])                              # decoded by PIL, through webdataset
        assert left.dtype == np.uint8 and np.array_equal(left, F.load_rgb(sdir, rec["im_id"], "left"))
        assert s["disparity_right.png"] == F.disparity_path(sdir, rec["im_id"], "right").read_bytes()
        # The same sample (its JSON decoded by webdataset), built by lvs6d, is the folder's item.
        item = item_tensors(shards._builder.arrays(S.ShardPair(s)))
        assert_items_equal(item, folder[where[(rec["scene_id"], rec["im_id"])]], f"pair {s['__key__']}")


def test_sources_urls_and_http(multi, multi_shards):
    kw = dict(contents=ItemContents(with_shape_points=False), min_visible_px=0)
    ref = sorted(_key(it) for it in ShardStereoDataset(multi_shards, **kw))
    spec = str(multi_shards / "train-{000000..000005}.tar")
    assert sorted(_key(it) for it in ShardStereoDataset(spec, **kw)) == ref
    assert sorted(_key(it) for it in ShardStereoDataset(str(multi_shards / "train-index.json"), **kw)) == ref
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(multi_shards))
    handler.log_message = lambda *a: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        url = f"http://127.0.0.1:{server.server_address[1]}"
        got = sorted(_key(it) for it in ShardStereoDataset(f"{url}/train-index.json", **kw))
        assert got == ref
        got = sorted(_key(it) for it in ShardStereoDataset(f"{url}/train-{{000000..000005}}.tar", **kw))
        assert got == ref
    finally:
        server.shutdown()


def _keys(ds, workers: int) -> list[tuple[int, int]]:
    loader = torch.utils.data.DataLoader(ds, batch_size=None, num_workers=workers)
    return [_key(it) for it in loader]


def test_two_dataloader_workers_with_shuffle_give_every_pair_once(multi_shards):
    ds = ShardStereoDataset(multi_shards, contents=ItemContents(with_shape_points=False), min_visible_px=0,
                            stream=StreamOptions(shuffle_buffer=3, seed=7))
    keys = _keys(ds, 2)
    assert len(keys) == 6 and set(keys) == {(s, i) for s in range(3) for i in range(2)}


@pytest.mark.parametrize("split_by, shard_size", [("shard", 1), ("pair", 6)])
def test_two_ranks_times_two_workers_partition_the_pairs(multi, multi_shards, tmp_path, split_by, shard_size):
    src = multi_shards if shard_size == 1 else tmp_path
    if shard_size != 1:
        export(multi, tmp_path, shard_size=shard_size)      # one shard: only pair splitting feeds 4 slots
    per_rank = []
    for rank in (0, 1):
        ds = ShardStereoDataset(src, contents=ItemContents(with_shape_points=False), min_visible_px=0,
                                stream=StreamOptions(shuffle_buffer=2, seed=3, rank=rank, world_size=2,
                                                     split_by=split_by))
        per_rank.append(_keys(ds, 2))
    union = Counter(per_rank[0] + per_rank[1])
    assert set(union) == {(s, i) for s in range(3) for i in range(2)} and set(union.values()) == {1}
    assert all(per_rank), "every rank gets pairs"


def test_the_order_is_fixed_by_seed_and_epoch(multi_shards):
    def order(seed: int, epoch: int, workers: int = 0) -> list:
        ds = ShardStereoDataset(multi_shards, contents=ItemContents(with_shape_points=False), min_visible_px=0,
                                stream=StreamOptions(shuffle_buffer=4, seed=seed))
        ds.set_epoch(epoch)
        return _keys(ds, workers) if workers else [_key(it) for it in ds]

    first = order(1, 0)
    assert first == order(1, 0) and sorted(first) == sorted(order(1, 1))
    assert order(1, 1) != first and order(2, 0) != first
    assert order(1, 0, workers=2) == order(1, 0, workers=2)
    plain = ShardStereoDataset(multi_shards, contents=ItemContents(with_shape_points=False), min_visible_px=0)
    assert [_key(it) for it in plain] == [(s, i) for s in range(3) for i in range(2)]    # file order


def test_asking_for_what_the_shards_lack_fails_in_the_constructor(tiny_shards, multi_shards):
    with pytest.raises(FileNotFoundError, match="no stereo ground truth"):
        ShardStereoDataset(tiny_shards, contents=ItemContents(with_stereo_gt=True))
    with pytest.raises(FileNotFoundError, match="no shape points"):
        ShardStereoDataset(multi_shards)                       # the dataset had no shapes/
    with pytest.raises(ValueError, match="need at least n_shape_points=4096"):
        ShardStereoDataset(tiny_shards, n_shape_points=4096)
    with pytest.raises(ValueError, match="rank 2 of world_size 2"):
        StreamOptions(rank=2, world_size=2)
