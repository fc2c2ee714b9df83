"""``lvs6d render --set output.layout=webdataset``: shards written as scenes finish are the export's
shards of the same run byte for byte; scenes finishing out of order wait their turn; a killed run
resumes to the same bytes; two run shards write their own files and the last one merges the index;
the run lock, ``validate`` and the streaming loader hold for the result."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from shards_cases import export

from lvs6d.cli import main
from lvs6d.dataset import layout as L
from lvs6d.dataset import shards as S
from lvs6d.dataset.runlock import build_run_lock
from lvs6d.export.shard_stream import ShardStream, merge_shards, state_path

REPO = Path(__file__).resolve().parents[2]
ARGS = ["--config", str(REPO / "scenes" / "small.yaml"), "--seed", "3", "--quiet", "--resolution", "64x40",
        "--set", "objects.instances_per_category=1", "--set", "output.stereo_gt=true", "--set", "effects.enabled=true"]
N_SCENES = "4"          # x 2 pairs: shards of 3, 3 and 2 pairs, two of them straddling a scene
SHARDED = ["--set", "output.layout=webdataset", "--set", "output.shard_size=3"]


def _render(out: Path, *extra: str) -> int:
    return main(["render", "--out", str(out), "--scenes", N_SCENES, *ARGS, *extra])


def _tars(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.glob("*.tar"))}


def _index(folder: Path, split: str = "train") -> dict:
    return json.loads((folder / S.index_name(split)).read_text())


def _samples(folder: Path) -> dict[str, dict]:
    """key -> its members' bytes, over every shard the index lists."""
    out: dict[str, dict] = {}
    for e in _index(folder)["shards"]:
        for s in S.shard_samples(folder / e["name"]):
            out[s.pop("__key__")] = {k: v for k, v in s.items() if k != "__url__"}
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The same run as a folder (exported with the same shard size) and as shards."""
    base = tmp_path_factory.mktemp("stream")
    folder, sharded = base / "folder", base / "sharded"
    assert _render(folder) == 0
    export(folder, base / "exported", shard_size=3)
    assert _render(sharded, *SHARDED) == 0
    return folder, base / "exported", sharded


def test_rendered_shards_are_the_exports_shards(runs):
    folder, exported, sharded = runs
    shards = sharded / L.SHARDS_DIR
    assert sorted(_tars(shards)) == ["train-000000.tar", "train-000001.tar", "train-000002.tar"]
    assert _tars(shards) == _tars(exported)                        # byte for byte
    assert not (sharded / "train").exists(), "no staged scene is left"
    a, b = _index(exported), _index(shards)
    # The index differs only in the export's resume keys ("plan": null here) and the meta file's
    # digest; the meta file only in dataset_info (the config's output section, its sha256, the date).
    assert [dict(e, plan=None) for e in a["shards"]] == b["shards"]
    assert {k: v for k, v in a.items() if k not in ("shards", "meta")} == \
        {k: v for k, v in b.items() if k not in ("shards", "meta")}
    ma = json.loads((exported / "train-meta.json").read_text())
    mb = json.loads((shards / "train-meta.json").read_text())
    assert {k: v for k, v in ma.items() if k != "dataset_info"} == {k: v for k, v in mb.items() if k != "dataset_info"}
    assert mb["dataset_info"]["config"]["output"]["layout"] == "webdataset"
    assert main(["validate", str(shards)]) == 0


def test_the_streaming_loader_gives_the_folder_runs_items(runs):
    pytest.importorskip("torch")
    pytest.importorskip("webdataset")
    from shards_cases import assert_items_equal

    from lvs6d.loaders import ItemContents, ShardStereoDataset, StereoSceneDataset
    folder, _, sharded = runs
    kw = dict(contents=ItemContents(with_masks=True, with_depth=True, with_stereo_gt=True, with_camera_effects=True,
                                    with_shape_points=False), min_visible_px=0)
    ref = StereoSceneDataset(folder, **kw)
    where = {(ref.frame(i).scene_id, ref.frame(i).im_id): i for i in range(len(ref))}
    seen = []
    for item in ShardStereoDataset(sharded / L.SHARDS_DIR, **kw):
        key = (int(item["scene_id"]), int(item["im_id"]))
        assert_items_equal(item, ref[where[key]], f"pair {key}")
        seen.append(key)
    assert sorted(seen) == sorted(where)


def _stage_dataset_files(src: Path, dst: Path) -> None:
    """The dataset-level files of ``src`` in ``dst`` (no scene)."""
    dst.mkdir()
    for p in src.iterdir():
        if p.is_file() and not p.name.startswith("."):
            shutil.copy2(p, dst / p.name)
    shutil.copytree(src / "models", dst / "models")


def test_scenes_finishing_out_of_order_wait_their_turn(runs, tmp_path):
    folder, exported, _ = runs
    root = tmp_path / "root"
    _stage_dataset_files(folder, root)
    stream = ShardStream(root, "train", range(4), writer=(0, 1), n_scenes=4, shard_size=3, max_shard_bytes=2**30)
    appended = []
    for sid in (2, 3, 0, 1):            # finished in this order: nothing can go before scene 0
        shutil.copytree(L.scene_dir(folder, "train", sid), L.scene_dir(root, "train", sid))
        appended.append(stream.advance())
    assert appended == [0, 0, 2, 6]
    stream.finish()
    assert _tars(root / L.SHARDS_DIR) == _tars(exported)
    assert not (root / "train").exists()


def test_a_resumed_writer_drops_torn_and_unlisted_shards(runs, tmp_path):
    folder, exported, sharded = runs
    root = tmp_path / "root"
    shutil.copytree(sharded, root)
    shards = root / L.SHARDS_DIR
    # What a kill can leave: the progress file at shard 0 (so shard 1 unlisted, scenes 1..3 to
    # do again, scene 1 since its first pair is in shard 0), a temporary shard, no index.
    state = json.loads(state_path(shards, "train", (0, 1)).read_text())
    state.update(shards=state["shards"][:1], next={"scene": 1, "im_id": 1}, complete=False)
    state_path(shards, "train", (0, 1)).write_text(json.dumps(state))
    (shards / "train-000002.tar").unlink()
    (shards / ".train-000002.tar.tmp-1-ab").write_bytes(b"torn")
    shutil.copytree(L.scene_dir(folder, "train", 1), L.scene_dir(root, "train", 1))
    (shards / "train-index.json").unlink()
    assert _render(root, *SHARDED) == 0
    assert _tars(shards) == _tars(exported)
    assert sorted(p.name for p in shards.iterdir() if p.name.startswith(".")) == [".train-render.json"]


def test_a_killed_render_resumes_to_the_same_shards(runs, tmp_path):
    _, exported, sharded = runs
    out = tmp_path / "killed"
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cmd = [sys.executable, "-m", "lvs6d.cli", "render", "--out", str(out), "--scenes", N_SCENES, *ARGS, *SHARDED]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    deadline = time.time() + 120
    first = out / L.SHARDS_DIR / "train-000000.tar"
    while time.time() < deadline and proc.poll() is None and not first.exists():
        time.sleep(0.002)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert first.exists() and not (out / L.SHARDS_DIR / "train-index.json").exists(), \
        "the kill came too early or too late to test anything"
    assert _render(out, *SHARDED) == 0
    assert _tars(out / L.SHARDS_DIR) == _tars(exported)
    # The index too, but for the meta file's digest (its dataset_info records when the run began).
    assert {k: v for k, v in _index(out / L.SHARDS_DIR).items() if k != "meta"} == \
        {k: v for k, v in _index(sharded / L.SHARDS_DIR).items() if k != "meta"}
    assert not (out / "train").exists()


def test_two_run_shards_write_their_own_files_and_the_last_merges_the_index(runs, tmp_path, capsys):
    _, exported, _ = runs
    out = tmp_path / "two"
    shards = out / L.SHARDS_DIR
    assert _render(out, *SHARDED, "--shard", "1/2") == 0
    assert "1 of 2 writers complete" in capsys.readouterr().out
    assert not (shards / "train-index.json").exists()
    assert main(["status", str(out)]) == 0
    assert "writer 1/2: 4 pairs in 2 written shards" in capsys.readouterr().out
    assert merge_shards(out, "train").waiting_for == (0,)
    assert _render(out, *SHARDED, "--shard", "0/2") == 0
    names = [e["name"] for e in _index(shards)["shards"]]
    assert names == ["train-w0of2-000000.tar", "train-w0of2-000001.tar", "train-w1of2-000000.tar",
                     "train-w1of2-000001.tar"]
    assert _samples(shards) == _samples(exported)                  # every pair once, its members' bytes
    assert main(["validate", str(shards)]) == 0
    assert not (out / "train").exists()
    if importlib.util.find_spec("webdataset") and importlib.util.find_spec("torch"):
        from lvs6d.loaders import ItemContents, ShardStereoDataset
        items = ShardStereoDataset(shards, contents=ItemContents(with_shape_points=False), min_visible_px=0)
        assert sorted((int(i["scene_id"]), int(i["im_id"])) for i in items) == [(s, k) for s in range(4) for k in (0, 1)]
    # A run split another way into the same folder is refused before it renders.
    capsys.readouterr()
    assert _render(out, *SHARDED) == 2
    assert "rendered as --shard I/2" in capsys.readouterr().err


def test_a_complete_writer_is_not_extended_and_the_run_lock_holds(runs, tmp_path, capsys):
    _, _, sharded = runs
    root = tmp_path / "root"
    shutil.copytree(sharded, root)
    assert main(["render", "--out", str(root), "--scenes", "5", *ARGS, *SHARDED]) == 2
    assert "would regroup" in capsys.readouterr().err
    before = {p.name: p.stat().st_mtime_ns for p in (root / L.SHARDS_DIR).iterdir()}
    capsys.readouterr()
    with build_run_lock(root, "train", range(0, 4)):
        assert _render(root, *SHARDED) == 2
    assert "another run is rendering scenes of this one" in capsys.readouterr().err
    assert {p.name: p.stat().st_mtime_ns for p in (root / L.SHARDS_DIR).iterdir()} == before


def test_merge_shards_adds_the_shape_points_and_validate_checks_the_folder(runs, tmp_path, capsys):
    _, _, sharded = runs
    root = tmp_path / "root"
    shutil.copytree(sharded, root)
    assert _index(root / L.SHARDS_DIR)["shapes"] is None
    assert main(["shapes", str(root), "--n-uniform", "2000", "--n-near", "1000", "--workers", "1", "--quiet"]) == 0
    tars = _tars(root / L.SHARDS_DIR)
    assert main(["merge-shards", str(root)]) == 0
    index = _index(root / L.SHARDS_DIR)
    assert index["shapes"]["name"] == "train-shapes.npy" and _tars(root / L.SHARDS_DIR) == tars
    capsys.readouterr()
    assert main(["validate", str(root)]) == 0          # the dataset folder, and its shards
    out = capsys.readouterr().out
    assert "no complete scene" not in out and "OK: shard set" in out
    (root / L.SHARDS_DIR / "train-000001.tar").write_bytes(b"torn")
    assert main(["validate", str(root)]) == 1


@pytest.mark.slow
def test_a_ray_run_writes_the_same_shards(runs, tmp_path):
    pytest.importorskip("ray")
    _, exported, _ = runs
    out = tmp_path / "ray"
    assert _render(out, *SHARDED, "--executor", "ray", "--workers", "2") == 0
    assert _tars(out / L.SHARDS_DIR) == _tars(exported)


@pytest.mark.slow
def test_two_local_workers_write_the_same_shards(runs, tmp_path):
    _, exported, _ = runs
    out = tmp_path / "pool"
    assert _render(out, *SHARDED, "--workers", "2") == 0
    assert _tars(out / L.SHARDS_DIR) == _tars(exported)
