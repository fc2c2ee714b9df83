"""BOP file I/O: round trips, atomic writes, and clear errors on a full disk."""

import errno
import json
import os
import subprocess

import numpy as np
import pytest
import trimesh

from lvs6d import atomic
from lvs6d.atomic import WriteError
from lvs6d.dataset.bop_io import (
    depth_to_png_values,
    dumps_json,
    load_depth,
    load_json,
    load_ply,
    load_png,
    save_depth,
    save_json,
    save_ply_mm,
    save_png,
)


def test_json_round_trip_keeps_bop_structure(tmp_path):
    gt = {"0": [{"obj_id": 3, "cam_R_m2c": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], "cam_t_m2c": [1.5, -2.25, 812.125]}],
          "1": []}
    p = tmp_path / "scene_gt.json"
    save_json(p, gt)
    assert load_json(p) == gt
    assert load_json(p, keys_to_int=True) == {0: gt["0"], 1: []}
    # BOP-style: flat numeric lists on one line, valid JSON for any reader.
    text = p.read_text()
    assert '"cam_R_m2c": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0]' in text
    assert json.loads(text) == gt


def test_dumps_json_handles_numpy():
    d = {"a": np.float64(1.25), "b": np.int64(3), "c": np.arange(3)}
    assert json.loads(dumps_json(d)) == {"a": 1.25, "b": 3, "c": [0, 1, 2]}


def test_png_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (7, 9, 3), dtype=np.uint8)
    save_png(tmp_path / "a.png", rgb)
    np.testing.assert_array_equal(load_png(tmp_path / "a.png"), rgb)
    m = (rng.uniform(size=(7, 9)) > 0.5).astype(np.uint8) * 255
    save_png(tmp_path / "m.png", m)
    np.testing.assert_array_equal(load_png(tmp_path / "m.png"), m)
    with pytest.raises(ValueError, match="uint8 or uint16"):
        save_png(tmp_path / "f.png", rgb.astype(np.float32))


def test_depth_round_trip_and_range(tmp_path):
    d = np.array([[0.0, 0.5, 1.23456], [6.5535, 6.6, np.nan]])
    v = depth_to_png_values(d, 0.1)
    assert v.dtype == np.uint16
    assert v.tolist() == [[0, 5000, 12346], [65535, 0, 0]]  # beyond range -> 0, never clipped
    save_depth(tmp_path / "d.png", d, 0.1)
    back = load_depth(tmp_path / "d.png", 0.1)
    assert np.all(np.abs(back[0, 1:] - d[0, 1:]) <= 0.05e-3 + 1e-12)  # half a 0.1 mm step
    assert back[1, 1] == 0 and back[1, 2] == 0


def test_ply_mm_round_trip(tmp_path):
    m = trimesh.creation.box([40.0, 20.0, 10.0])
    colors = np.tile([[10, 200, 30]], (len(m.vertices), 1)).astype(np.uint8)
    save_ply_mm(tmp_path / "obj_000001.ply", m.vertices, m.faces, colors)
    back = load_ply(tmp_path / "obj_000001.ply")
    np.testing.assert_allclose(back.vertices, m.vertices, atol=1e-4)
    np.testing.assert_array_equal(back.faces, m.faces)
    np.testing.assert_array_equal(back.visual.vertex_colors[:, :3], colors)


def test_failed_write_names_file_and_keeps_old_content(tmp_path, monkeypatch):
    p = tmp_path / "scene_gt.json"
    save_json(p, {"old": 1})

    def full(*a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(atomic.os, "replace", full)
    with pytest.raises(WriteError) as e:
        save_json(p, {"new": 2})
    assert str(p) in str(e.value) and "No space left" in str(e.value)
    assert load_json(p) == {"old": 1}
    assert sorted(x.name for x in tmp_path.iterdir()) == ["scene_gt.json"]  # no partial file left


def test_real_full_disk(tmp_path):
    mnt = tmp_path / "small"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a size-limited tmpfs here: {r.stderr.decode().strip()}")
    try:
        big = np.random.default_rng(0).integers(0, 256, (200, 200, 3), dtype=np.uint8)
        with pytest.raises(WriteError) as e:
            save_png(mnt / "rgb" / "000000.png", big, compression=0)
        assert "000000.png" in str(e.value) and "No space left" in str(e.value)
        assert not any(p.is_file() for p in mnt.rglob("*"))
    finally:
        subprocess.run(["umount", str(mnt)], check=False)
