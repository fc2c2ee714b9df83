"""Real-to-sim: export a rendered ground-truth frame, check it in MuJoCo and PyBullet."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from lvs6d.sim.snapshot import choose_gl_backend

REPO = Path(__file__).resolve().parents[2]
choose_gl_backend()   # before MuJoCo's first import, so the offscreen test can get a context
mujoco = pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    from lvs6d.cli import main
    root = tmp_path_factory.mktemp("sim") / "ds"
    assert main(["render", "--config", str(REPO / "scenes" / "small.yaml"), "--out", str(root), "--scenes", "1",
                 "--quiet", "--set", "objects.instances_per_category=1"]) == 0
    return root


def _parser():
    from lvs6d.commands import sim
    p = argparse.ArgumentParser()
    sim.register(p.add_subparsers())
    return p


def _run(*argv) -> int:
    a = _parser().parse_args([str(v) for v in argv])
    return a.func(a)


@pytest.fixture(scope="module")
def mjcf_dir(dataset, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("mjcf")
    assert _run("sim-export", dataset / "train" / "000000:0", "--format", "mjcf", "--out", out,
                "--collision", "hull") == 0
    return out


def test_export_loads_with_every_object_free(mjcf_dir, dataset):
    from lvs6d.sim.settle import load_model
    model = load_model(mjcf_dir / "scene.xml")
    n_gt = len(json.loads((dataset / "train" / "000000" / "scene_gt.json").read_text())["0"])
    assert model.njnt == n_gt and all(t == mujoco.mjtJoint.mjJNT_FREE for t in model.jnt_type)
    man = json.loads((mjcf_dir / "sim_manifest.json").read_text())
    assert all(o["mass_kg"] > 0 for o in man["objects"])
    # Clearance: every object's lowest vertex starts 0.5 mm above the table top.
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for g in range(model.ngeom):
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH and model.geom_group[g] == 3:
            m = model.geom_dataid[g]
            v = model.mesh_vert[model.mesh_vertadr[m]:model.mesh_vertadr[m] + model.mesh_vertnum[m]]
            z = (v @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g])[:, 2]
            assert 0.0004 < z.min() < 0.0006


def test_gt_scene_settles_in_mujoco(mjcf_dir, capsys):
    from lvs6d.sim.settle import settle
    rep = settle(mjcf_dir / "scene.xml")
    assert rep.ok, rep.bodies
    assert _run("sim-check", mjcf_dir) == 0
    assert "settled" in capsys.readouterr().out


def test_object_in_the_air_fails_the_check(dataset, tmp_path):
    from lvs6d.sim.export import export_scene
    from lvs6d.sim.scene import load_gt_scene
    scene = load_gt_scene(dataset, "train", 0, 0)
    export_scene(scene, tmp_path, "mjcf", "hull", clearance_m=0.05)   # 5 cm drop
    assert _run("sim-check", tmp_path) == 1


def test_coacd_pieces_are_convex_and_cover_the_mesh(dataset):
    from lvs6d.sim.collision import CollisionOptions, coacd_available, coverage, decompose
    if not coacd_available():   # found, not imported: coacd runs in a child process
        pytest.skip("coacd is not installed (pip install coacd)")
    from lvs6d.sim.scene import load_gt_scene
    scene = load_gt_scene(dataset, "train", 0, 0)
    obj = min(scene.objects, key=lambda o: len(o.mesh.vertices))   # the quickest to decompose
    dec = decompose(obj.mesh, CollisionOptions(method="coacd", max_hulls=8))
    cov = coverage(obj.mesh, dec.pieces, np.random.default_rng(0))
    print(f"{obj.name}: {len(dec.pieces)} pieces, volume ratio {cov.volume_ratio:.3f}, "
          f"covered {cov.covered_fraction:.3f}")
    assert dec.method == "coacd" and cov.all_convex
    assert cov.covered_fraction > 0.99 and 0.95 < cov.volume_ratio < 2.0


def test_hull_covers_and_overestimates_volume(mjcf_dir):
    man = json.loads((mjcf_dir / "sim_manifest.json").read_text())
    for o in man["objects"]:
        assert o["coverage"]["all_convex"] and o["coverage"]["covered_fraction"] > 0.99
        assert o["coverage"]["volume_ratio"] >= 0.999


def test_urdf_loads_and_settles_in_pybullet(dataset, tmp_path):
    pb = pytest.importorskip("pybullet")
    from lvs6d.sim.urdf import load_in_pybullet
    assert _run("sim-export", dataset / "train" / "000000", "--format", "urdf", "--out", tmp_path,
                "--collision", "hull") == 0
    cid = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, -9.81, physicsClientId=cid)
        ids = load_in_pybullet(tmp_path, cid)
        assert len(ids) == 1 + len(json.loads((tmp_path / "scene_urdf.json").read_text()))
        p0 = {n: np.array(pb.getBasePositionAndOrientation(i, physicsClientId=cid)[0]) for n, i in ids.items()}
        for _ in range(480):   # 2 s at PyBullet's 240 Hz
            pb.stepSimulation(physicsClientId=cid)
        for n, i in ids.items():
            moved_mm = 1000 * np.linalg.norm(pb.getBasePositionAndOrientation(i, physicsClientId=cid)[0] - p0[n])
            assert moved_mm < 5.0, (n, moved_mm)
    finally:
        pb.disconnect(cid)


def test_predicted_meshes_placed_with_the_camera_pose(dataset, tmp_path):
    """Ground-truth meshes written as predictions (left camera frame) land where the GT does."""
    import trimesh

    from lvs6d.dataset.predictions import PredFrame, Predictions, PredObject, save_predictions
    from lvs6d.sim.predicted import load_predicted_scene
    from lvs6d.sim.scene import T_world_from_cam, load_gt_scene

    gt = load_gt_scene(dataset, "train", 0, 0)
    cam = json.loads((dataset / "train" / "000000" / "scene_camera.json").read_text())["0"]
    T_cw = np.linalg.inv(T_world_from_cam(cam))
    objs = []
    for k, o in enumerate(gt.objects):
        T = T_cw @ o.T_world_from_obj
        v = np.asarray(o.mesh.vertices) @ T[:3, :3].T + T[:3, 3]
        trimesh.Trimesh(v, o.mesh.faces, process=False).export(tmp_path / f"m{k}.ply")
        objs.append(PredObject(score=1.0, category=o.category, center_m=tuple(T[:3, 3]), scale_m=0.1,
                               mesh_path=f"m{k}.ply"))
    save_predictions(tmp_path / "pred.json", Predictions("gt", str(dataset), "train",
                                                         (PredFrame(0, 0, tuple(objs)),)))
    scene = load_predicted_scene(tmp_path / "pred.json", dataset)
    for p, g in zip(scene.objects, gt.objects):
        vp = np.asarray(p.mesh.vertices) @ p.T_world_from_obj[:3, :3].T + p.T_world_from_obj[:3, 3]
        vg = np.asarray(g.mesh.vertices) @ g.T_world_from_obj[:3, :3].T + g.T_world_from_obj[:3, 3]
        assert np.abs(vp - vg).max() < 1e-6
    out = tmp_path / "sim"
    assert _run("sim-export", tmp_path / "pred.json", "--dataset", dataset, "--out", out, "--collision", "hull") == 0
    assert _run("sim-check", out) == 0


def test_snapshot_renders_offscreen(mjcf_dir):
    from lvs6d.sim.snapshot import render_snapshot
    try:
        img = render_snapshot(mjcf_dir / "scene.xml", width=160, height=120)
    except RuntimeError as e:
        pytest.skip(f"no offscreen GL here: {e}")
    assert img.shape == (120, 160, 3) and img.std() > 5


def test_table_plane_estimated_without_camera_pose(dataset, tmp_path):
    """With no dataset camera pose, the table plane comes from the predicted meshes alone."""
    import trimesh

    from lvs6d.dataset.predictions import PredFrame, Predictions, PredObject, save_predictions
    from lvs6d.sim.scene import T_world_from_cam, load_gt_scene
    from lvs6d.sim.table_plane import estimate_T_world_from_cam

    gt = load_gt_scene(dataset, "train", 0, 0)
    cam = json.loads((dataset / "train" / "000000" / "scene_camera.json").read_text())["0"]
    T_wc_true = T_world_from_cam(cam)
    T_cw = np.linalg.inv(T_wc_true)
    verts, objs = [], []
    for k, o in enumerate(gt.objects):
        T = T_cw @ o.T_world_from_obj
        v = np.asarray(o.mesh.vertices) @ T[:3, :3].T + T[:3, 3]
        verts.append(v)
        trimesh.Trimesh(v, o.mesh.faces, process=False).export(tmp_path / f"m{k}.ply")
        objs.append(PredObject(score=1.0, category=o.category, center_m=tuple(T[:3, 3]), scale_m=0.1,
                               mesh_path=f"m{k}.ply"))
    T_wc = estimate_T_world_from_cam(verts)
    # The estimated world z (table normal) matches the true one, and the plane passes through the
    # true table top: every GT vertex is at the same height in both frames to 1 mm.
    angle = np.degrees(np.arccos(np.clip(T_wc[2, :3] @ T_wc_true[2, :3], -1, 1)))
    assert angle < 1.0, angle
    for v in verts:
        z_est = v @ T_wc[2, :3] + T_wc[2, 3]
        z_true = v @ T_wc_true[2, :3] + T_wc_true[2, 3]
        assert np.abs(z_est - z_true).max() < 1e-3  # metres
    save_predictions(tmp_path / "pred.json", Predictions("gt", str(dataset), "train",
                                                         (PredFrame(0, 0, tuple(objs)),)))
    out = tmp_path / "sim"
    assert _run("sim-export", tmp_path / "pred.json", "--out", out, "--collision", "hull") == 0
    assert _run("sim-check", out) == 0


def test_a_prediction_cannot_name_files_or_read_meshes_outside_its_folder(dataset, tmp_path, capsys):
    import trimesh

    from lvs6d.dataset.predictions import PredFrame, Predictions, PredObject, save_predictions
    (tmp_path / "p").mkdir()
    trimesh.creation.box((0.05, 0.05, 0.05)).export(tmp_path / "p" / "m.ply")
    trimesh.creation.box((0.05, 0.05, 0.05)).export(tmp_path / "outside.ply")
    for i, (category, mesh, message) in enumerate([
            ("../../../esc/evil", "m.ply", "category"), ("mug", "../outside.ply", "leads outside")]):
        obj = PredObject(score=1.0, category=category, center_m=(0.0, 0.0, 0.5), scale_m=0.05, mesh_path=mesh)
        pred = tmp_path / "p" / f"pred{i}.json"
        save_predictions(pred, Predictions("m", str(dataset), "train", (PredFrame(0, 0, (obj,)),)))
        from lvs6d.cli import main
        assert main(["sim-export", str(pred), "--dataset", str(dataset), "--out", str(tmp_path / f"sim{i}"),
                     "--collision", "hull"]) == 2
        err = capsys.readouterr().err
        assert message in err and f"pred{i}.json" in err, err
        assert not (tmp_path / f"sim{i}").exists()
    assert not (tmp_path / "esc").exists() and not list(tmp_path.parent.glob("esc"))
