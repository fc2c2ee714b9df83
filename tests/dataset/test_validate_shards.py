"""``lvs6d validate`` on a shard set: a fresh export passes; a truncated shard, a changed byte, a
missing shard, a member missing from a pair and a pair's broken JSON each give one clear line
naming the shard (and the member) and exit status 1 (as for a dataset folder)."""

from __future__ import annotations

import hashlib
import io
import json
import shutil
import tarfile

import pytest
from shards_cases import export

from lvs6d.cli import main
from lvs6d.dataset.shards import is_shard_set, shard_samples, validate_shard_set


@pytest.fixture(scope="module")
def shards(tiny_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("shards")
    export(tiny_dataset, out, shard_size=1)
    return out


@pytest.fixture
def copy(shards, tmp_path):
    dst = tmp_path / "copy"
    shutil.copytree(shards, dst)
    return dst


def _validate(path, capsys) -> tuple[int, list[str]]:
    rc = main(["validate", str(path)])
    return rc, capsys.readouterr().out.splitlines()


def _errors(lines: list[str]) -> list[str]:
    return [line for line in lines if line.startswith("error: ")]


def test_a_fresh_export_passes_as_a_folder_and_as_an_index(shards, tiny_dataset, capsys):
    for path in (shards, shards / "train-index.json"):
        rc, lines = _validate(path, capsys)
        assert rc == 0, lines
        assert lines[-1].startswith(f"OK: shard set {path}: 1 index(es), 2 shards, 2 pairs, ")
    assert is_shard_set(shards) and not is_shard_set(tiny_dataset)
    rep = validate_shard_set(shards)
    assert rep.ok and rep.members == json.loads((shards / "train-index.json").read_text())["totals"]["members"]


def test_a_truncated_shard(copy, capsys):
    p = copy / "train-000001.tar"
    p.write_bytes(p.read_bytes()[:40000])
    rc, lines = _validate(copy, capsys)
    assert rc == 1 and lines[-1].startswith("FAILED: shard set")
    errors = _errors(lines)
    assert errors[0] == f"error: {p}: 40000 bytes, train-index.json says {_entry(copy, 1)['bytes']} (truncated or " \
                        "changed after the export)"
    assert len(errors) == 2 and errors[1].startswith(f"error: {p}: truncated: ends inside member ")
    q = copy / "train-000000.tar"           # cut just after a member: the next header is incomplete
    with tarfile.open(q) as tar:
        m = tar.getmembers()[2]
    q.write_bytes(q.read_bytes()[:m.offset_data + -(-m.size // 512) * 512 + 100])    # 100 bytes of the 4th header
    rc, lines = _validate(copy, capsys)
    assert rc == 1 and f"error: {q}: truncated: ends after member 3 ({m.name}) without the end-of-archive blocks" \
        in _errors(lines)


def test_a_changed_byte(copy, capsys):
    p = copy / "train-000000.tar"
    blob = bytearray(p.read_bytes())
    blob[3000] ^= 0x01            # inside the first member's data: the tar still reads
    p.write_bytes(bytes(blob))
    rc, lines = _validate(copy, capsys)
    assert rc == 1
    assert _errors(lines) == [f"error: {p}: sha256 {hashlib.sha256(blob).hexdigest()[:16]}..., train-index.json says "
                              f"{_entry(copy, 0)['sha256'][:16]}... (changed after the export)"]


def test_a_missing_shard(copy, capsys):
    (copy / "train-000001.tar").unlink()
    rc, lines = _validate(copy, capsys)
    assert rc == 1
    assert _errors(lines) == [f"error: {copy / 'train-000001.tar'}: missing (shard 1 listed in train-index.json)"]


def _entry(folder, n: int) -> dict:
    return json.loads((folder / "train-index.json").read_text())["shards"][n]


def _rewrite(folder, n: int, edit) -> None:
    """Shard ``n`` rewritten with its members edited (name -> bytes), and the index updated to
    match, so that only the member checks can find what changed."""
    p = folder / f"train-{n:06d}.tar"
    members = {}
    for s in shard_samples(p):
        members.update({f"{s['__key__']}.{k}": v for k, v in s.items() if not k.startswith("__")})
    edit(members)
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w", format=tarfile.USTAR_FORMAT) as tar:
        for name in sorted(members):
            ti = tarfile.TarInfo(name)
            ti.size = len(members[name])
            tar.addfile(ti, io.BytesIO(members[name]))
    p.write_bytes(buf.getvalue())
    index = json.loads((folder / "train-index.json").read_text())
    e = index["shards"][n]
    index["totals"]["members"] += len(members) - e["members"]
    index["totals"]["bytes"] += len(buf.getvalue()) - e["bytes"]
    e.update(members=len(members), bytes=len(buf.getvalue()), sha256=hashlib.sha256(buf.getvalue()).hexdigest())
    (folder / "train-index.json").write_text(json.dumps(index))


def test_a_member_missing_from_a_pair(copy, capsys):
    _rewrite(copy, 0, lambda m: m.pop("000000_000000.mask_visib_right.000001.png"))
    rc, lines = _validate(copy, capsys)
    assert rc == 1
    n = len(json.loads(next(shard_samples(copy / "train-000000.tar"))["json"])["scene_gt_lvs6d"])
    assert _errors(lines) == [f"error: {copy / 'train-000000.tar'}: 000000_000000.mask_visib_right.000001.png: "
                              f"missing (the pair has {n} objects)"]


def test_a_pair_whose_json_does_not_parse(copy, capsys):
    def edit(m):
        m["000000_000001.json"] = m["000000_000001.json"][:-20]
    _rewrite(copy, 1, edit)
    rc, lines = _validate(copy, capsys)
    assert rc == 1
    errors = _errors(lines)
    assert len(errors) == 1 and errors[0].startswith(
        f"error: {copy / 'train-000001.tar'}: 000000_000001.json: not valid JSON (")


def test_an_unlisted_shard_and_a_temporary_file_are_warnings(copy, capsys):
    shutil.copy(copy / "train-000001.tar", copy / "train-000002.tar")
    (copy / ".train-000002.tar.tmp-1-ab").write_bytes(b"x")
    rc, lines = _validate(copy, capsys)
    assert rc == 0
    assert [line.split(": ", 2)[2] for line in lines if line.startswith("warning: ")] == [
        "temporary file of an unfinished export (the next export removes it)",
        "a shard of split 'train' that train-index.json does not list (ignored)"]
