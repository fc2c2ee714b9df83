"""`lvs6d view` (issue 37): a recording of a scene that a test reads back — both views, the point
cloud, masks, and the ground truth's and a predictions file's boxes and meshes where they belong."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("rerun")

from lvs6d.cli import main  # noqa: E402  (after the optional-dependency skip)
from lvs6d.dataset.reader import load_scene_records  # noqa: E402
from lvs6d.viewer import read_entities  # noqa: E402


def _column(path, entity: str, column: str) -> list:
    import rerun.chunk as rc

    values = []
    for chunk in rc.RrdReader(str(path)).stream().to_chunks():
        if chunk.entity_path == entity:
            batch = chunk.to_record_batch()
            if column in batch.schema.names:
                values += batch.column(column).to_pylist()
    return values


@pytest.fixture(scope="module")
def recording(tiny_dataset, tmp_path_factory):
    base = tmp_path_factory.mktemp("view")
    pred = base / "oracle" / "predictions.json"
    assert main(["baseline", str(tiny_dataset), "--method", "oracle", "--split", "train", "--out", str(pred),
                 "--quiet"]) == 0
    out = base / "scene.rrd"
    assert main(["view", str(tiny_dataset), "--split", "train", "--scene", "0", "--predictions", str(pred),
                 "--out", str(out)]) == 0
    return out, pred


def test_the_recording_holds_both_views_points_masks_and_every_object(recording, tiny_dataset):
    out, pred = recording
    ents = read_entities(out)
    for view in ("left", "right"):
        assert {"Pinhole:image_from_camera", "Transform3D:mat3x3"} <= ents[f"/world/{view}"]
        assert "Image:buffer" in ents[f"/world/{view}/rgb"]
        assert "DepthImage:buffer" in ents[f"/world/{view}/depth"]
        assert "SegmentationImage:buffer" in ents[f"/world/{view}/masks"]
    assert "Points3D:positions" in ents["/world/left/points"]
    rec = load_scene_records(tiny_dataset, "train", 0)
    n_gt = max(len(rec.objects(i)) for i in rec.scene_camera["left"])
    gt = sorted(e for e in ents if e.startswith("/world/left/gt/") and e.endswith("/box"))
    world = sorted(e for e in ents if e.startswith("/world/objects/gt/") and e.endswith("/mesh"))
    assert len(gt) == n_gt and len(world) == n_gt
    frames = json.loads(pred.read_text())["frames"]
    n_pred = max(len(f["objects"]) for f in frames if f["scene_id"] == 0)
    assert len([e for e in ents if e.startswith("/world/left/pred/") and e.endswith("/box")]) == n_pred


def test_boxes_sit_where_the_annotations_put_them(recording, tiny_dataset):
    out, _ = recording
    rec = load_scene_records(tiny_dataset, "train", 0)
    objs = rec.objects(0)
    for n in range(len(objs)):
        centres = _column(out, f"/world/left/gt/obj_{int(objs.gt_id[n]):03d}/box", "Boxes3D:centers")
        got = np.asarray(centres[0][0], float)            # frame 0's box (frames are logged in order)
        assert np.allclose(got, objs.center_m[n], atol=1e-5)
        # the world copy is the camera copy moved by T_world_from_cam
        cam = rec.camera(0, "left")
        R = np.asarray(cam.R_w2c, float).reshape(3, 3).T
        t = -R @ (np.asarray(cam.cam_t_w2c_mm, float) / 1000.0)
        world = _column(out, f"/world/objects/gt/obj_{int(objs.gt_id[n]):03d}/box", "Boxes3D:centers")
        assert np.allclose(np.asarray(world[0][0], float), R @ objs.center_m[n] + t, atol=1e-5)
    # the point cloud is the depth map back-projected: every point at a depth the map holds
    depth = rec.depth_m(0, "left")
    pts = np.asarray(_column(out, "/world/left/points", "Points3D:positions")[0], float)
    assert len(pts) > 100 and np.nanmin(depth) - 1e-4 <= pts[:, 2].min() and pts[:, 2].max() <= np.nanmax(depth) + 1e-4


def test_a_mesh_path_outside_the_predictions_folder_is_refused(tiny_dataset, recording, tmp_path, capsys):
    _, pred = recording
    doc = json.loads(pred.read_text())
    obj = next(o for f in doc["frames"] for o in f["objects"] if f["scene_id"] == 0)
    obj["mesh_path"] = "../../../etc/passwd"
    bad = tmp_path / "p" / "predictions.json"
    bad.parent.mkdir()
    bad.write_text(json.dumps(doc))
    assert main(["view", str(tiny_dataset), "--split", "train", "--predictions", str(bad),
                 "--out", str(tmp_path / "x.rrd")]) == 2
    assert "mesh_path" in capsys.readouterr().err
    assert not (tmp_path / "x.rrd").exists() and not list(tmp_path.glob(".x.rrd*"))    # nothing half-written
