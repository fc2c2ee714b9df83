"""The shape pool: new procedural instances as a shape-only folder that train-vae reads."""

from __future__ import annotations

import numpy as np

from lvs6d.catalogue.base import ObjectKey
from lvs6d.catalogue.procedural import ProceduralCatalogue
from lvs6d.catalogue.shape_pool import POOL_CATALOGUE_SEED, write_shape_pool
from lvs6d.dataset.files import load_objects
from lvs6d.dataset.shape_samples import load_shape_samples
from lvs6d.loaders.shape_dataset import shape_sample_paths
from lvs6d.shapes.dataset_shapes import ShapeSampling

SMALL = ShapeSampling(n_uniform=2000, n_near_per_level=1000)


def test_pool_writes_train_shapes_of_its_own_catalogue_seed(tmp_path):
    res = write_shape_pool(tmp_path, instances_per_category=2, categories=("ball", "fork"), sampling=SMALL)
    assert [r.obj_id for r in res] == [1, 2, 3, 4] and all(r.written for r in res)
    objects = load_objects(tmp_path)
    assert [(o.category, o.instance, o.split) for o in objects.values()] == [
        ("ball", "0000", "train"), ("ball", "0001", "train"), ("fork", "0000", "train"), ("fork", "0001", "train")]
    paths = shape_sample_paths(tmp_path, "train")
    assert len(paths) == 4
    # Each file is the instance of the pool's catalogue seed, not of the renders' seed 0: its
    # radius is that mesh's bounding-sphere radius.
    for (obj_id, info), path in zip(objects.items(), paths):
        s = load_shape_samples(path)
        assert abs(s.radius_mm - info.sphere_radius_mm) < 1e-3 * info.sphere_radius_mm
        assert len(s.query_points) == 4000 and s.n_uniform == 2000
        assert np.all(np.linalg.norm(s.surface_points, axis=1) <= 1.0 + 1e-5)
        assert 0.0 < s.occupancy[:2000].mean() < 1.0
    pool_mesh = ProceduralCatalogue(seed=POOL_CATALOGUE_SEED, instances_per_category=1).load(
        ObjectKey("procedural", "fork", "0000")).mesh
    render_mesh = ProceduralCatalogue(seed=0, instances_per_category=1).load(ObjectKey("procedural", "fork", "0000")).mesh
    assert not np.array_equal(np.asarray(pool_mesh.vertices), np.asarray(render_mesh.vertices))


def test_pool_resumes_keeping_files_and_is_deterministic(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    write_shape_pool(a, instances_per_category=1, categories=("cup",), sampling=SMALL)
    first = (a / "shapes" / "obj_000001.npz").read_bytes()
    res = write_shape_pool(a, instances_per_category=2, categories=("cup",), sampling=SMALL)
    assert [r.written for r in res] == [False, True]
    assert (a / "shapes" / "obj_000001.npz").read_bytes() == first
    write_shape_pool(b, instances_per_category=2, categories=("cup",), sampling=SMALL, workers=2)
    for name in ("obj_000001.npz", "obj_000002.npz"):
        assert (a / "shapes" / name).read_bytes() == (b / "shapes" / name).read_bytes()
    assert load_objects(a) == load_objects(b)
