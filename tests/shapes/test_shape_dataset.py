"""ShapeSampleDataset: item layout, seeding, rotations that agree with the rotated mesh."""

import numpy as np
import pytest
import trimesh

from lvs6d.loaders.shape_dataset import ShapeSampleDataset, build_shape_dataset
from lvs6d.shapes.dataset_shapes import ShapeSampling, load_model_m, write_shapes
from lvs6d.shapes.generate import prepare_shape
from lvs6d.shapes.occupancy import build_occupancy

from .conftest import write_dataset

pytest.importorskip("open3d")
pytest.importorskip("igl")


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A dataset folder with an asymmetric closed soup (two overlapping boxes) and a torus."""
    a = trimesh.creation.box(extents=(0.06, 0.02, 0.02))
    b = trimesh.creation.box(extents=(0.02, 0.05, 0.03))
    b.apply_translation([0.02, 0.015, 0.004])
    root = write_dataset(tmp_path_factory.mktemp("ds"), {
        3: trimesh.util.concatenate([a, b]),
        4: trimesh.creation.torus(0.03, 0.01, major_sections=64, minor_sections=32)})
    write_shapes(root, seed=0, sampling=ShapeSampling(n_uniform=20_000, n_near_per_level=10_000))
    return root


def test_item_layout(folder):
    ds = build_shape_dataset(folder, seed=1, n_surface=512, n_query=1000)
    assert len(ds) == 2
    it = ds.item_arrays(0)
    assert it["surface_points"].shape == (512, 3) and it["surface_points"].dtype == np.float32
    assert it["surface_normals"].shape == (512, 3)
    assert it["query_points"].shape == (1000, 3) and it["occupancy"].shape == (1000,)
    assert it["occupancy"].dtype == np.float32 and set(np.unique(it["occupancy"])) <= {0.0, 1.0}
    assert int(it["obj_id"]) == 3
    assert np.allclose(np.linalg.norm(it["surface_normals"], axis=1), 1.0, atol=1e-5)
    # Half uniform, half near-surface: undo the rotation and find each point among the stored.
    from scipy.spatial import cKDTree

    s = ds.samples(0)
    back = it["query_points"].astype(np.float64) @ it["R"].astype(np.float64)   # R^T applied
    d_uni, _ = cKDTree(s.query_points[s.uniform_slice]).query(back)
    d_near, _ = cKDTree(s.query_points[s.near_slice]).query(back)
    assert d_uni[:500].max() < 1e-5 and d_near[500:].max() < 1e-5
    assert np.linalg.norm(it["surface_points"], axis=1).max() < 1.0 + 1e-5


def test_items_are_seeded_by_index_and_epoch(folder):
    ds = build_shape_dataset(folder, seed=1, n_query=256)
    a, b = ds.item_arrays(1), ds.item_arrays(1)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    other = build_shape_dataset(folder, seed=1, n_query=256)
    assert np.array_equal(other.item_arrays(1)["R"], a["R"])   # same whatever the instance
    ds.set_epoch(1)
    assert not np.array_equal(ds.item_arrays(1)["R"], a["R"])


def test_canonical_mode_is_the_stored_frame(folder):
    ds = build_shape_dataset(folder, seed=2, pose_aware=False, n_query=256)
    it = ds.item_arrays(0)
    assert np.array_equal(it["R"], np.eye(3, dtype=np.float32))
    s = ds.samples(0)
    stored = {tuple(p) for p in s.query_points}
    assert all(tuple(p) in stored for p in it["query_points"])


@pytest.mark.parametrize("normalisation", ["sphere", "cube"])
def test_transformed_items_agree_with_relabelling_the_transformed_mesh(folder, normalisation):
    ds = build_shape_dataset(folder, seed=3, n_query=4000, normalisation=normalisation,
                             samples_per_model=3)
    for index in range(len(ds)):
        it = ds.item_arrays(index)
        shape = prepare_shape(load_model_m(folder / "models" / f"obj_{int(it['obj_id']):06d}.ply"))
        R, off, sc = (it[k].astype(np.float64) for k in ("R", "offset", "scale"))
        moved = sc * (shape.vertices @ R.T - off)          # the mesh, transformed like the item
        field = build_occupancy(moved, shape.faces, method="rays")
        agree = np.mean(field(it["query_points"]) == it["occupancy"])
        assert agree > 0.999, (index, agree)                # float32 round-off at the surface
        assert 0.1 < it["occupancy"].mean() < 0.9


def test_cube_items_fill_the_unit_cube_and_depend_on_the_rotation(folder):
    ds = build_shape_dataset(folder, seed=4, normalisation="cube", n_surface=2048,
                             samples_per_model=4)
    sides = []
    for index in range(0, len(ds), 2):           # model 3 in four poses
        p = ds.item_arrays(index)["surface_points"]
        lo, hi = p.min(0), p.max(0)
        assert np.isclose((hi - lo).max(), 1.0, atol=1e-4)
        assert np.allclose(lo + hi, 0.0, atol=1e-4)
        sides.append(float(ds.item_arrays(index)["scale"]))
    assert np.ptp(sides) > 0.01   # the cubic scale changes with the pose (the ablation's point)


def test_torch_items_and_a_dataloader(folder):
    torch = pytest.importorskip("torch")
    ds = build_shape_dataset(folder, seed=5, n_surface=128, n_query=64)
    item = ds[0]
    assert item["query_points"].dtype == torch.float32 and item["query_points"].shape == (64, 3)
    batch = next(iter(torch.utils.data.DataLoader(ds, batch_size=2)))
    assert batch["surface_points"].shape == (2, 128, 3) and batch["occupancy"].shape == (2, 64)


def test_bad_arguments(folder, tmp_path):
    with pytest.raises(FileNotFoundError, match="shapes"):
        build_shape_dataset(tmp_path, seed=0)
    with pytest.raises(ValueError, match="normalisation"):
        ShapeSampleDataset([folder / "shapes" / "obj_000003.npz"], seed=0, normalisation="box")
    ds = build_shape_dataset(folder, seed=0)
    with pytest.raises(IndexError):
        ds.item_arrays(len(ds))
