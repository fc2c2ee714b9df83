"""``lvs6d export --format webdataset``: the member layout, deterministic tar headers and bytes,
shard limits, atomic shards, resume after a kill, and the command line."""

from __future__ import annotations

import hashlib
import json
import tarfile

import pytest
from shards_cases import export, render_multi_dataset

import lvs6d.export.webdataset as W
from lvs6d.cli import main
from lvs6d.dataset import files as F
from lvs6d.dataset import shards as S
from lvs6d.dataset.layout import scene_dir
from lvs6d.dataset.reader import list_frames


@pytest.fixture(scope="module")
def multi(tmp_path_factory):
    return render_multi_dataset(tmp_path_factory.getbasetemp())


def _files(out):
    return {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.is_file()}


def test_members_are_the_dataset_files_under_their_keys(tiny_dataset, tmp_path):
    out = tmp_path / "shards"
    rep = export(tiny_dataset, out)
    index = json.loads((out / "train-index.json").read_text())
    assert rep.n_images == index["totals"]["pairs"] == 2 and index["totals"]["shards"] == 1
    frames, _ = list_frames(tiny_dataset, "train")
    with tarfile.open(out / "train-000000.tar") as tar:
        members = tar.getmembers()
        names = [m.name for m in members]
        assert names == sorted(names)
        for m in members:   # deterministic headers: regular file, 0644, 0:0, no names, mtime 0, no pax
            assert (m.type, m.mode, m.uid, m.gid, m.uname, m.gname, m.mtime, m.pax_headers) == \
                (tarfile.REGTYPE, 0o644, 0, 0, "", "", 0, {})
        data = {m.name: tar.extractfile(m).read() for m in members}
    for ref in frames:
        key = S.pair_key(ref.scene_id, ref.im_id)
        sdir = scene_dir(tiny_dataset, "train", ref.scene_id)
        rec = json.loads(data[f"{key}.json"])
        n = len(rec["scene_gt_lvs6d"])
        assert sorted(k.partition(".")[2] for k in data if k.startswith(key + ".")) == \
            S.required_suffixes(n, stereo_gt=False)
        for view in ("left", "right"):
            assert data[f"{key}.{view}.png"] == F.rgb_path(sdir, ref.im_id, view).read_bytes()
            assert data[f"{key}.depth_{view}.png"] == F.depth_path(sdir, ref.im_id, view).read_bytes()
            for g in range(n):
                for kind, visible in (("mask", False), ("mask_visib", True)):
                    assert data[f"{key}.{kind}_{view}.{g:06d}.png"] == \
                        F.mask_path(sdir, ref.im_id, g, view, visible=visible).read_bytes()
        gt = json.loads(F.scene_json_path(sdir, "scene_gt", "right").read_text())[str(ref.im_id)]
        assert rec["scene_gt"]["right"] == gt and (rec["scene_id"], rec["im_id"]) == (ref.scene_id, ref.im_id)
        cats = {c["name"]: c["id"] for c in json.loads((tiny_dataset / "categories.json").read_text())}
        assert [o["category_id"] for o in rec["objects"]] == [cats[e["category"]] for e in rec["scene_gt_lvs6d"]]
    # The index: per shard its counts, keys, size and sha256; the sidecars' digests.
    entry = index["shards"][0]
    blob = (out / "train-000000.tar").read_bytes()
    assert entry["bytes"] == len(blob) and entry["sha256"] == hashlib.sha256(blob).hexdigest()
    assert (entry["pairs"], entry["members"]) == (2, len(members))
    assert (entry["first_key"], entry["last_key"]) == ("000000_000000", "000000_000001")
    meta = (out / "train-meta.json").read_bytes()
    assert index["meta"]["sha256"] == hashlib.sha256(meta).hexdigest()
    assert json.loads(meta)["camera"] == json.loads((tiny_dataset / "camera.json").read_text())
    assert index["shapes"]["bytes"] == (out / "train-shapes.npy").stat().st_size
    assert not list(out.glob(".*")), "no temporary or partial file is left"


def test_two_exports_are_byte_identical_and_limits_hold(multi, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    export(multi, a, shard_size=2)
    export(multi, b, shard_size=2)
    fa, fb = _files(a), _files(b)
    assert sorted(fa) == ["train-000000.tar", "train-000001.tar", "train-000002.tar", "train-index.json",
                          "train-meta.json"]    # no shapes/ in this dataset: no shape points
    assert fa == fb
    assert [e["pairs"] for e in json.loads(fa["train-index.json"])["shards"]] == [2, 2, 2]
    # max_shard_bytes: a shard closes before the pair that would make it larger; a pair larger
    # than the limit gets a shard of its own.
    limit = json.loads(fa["train-index.json"])["shards"][0]["bytes"]      # pairs 0 and 1 fit exactly
    for n, max_bytes in enumerate((limit, 1)):
        c = tmp_path / f"c{n}"
        export(multi, c, shard_size=1000, max_shard_bytes=max_bytes)
        entries = json.loads((c / "train-index.json").read_text())["shards"]
        assert all(e["bytes"] <= max_bytes or e["pairs"] == 1 for e in entries)
        assert all(e["bytes"] == (c / e["name"]).stat().st_size for e in entries)
        assert sum(e["pairs"] for e in entries) == 6
        assert entries[0]["pairs"] == (2 if max_bytes == limit else 1) and (max_bytes == limit or len(entries) == 6)


def test_a_killed_export_leaves_no_torn_shard_and_a_rerun_gives_the_same_bytes(multi, tmp_path, monkeypatch):
    ref, out = tmp_path / "ref", tmp_path / "out"
    export(multi, ref, shard_size=2)
    calls = {"n": 0}
    real = W._add_member

    def dying(tar, name, data):
        if name.startswith("000001_"):          # the first member of the second shard
            calls["n"] += 1
            raise KeyboardInterrupt("killed")
        real(tar, name, data)

    monkeypatch.setattr(W, "_add_member", dying)
    with pytest.raises(KeyboardInterrupt):
        export(multi, out, shard_size=2)
    assert calls["n"] == 1
    left = sorted(p.name for p in out.iterdir())
    assert left == [".train-index.json.partial", "train-000000.tar", "train-meta.json"], left
    assert (out / "train-000000.tar").read_bytes() == (ref / "train-000000.tar").read_bytes()
    # What a SIGKILL leaves (no clean-up ran): a temporary shard; the next run removes it.
    (out / ".train-000001.tar.tmp-123-abcd").write_bytes(b"half a shard")
    monkeypatch.setattr(W, "_add_member", real)
    rep = export(multi, out, shard_size=2)
    assert "2 written, 1 kept from an earlier run" in rep.summary
    assert _files(out) == _files(ref) and not list(out.glob(".*"))


def test_a_rerun_rewrites_changed_shards_only_and_drops_stale_ones(multi, tmp_path):
    out = tmp_path / "out"
    export(multi, out, shard_size=2)
    good = _files(out)
    blob = bytearray(good["train-000001.tar"])
    blob[700] ^= 1
    (out / "train-000001.tar").write_bytes(bytes(blob))
    rep = export(multi, out, shard_size=2)
    assert "1 written, 2 kept" in rep.summary and _files(out) == good
    rep = export(multi, out, shard_size=3)       # another plan: every shard rewritten, the third one removed
    assert "2 written" in rep.summary and "kept" not in rep.summary
    assert sorted(p.name for p in out.glob("*.tar")) == ["train-000000.tar", "train-000001.tar"]


def test_the_command_line_exports_with_shard_size(tiny_dataset, tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["export", str(tiny_dataset), "--format", "webdataset", "--out", str(out), "--shard-size", "1"]) == 0
    assert "OK: webdataset export of split 'train': 2 stereo pairs in 2 shards (2 written)" in capsys.readouterr().out
    assert main(["export", str(tiny_dataset), "--format", "webdataset", "--out", str(out),
                 "--set", "max_shard_bytes=-1"]) == 2
    assert "max_shard_bytes" in capsys.readouterr().err
    assert main(["export", str(tiny_dataset), "--format", "webdataset", "--out", str(out), "--split", "test"]) == 2
    assert "test: no such split folder" in capsys.readouterr().err


def test_tar_size_is_what_tarfile_writes(tmp_path):
    sizes = [0, 1, 511, 512, 513, 10240]
    members = tuple((f"000000_000000.m{i}", S.SourceMember(f"m{i}", None, b"a" * n, n)) for i, n in enumerate(sizes))
    shard = W.PlannedShard(index=0, name="x-000000.tar", keys=("000000_000000",), members=members,
                           size=W.tar_size(sizes), plan="")
    size, _ = W.write_shard(tmp_path, shard)
    assert size == (tmp_path / "x-000000.tar").stat().st_size == shard.size
