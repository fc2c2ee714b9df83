"""Scene sampling: objects rest on the table without interpenetration, cameras as configured,
and a scene depends on (run seed, scene index) only."""

import itertools

import manifold3d
import numpy as np
import pytest

from lvs6d.catalogue import build_catalogue
from lvs6d.config import build_config
from lvs6d.scene.io import load_scene, save_scene, scene_to_json
from lvs6d.scene.rig import fraction_in_view
from lvs6d.scene.sampler import sample_scene
from lvs6d.scene.transforms import transform_points

N_SCENES = 4


@pytest.fixture(scope="module")
def cfg():
    return build_config(None, {"objects": {"instances_per_category": 2},
                               "scene": {"objects_min": 6, "objects_max": 10}})


@pytest.fixture(scope="module")
def catalogue(cfg):
    return build_catalogue(cfg.objects)


@pytest.fixture(scope="module")
def scenes(cfg, catalogue):
    return [sample_scene(cfg, catalogue, 7, i) for i in range(N_SCENES)]


def _world_vertices(catalogue, o):
    return transform_points(o.T_world_from_obj, catalogue.load(o.key).mesh.vertices)


def _manifold(catalogue, o):
    m = catalogue.load(o.key).mesh
    v = _world_vertices(catalogue, o).astype(np.float32)
    return manifold3d.Manifold(manifold3d.Mesh(vert_properties=v, tri_verts=m.faces.astype(np.uint32)))


def test_object_count_in_range(scenes, cfg):
    for s in scenes:
        assert len(s.objects) + s.dropped >= cfg.scene.objects_min
        assert len(s.objects) + s.dropped <= cfg.scene.objects_max
        assert len(s.objects) >= 3


def test_objects_rest_on_table(scenes, catalogue):
    for s in scenes:
        half = np.asarray(s.table.size_xy_m) / 2
        for o in s.objects:
            v = _world_vertices(catalogue, o)
            # Lowest point on the table plane within 1 mm, and nothing sunk into it.
            assert abs(v[:, 2].min()) < 1e-3, (s.scene_index, o.key, v[:, 2].min())
            assert v[:, 2].min() > -1e-6
            assert np.all(np.abs(v[:, :2]) <= half + 1e-9), "object hangs over the table edge"


def test_resting_pose_is_statically_stable(scenes, catalogue):
    # The centre of mass projects inside the support polygon (vertices touching the table).
    from shapely.geometry import MultiPoint, Point
    for s in scenes:
        for o in s.objects:
            mesh = catalogue.load(o.key).mesh
            v = _world_vertices(catalogue, o)
            com = transform_points(o.T_world_from_obj, mesh.center_mass[None])[0]
            contact = v[v[:, 2] < v[:, 2].min() + 1.5e-3, :2]
            support = MultiPoint([tuple(p) for p in contact]).convex_hull.buffer(1e-3)
            assert support.contains(Point(com[:2])), (o.key, com)


def test_no_two_objects_intersect(scenes, catalogue):
    for s in scenes:
        solids = [_manifold(catalogue, o) for o in s.objects]
        for (i, a), (j, b) in itertools.combinations(enumerate(solids), 2):
            vol = (a ^ b).volume()
            assert vol < 1e-9, f"scene {s.scene_index}: objects {i} and {j} overlap by {vol * 1e6:.3f} cm^3"


def test_right_camera_is_left_moved_along_its_x(scenes):
    for s in scenes:
        for f in s.frames:
            L, R = f.T_world_from_cam(s.rig, "left"), f.T_world_from_cam(s.rig, "right")
            np.testing.assert_allclose(R[:3, :3], L[:3, :3], atol=1e-12)
            np.testing.assert_allclose(R[:3, 3] - L[:3, 3], 0.13 * L[:3, 0], atol=1e-12)
            assert abs(np.linalg.norm(R[:3, 3] - L[:3, 3]) - 0.13) < 1e-12


def test_cameras_within_configured_ranges(scenes, cfg):
    lo, hi = np.deg2rad(cfg.camera.elevation_deg)
    for s in scenes:
        centres = np.array([o.T_world_from_obj[:3, 3] for o in s.objects])
        for f in s.frames:
            T = f.T_world_from_left
            R = T[:3, :3]
            np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
            assert np.linalg.det(R) > 0
            forward = R[:, 2]
            elevation = np.arcsin(-forward[2])
            assert lo - 1e-9 <= elevation <= hi + 1e-9
            mid = T[:3, 3] + R[:, 0] * s.rig.baseline_m / 2
            # Distance to the group is the sampled distance up to the look-at jitter.
            d = np.linalg.norm(mid - centres.mean(0))
            assert cfg.camera.distance_m[0] - 0.2 < d < cfg.camera.distance_m[1] + 0.2
            assert mid[2] > 0.2, "the rig is above the table"
            assert fraction_in_view(s.rig, T, centres) >= 0.75


def test_same_seed_same_bytes_and_order_free(cfg, catalogue, scenes, tmp_path):
    again = sample_scene(cfg, catalogue, 7, 2)
    assert scene_to_json(again) == scene_to_json(scenes[2])
    assert scene_to_json(sample_scene(cfg, catalogue, 8, 2)) != scene_to_json(scenes[2])
    assert scene_to_json(scenes[1]) != scene_to_json(scenes[2])
    p = save_scene(tmp_path / "s.json", scenes[2])
    assert scene_to_json(load_scene(p)) == scene_to_json(scenes[2])


def test_frames_do_not_move_objects(cfg, catalogue, scenes):
    from dataclasses import replace
    more = replace(cfg, scene=replace(cfg.scene, frames_per_scene=cfg.scene.frames_per_scene + 3))
    s = sample_scene(more, catalogue, 7, 1)
    assert [o.to_dict() for o in s.objects] == [o.to_dict() for o in scenes[1].objects]
    assert len(s.frames) == len(scenes[1].frames) + 3


def test_scene_info_records_the_entropy_its_streams_came_from():
    from lvs6d.dataset.annotations import scene_info_record
    from lvs6d.scene.sampler import STREAMS, scene_streams
    cfg = build_config(None, {"objects": {"instances_per_category": 1}})
    scene = sample_scene(cfg, build_catalogue(cfg.objects), 5, 3)
    for split in ("train", "test"):
        entropy = scene_info_record(scene, {}, split)["seed_sequence"]
        assert entropy[:2] == [5, 3] and len(entropy) == (2 if split == "train" else 3)
        children = np.random.SeedSequence(entropy).spawn(len(STREAMS))
        direct = scene_streams(5, 3, split)
        for name, child in zip(STREAMS, children):
            assert np.random.default_rng(child).random() == direct[name].random(), (split, name)


def test_materials_leave_every_other_draw_alone_and_follow_the_config(cfg, catalogue, scenes):
    """Materials come from their own stream: turning them on keeps the objects, poses, table,
    lights and cameras; the default run draws none (every object keeps its asset's material)."""
    import dataclasses

    assert all(o.material is None for s in scenes for o in s.objects)
    glassy = dataclasses.replace(cfg, objects=dataclasses.replace(cfg.objects, transparent_fraction=0.5,
                                                                  metal_fraction=0.3))
    kinds = []
    for i, plain in enumerate(scenes):
        s = sample_scene(glassy, catalogue, 7, i)
        assert [o.key for o in s.objects] == [o.key for o in plain.objects]
        assert all(np.array_equal(a.T_world_from_obj, b.T_world_from_obj) for a, b in zip(s.objects, plain.objects))
        assert all(np.array_equal(a.T_world_from_left, b.T_world_from_left) for a, b in zip(s.frames, plain.frames))
        assert s.table.to_dict() == plain.table.to_dict()
        assert [light.to_dict() for light in s.lights] == [light.to_dict() for light in plain.lights]
        kinds += [o.material.kind if o.material else "asset" for o in s.objects]
    assert {"glass", "metal", "asset"} <= set(kinds) and "ceramic" not in kinds
    assert 0.2 < sum(k in ("glass", "plastic") for k in kinds) / len(kinds) < 0.8


def test_material_categories_are_opt_in_and_made_of_their_material():
    from lvs6d.catalogue.generators.glassware import PREFERRED_MATERIAL

    plain = build_catalogue(build_config(None, {"objects": {"instances_per_category": 1}}).objects)
    assert not set(PREFERRED_MATERIAL) & set(plain.categories())
    cfg = build_config(None, {"objects": {"instances_per_category": 1, "material_categories": True,
                                          "categories": ["mug"]}})
    cat = build_catalogue(cfg.objects)
    assert set(cat.categories()) == {"mug", *PREFERRED_MATERIAL}
    seen = set()
    for i in range(6):
        for o in sample_scene(cfg, cat, 1, i).objects:
            want = PREFERRED_MATERIAL.get(o.key.category)
            assert (o.material.kind if o.material else None) == want
            seen.add(o.key.category)
    assert len(seen & set(PREFERRED_MATERIAL)) >= 3


def test_no_unseen_instances_says_why_for_the_catalogue_at_hand(tmp_path):
    """`--split test` of a catalogue whose categories have one instance each: the advice fits its
    source (procedural: more instances per category; scans: several models per category), and a
    zero unseen fraction is named as such (issue 35)."""
    from testdata import GSO

    from lvs6d.scene.sampler import split_keys

    one = build_config(overrides={"objects": {"instances_per_category": 1}, "output": {"split": "test"}})
    with pytest.raises(ValueError, match=r"one instance, .*raise objects\.instances_per_category to 2 or more"):
        split_keys(one, build_catalogue(one.objects))
    zero = build_config(overrides={"splits": {"unseen_fraction": 0.0}, "output": {"split": "test"}})
    with pytest.raises(ValueError, match=r"splits\.unseen_fraction is 0"):
        split_keys(zero, build_catalogue(zero.objects))
    scans = build_config(overrides={"objects": {"catalogue": "gso", "gso": {"dir": str(GSO)},
                                                "cache_dir": str(tmp_path / "cache")},
                                    "output": {"split": "test"}})
    cat = build_catalogue(scans.objects)
    assert len({k.category for k in cat.keys()}) == len(cat.keys())     # the six test scans: one per category
    with pytest.raises(ValueError) as e:
        split_keys(scans, cat)
    assert "instances_per_category" not in str(e.value)
    assert "sources: gso" in str(e.value) and "objects.category_table" in str(e.value)
    # the train split of the same catalogue has every instance
    train = build_config(overrides={"objects": {"catalogue": "gso", "gso": {"dir": str(GSO)},
                                                "cache_dir": str(tmp_path / "cache")}})
    assert len(split_keys(train, cat)) == len(cat.keys())
