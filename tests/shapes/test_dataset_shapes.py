"""A dataset folder's shapes: every model, determinism over workers, errors that name files."""

import json

import numpy as np
import pytest

from lvs6d.dataset.shape_samples import load_shape_samples
from lvs6d.shapes.dataset_shapes import ShapeSampleError, ShapeSampling, list_models, model_rng, write_shapes

pytest.importorskip("open3d")
pytest.importorskip("igl")

SMALL = ShapeSampling(n_uniform=5000, n_near_per_level=2500)


def _arrays(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def test_every_model_gets_its_file_and_the_right_method(small_dataset):
    results = write_shapes(small_dataset, seed=3, sampling=SMALL)
    assert [r.obj_id for r in results] == [1, 2, 7]
    assert [r.status for r in results] == ["written"] * 3
    assert [r.method for r in results] == ["rays", "rays", "capped"]
    info = json.loads((small_dataset / "objects.json").read_text())
    for r in results:
        s = load_shape_samples(small_dataset / "shapes" / f"obj_{r.obj_id:06d}.npz")
        assert len(s.query_points) == 10_000 and s.n_uniform == 5000
        assert np.isclose(s.radius_mm, info[str(r.obj_id)]["sphere_radius_mm"], rtol=1e-6)
        assert not r.notes


@pytest.mark.slow
def test_one_and_two_workers_write_identical_files(small_dataset, tmp_path):
    import shutil

    other = tmp_path / "copy"
    shutil.copytree(small_dataset, other)
    write_shapes(small_dataset, seed=11, workers=1, sampling=SMALL)
    write_shapes(other, seed=11, workers=2, sampling=SMALL)
    for obj_id in (1, 2, 7):
        a = _arrays(small_dataset / "shapes" / f"obj_{obj_id:06d}.npz")
        b = _arrays(other / "shapes" / f"obj_{obj_id:06d}.npz")
        assert a.keys() == b.keys()
        assert all(np.array_equal(a[k], b[k]) for k in a)


def test_existing_files_are_skipped_unless_overwrite(small_dataset):
    write_shapes(small_dataset, seed=0, obj_ids=[1], sampling=SMALL)
    before = _arrays(small_dataset / "shapes" / "obj_000001.npz")
    again = write_shapes(small_dataset, seed=5, obj_ids=[1], sampling=SMALL)
    assert again[0].status == "skipped"
    assert np.array_equal(_arrays(small_dataset / "shapes" / "obj_000001.npz")["query_points"],
                          before["query_points"])
    write_shapes(small_dataset, seed=5, obj_ids=[1], overwrite=True, sampling=SMALL)
    after = _arrays(small_dataset / "shapes" / "obj_000001.npz")
    assert not np.array_equal(after["query_points"], before["query_points"])


def test_a_broken_model_fails_by_name_and_the_others_are_written(small_dataset):
    (small_dataset / "models" / "obj_000002.ply").write_bytes(b"ply\nformat garbage\n")
    results = {r.obj_id: r for r in write_shapes(small_dataset, seed=0, sampling=SMALL)}
    assert results[2].status == "failed"
    assert "obj_000002.ply" in results[2].error
    assert results[1].status == results[7].status == "written"
    assert not (small_dataset / "shapes" / "obj_000002.npz").exists()
    assert not list((small_dataset / "shapes").glob("*.tmp"))


def test_a_listed_model_without_its_file_is_named(small_dataset):
    (small_dataset / "models" / "obj_000007.ply").unlink()
    with pytest.raises(ShapeSampleError, match="obj_000007.ply"):
        list_models(small_dataset)


def test_a_wrong_watertight_flag_is_reported(small_dataset):
    info = json.loads((small_dataset / "objects.json").read_text())
    info["7"]["watertight"] = True
    (small_dataset / "objects.json").write_text(json.dumps(info))
    r = write_shapes(small_dataset, seed=0, obj_ids=[7], sampling=SMALL)[0]
    assert r.method == "capped" and any("watertight" in n for n in r.notes)


def test_model_rng_depends_on_seed_and_obj_id_only():
    assert model_rng(1, 2).random() == model_rng(1, 2).random()
    assert model_rng(1, 2).random() != model_rng(1, 3).random()
    assert model_rng(1, 2).random() != model_rng(2, 2).random()
