"""Paired npz I/O: round trip, atomic write, clear errors."""

import numpy as np
import pytest

from lvs6d.shapes.inout import NPZ_KEYS, ShapeSamples, load_shape_samples, save_shape_samples, shape_path


def _samples(nq=100, ns=2048, seed=0):
    rng = np.random.default_rng(seed)
    return ShapeSamples(
        surface_points=rng.random((ns, 3), dtype=np.float32),
        surface_normals=rng.random((ns, 3), dtype=np.float32),
        query_points=rng.random((nq, 3), dtype=np.float32),
        occupancy=(rng.random(nq) > 0.5).astype(np.uint8),
        n_uniform=60, radius_mm=42.5)


def test_round_trip_keeps_keys_shapes_and_dtypes(tmp_path):
    s = _samples()
    path = save_shape_samples(shape_path(tmp_path, 12), s)
    assert path == tmp_path / "shapes" / "obj_000012.npz"
    with np.load(path) as z:
        assert sorted(z.files) == sorted(NPZ_KEYS)
        assert z["n_uniform"].shape == () and z["radius_mm"].dtype == np.float64
    t = load_shape_samples(path)
    for k in ("surface_points", "surface_normals", "query_points", "occupancy"):
        assert np.array_equal(getattr(s, k), getattr(t, k)) and getattr(t, k).dtype == getattr(s, k).dtype
    assert t.n_uniform == 60 and t.radius_mm == 42.5


def test_write_leaves_no_temporary_and_replaces_atomically(tmp_path):
    p = tmp_path / "obj_000001.npz"
    save_shape_samples(p, _samples(seed=1))
    save_shape_samples(p, _samples(seed=2))
    assert [q.name for q in tmp_path.iterdir()] == ["obj_000001.npz"]
    assert np.array_equal(load_shape_samples(p).query_points, _samples(seed=2).query_points)


def test_a_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    p = tmp_path / "obj_000001.npz"
    save_shape_samples(p, _samples(seed=1))

    def boom(*a, **k):
        raise OSError("disk full")
    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(OSError):
        save_shape_samples(p, _samples(seed=2))
    monkeypatch.undo()
    assert [q.name for q in tmp_path.iterdir()] == ["obj_000001.npz"]
    assert np.array_equal(load_shape_samples(p).query_points, _samples(seed=1).query_points)


def test_bad_files_name_themselves(tmp_path):
    bad = tmp_path / "obj_000003.npz"
    bad.write_bytes(b"not an npz")
    with pytest.raises(ValueError, match="obj_000003.npz"):
        load_shape_samples(bad)
    np.savez(tmp_path / "obj_000004.npz", surface_points=np.zeros((3, 3), np.float32))
    with pytest.raises(ValueError, match="missing keys"):
        load_shape_samples(tmp_path / "obj_000004.npz")


def test_dataclass_validates_dtypes():
    s = _samples()
    with pytest.raises(ValueError, match="occupancy"):
        ShapeSamples(s.surface_points, s.surface_normals, s.query_points,
                     s.occupancy.astype(np.float32), s.n_uniform, s.radius_mm)
    with pytest.raises(ValueError, match="n_uniform"):
        ShapeSamples(s.surface_points, s.surface_normals, s.query_points, s.occupancy, 1000, 1.0)
