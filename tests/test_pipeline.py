"""End to end: `lvs6d render` on a small preset, validated; resume after a kill; shards; refusals."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lvs6d.cli import main
from lvs6d.dataset import layout as L
from lvs6d.dataset.digest import file_digests
from lvs6d.dataset.validate import validate_dataset

ROOT = Path(__file__).resolve().parents[1]
SMALL = str(ROOT / "scenes" / "small.yaml")
ARGS = ["--config", SMALL, "--seed", "3", "--quiet", "--set", "objects.instances_per_category=1"]


def _render(out, *extra):
    return main(["render", "--out", str(out), *ARGS, *extra])


def digest(root: Path) -> dict[str, str]:
    """sha256 of every file, ignoring what legitimately differs between runs (timings, date)."""
    return file_digests(root)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds") / "run"
    assert _render(out, "--scenes", "2") == 0
    return out


def test_render_writes_every_contract_file(dataset):
    for rel in L.DATASET_FILES.values():
        assert (dataset / rel).is_file(), rel
    info = json.loads((dataset / "dataset_info.json").read_text())
    assert info["format"] == "lvs6d" and info["format_version"] == 1
    assert len(info["config_sha256"]) == 64 and info["width"] == 320 and info["height"] == 200
    for s in (0, 1):
        sdir = dataset / "train" / f"{s:06d}"
        assert (sdir / "_DONE").is_file()
        gt = json.loads((sdir / "scene_gt.json").read_text())
        n_frames = len(gt)
        assert n_frames == 2
        for im in range(n_frames):
            for sfx in ("", "_right"):
                assert (sdir / f"rgb{sfx}" / f"{im:06d}.png").is_file()
                assert (sdir / f"depth{sfx}" / f"{im:06d}.png").is_file()
                for g in range(len(gt[str(im)])):
                    assert (sdir / f"mask{sfx}" / f"{im:06d}_{g:06d}.png").is_file()
                    assert (sdir / f"mask_visib{sfx}" / f"{im:06d}_{g:06d}.png").is_file()
    assert not list((dataset / "train").glob(".*")), "temporary folders left behind"


def test_validate_passes(dataset):
    rep = validate_dataset(dataset)
    assert rep.ok, rep.errors[:5]
    assert rep.scenes_checked == 2 and rep.images_checked == 8 and rep.points_checked > 1000


def test_validate_catches_tampering(dataset, tmp_path):
    import shutil
    bad = tmp_path / "bad"
    shutil.copytree(dataset, bad)
    p = bad / "train" / "000000" / "scene_gt_right.json"
    gt = json.loads(p.read_text())
    gt["0"][0]["cam_t_m2c"][0] += 5.0  # right pose no longer the left shifted by the baseline
    p.write_text(json.dumps(gt))
    q = bad / "train" / "000001" / "scene_gt.json"
    gt = json.loads(q.read_text())
    gt["1"][0]["cam_t_m2c"][1] += 40.0  # 4 cm off: the model no longer lands on its mask
    q.write_text(json.dumps(gt))
    rep = validate_dataset(bad)
    assert not rep.ok
    text = "\n".join(rep.errors)
    assert "000000/000000: obj" in text and "baseline" in text
    assert "000001/000001" in text
    assert main(["validate", str(bad)]) == 1


def test_rerun_skips_and_other_config_refused(dataset, capsys):
    before = digest(dataset)
    assert _render(dataset, "--scenes", "2") == 0
    assert digest(dataset) == before
    rc = main(["render", "--out", str(dataset), *ARGS, "--scenes", "2", "--set", "camera.baseline_m=0.1"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "another run" in err and "camera.baseline_m" in err
    assert main(["render", "--out", str(dataset), *ARGS[:2], "--seed", "4", "--quiet",
                 "--set", "objects.instances_per_category=1", "--scenes", "2"]) == 2



def test_folder_of_an_older_version_resumes_when_its_missing_keys_are_at_their_defaults(dataset, tmp_path, capsys):
    # A folder written before a config key existed records no value for it: resuming it with
    # the key at its default is the same run (the older version behaved as the default does),
    # any other value is another run.
    import shutil
    old = tmp_path / "old"
    shutil.copytree(dataset, old)
    info_path = old / "dataset_info.json"
    info = json.loads(info_path.read_text())
    del info["config"]["render"]["blender"]["sampling_pattern"]
    info_path.write_text(json.dumps(info))
    scenes = digest(old)
    assert _render(old, "--scenes", "2") == 0
    assert {k: v for k, v in digest(old).items() if k != "dataset_info.json"} == \
        {k: v for k, v in scenes.items() if k != "dataset_info.json"}
    capsys.readouterr()
    assert _render(old, "--scenes", "2", "--set", "render.blender.sampling_pattern=BLUE_NOISE") == 2
    assert "another run" in capsys.readouterr().err

@pytest.mark.slow
def test_shards_make_the_same_dataset(dataset, tmp_path):
    out = tmp_path / "sharded"
    assert _render(out, "--scenes", "2", "--shard", "1/2") == 0
    assert not (out / "train" / "000000").exists() and (out / "train" / "000001" / "_DONE").exists()
    assert _render(out, "--scenes", "2", "--shard", "0/2") == 0
    assert digest(out) == digest(dataset)


@pytest.mark.slow
def test_killed_run_resumes_to_the_same_dataset(dataset, tmp_path):
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "lvs6d.cli", "render", "--out", str(out), *ARGS, "--scenes", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    # Kill it while the first scene is being written (its temporary folder exists).
    while time.time() < deadline and proc.poll() is None:
        if list((out / "train").glob(".000000.tmp-*/rgb/*.png")):
            break
        time.sleep(0.005)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (out / "train" / "000000" / "_DONE").exists(), "kill came too late to test anything"
    assert _render(out, "--scenes", "2") == 0
    assert digest(out) == digest(dataset)
    assert not list((out / "train").glob(".*"))


@pytest.mark.slow
def test_render_with_shapes_matches_lvs6d_shapes(tmp_path):
    from lvs6d.shapes import load_shape_samples
    a, b = tmp_path / "a", tmp_path / "b"
    assert _render(a, "--scenes", "1", "--shapes") == 0
    gt = json.loads((a / "train" / "000000" / "scene_gt.json").read_text())
    used = sorted({g["obj_id"] for recs in gt.values() for g in recs})
    written = sorted(int(p.stem[4:]) for p in (a / "shapes").glob("obj_*.npz"))
    assert written == used  # as it goes: exactly the objects the scene shows
    assert _render(b, "--scenes", "1") == 0
    assert main(["shapes", str(b), "--workers", "1", "--quiet"]) == 0
    for oid in used:
        x = load_shape_samples(a / "shapes" / f"obj_{oid:06d}.npz")
        y = load_shape_samples(b / "shapes" / f"obj_{oid:06d}.npz")
        np.testing.assert_array_equal(x.query_points, y.query_points)
        np.testing.assert_array_equal(x.occupancy, y.occupancy)


@pytest.mark.slow
def test_test_split_renders_only_unseen_instances(tmp_path):
    out = tmp_path / "splits"
    base = ["--config", SMALL, "--seed", "3", "--quiet", "--set", "objects.instances_per_category=3",
            "--scenes", "2", "--frames-per-scene", "1"]
    assert main(["render", "--out", str(out), *base]) == 0
    assert main(["render", "--out", str(out), *base, "--split", "test"]) == 0
    objects = json.loads((out / "objects.json").read_text())
    per_cat = {}
    for o in objects.values():
        per_cat.setdefault(o["category"], []).append(o["split"])
    assert all(s.count("test") == 1 and s.count("train") == 2 for s in per_cat.values())
    for split in ("train", "test"):
        for sdir in sorted((out / split).iterdir()):
            for recs in json.loads((sdir / "scene_gt.json").read_text()).values():
                assert {objects[str(g["obj_id"])]["split"] for g in recs} == {split}
    # Test scene i is not train scene i with other objects: its camera differs too.
    def cam(split):
        return json.loads((out / split / "000000" / "scene_camera.json").read_text())["0"]["cam_t_w2c"]
    assert cam("train") != cam("test")
    assert validate_dataset(out).ok


@pytest.mark.slow
def test_resume_keeps_subsets_written_by_split(dataset, tmp_path):
    import shutil
    out = tmp_path / "with_subsets"
    shutil.copytree(dataset, out)
    assert main(["split", str(out), "--quiet"]) == 0
    before = json.loads((out / "categories.json").read_text())
    assert {c["subset"] for c in before} == {"easy", "medium", "hard"}
    assert _render(out, "--scenes", "3") == 0  # resumes and adds scene 2
    assert json.loads((out / "categories.json").read_text()) == before
    (out / "previews").mkdir()
    (out / "previews" / "000000.png").write_bytes(b"")
    assert validate_dataset(out).ok


@pytest.mark.slow
def test_two_workers_make_the_same_dataset(dataset, tmp_path):
    out = tmp_path / "two_workers"
    assert _render(out, "--scenes", "2", "--workers", "2") == 0
    assert digest(out) == digest(dataset)
    assert not list((out / "train").glob(".*"))


@pytest.mark.slow
def test_failing_scene_in_a_worker_stops_cleanly(tmp_path, capsys):
    # A plain file where scene 1's folder goes: its worker cannot clear the place and raises.
    out = tmp_path / "failing"
    (out / "train").mkdir(parents=True)
    (out / "train" / "000001").write_text("in the way")
    rc = _render(out, "--scenes", "4", "--workers", "2")
    err = capsys.readouterr().err
    assert rc == 2 and "scene 000001" in err, err
    assert not list((out / "train").glob(".*")), "half-written scene left behind"
    for d in (out / "train").iterdir():  # every scene folder there is complete
        assert d.name == "000001" or (d / "_DONE").is_file(), d


def test_ray_executor_without_ray_names_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # as if the 'ray' extra were not installed
    assert _render(tmp_path / "ray", "--scenes", "1", "--executor", "ray") == 2
    assert "'ray' extra" in capsys.readouterr().err


@pytest.mark.slow
def test_ray_run_makes_the_same_dataset_as_a_local_one(dataset, tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "ray2"
    assert _render(out, "--scenes", "2", "--executor", "ray", "--workers", "2") == 0
    assert digest(out) == digest(dataset)
    assert not list((out / "train").glob(".*"))
    assert validate_dataset(out).ok


def test_duplicate_attempts_at_one_scene_leave_one_whole_folder(dataset, tmp_path):
    # Two attempts at scene 0 (a task Ray retried while the first still ran): both write their
    # own temporary folder, the first rename wins, the second is dropped; a third finds it done.
    from lvs6d.catalogue import build_catalogue
    from lvs6d.config import build_config
    from lvs6d.dataset.writer import SceneWriter
    from lvs6d.pipeline import ALREADY_DONE, render_scene
    from lvs6d.render import build_renderer
    from lvs6d.render.groundtruth import build_groundtruth_pass
    from lvs6d.scene.sampler import sample_scene

    cfg = build_config(SMALL, {"objects": {"instances_per_category": 1}})
    out = tmp_path / "dup"
    import shutil
    shutil.copytree(dataset, out)
    shutil.rmtree(out / "train" / "000000")
    cat = build_catalogue(cfg.objects)
    scene = sample_scene(cfg, cat, 3, 0)
    assets = {o.obj_id: cat.load(o.key) for o in scene.objects}
    with build_renderer(cfg.render, cfg.camera) as r, build_groundtruth_pass(cfg.render, cfg.camera) as gt:
        a = SceneWriter(out, "train", 0, depth_scale=cfg.output.depth_scale)
        b = SceneWriter(out, "train", 0, depth_scale=cfg.output.depth_scale)
        with a, b:
            for im_id in range(len(scene.frames)):
                rgb = r.render_pair(scene, im_id, assets)
                g = gt.frame(scene, im_id, assets)
                a.write_frame(scene, im_id, rgb.left, rgb.right, g, assets)
                b.write_frame(scene, im_id, rgb.left, rgb.right, g, assets)
            a.finish(scene, {"total": 1.0})
            b.finish(scene, {"total": 1.0})
        assert not a.lost_race and b.lost_race
        assert render_scene(out, cfg, 3, 0, cat, r, gt.frame) == {ALREADY_DONE: 1.0}
    assert not list((out / "train").glob(".*"))
    assert digest(out) == digest(dataset)


def _tree_bytes(paths, *, on_disk: bool = False) -> int:
    """Bytes of the files under ``paths``; ``on_disk``: the whole blocks they take (a tmpfs
    charges whole pages, and a scene is hundreds of small PNGs whose rounding adds up)."""
    files = [f for p in paths for f in ([p] if p.is_file() else p.rglob("*")) if f.is_file()]
    return sum(f.stat().st_blocks * 512 if on_disk else f.stat().st_size for f in files)


def _check_stopped_cleanly(out: Path, reference: Path, rc: int, err: str) -> list[str]:
    """A run that hit a full disk: a clear error, no half-written scene, the rest intact."""
    assert rc == 2, err
    assert "No space left" in err and str(out) in err, err
    assert not list((out / "train").glob(".*")), "temporary scene folder left behind"
    scenes = sorted(d.name for d in (out / "train").iterdir())
    ref = digest(reference)
    for name in scenes:  # every scene there is whole and byte-identical to the reference
        assert (out / "train" / name / "_DONE").is_file(), name
        got = {k: v for k, v in digest(out).items() if k.startswith(f"train/{name}/")}
        assert got == {k: v for k, v in ref.items() if k.startswith(f"train/{name}/")}, name
    return scenes


@pytest.mark.slow
def test_full_disk_stops_the_run_cleanly(dataset, tmp_path, capsys):
    # A size-limited tmpfs with room for the dataset-level files and about 1.5 scenes.
    base = _tree_bytes([p for p in dataset.iterdir() if p.name != "train"], on_disk=True)
    scene = _tree_bytes([dataset / "train" / "000000"], on_disk=True)
    out = tmp_path / "small"
    out.mkdir()
    size_kb = (base + int(1.5 * scene)) // 1024 + 64
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_kb}k", "tmpfs", str(out)],
                       capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a size-limited tmpfs here: {r.stderr.decode().strip()} "
                    "(test_injected_enospc_stops_the_run_cleanly covers this case)")
    try:
        rc = _render(out, "--scenes", "2")
        scenes = _check_stopped_cleanly(out, dataset, rc, capsys.readouterr().err)
        assert scenes == ["000000"]
    finally:
        subprocess.run(["umount", str(out)], check=False)


def test_injected_enospc_stops_the_run_cleanly(dataset, tmp_path, capsys, monkeypatch):
    # Where no small file system can be mounted: every file write draws on a byte budget and
    # fails with ENOSPC once it is spent, as a full disk would.
    import builtins
    import errno

    from lvs6d import atomic
    base = _tree_bytes([p for p in dataset.iterdir() if p.name != "train"])
    budget = {"left": base + int(1.5 * _tree_bytes([dataset / "train" / "000000"]))}
    real_open = builtins.open

    class Metered:
        def __init__(self, f):
            self.f = f

        def write(self, data):
            budget["left"] -= len(data)
            if budget["left"] < 0:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return self.f.write(data)

        def __getattr__(self, name):
            return getattr(self.f, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

    def metered_open(file, mode="r", *a, **k):
        f = real_open(file, mode, *a, **k)
        return Metered(f) if "w" in mode else f

    monkeypatch.setattr(atomic, "open", metered_open, raising=False)
    out = tmp_path / "enospc"
    rc = _render(out, "--scenes", "2")
    scenes = _check_stopped_cleanly(out, dataset, rc, capsys.readouterr().err)
    assert scenes == ["000000"]


def test_a_billion_scene_shard_is_never_listed(tmp_path):
    # The scenes of a shard are a range and the pending ones a view of it: no list of 10^9.
    from lvs6d.pipeline import PendingScenes, shard_indices, stale_temp_ids
    ids = shard_indices(10**9, (3, 4))
    assert isinstance(ids, range) and len(ids) == 250_000_000 and ids[0] == 3 and 10**9 - 1 in ids
    (tmp_path / "train" / "999999999").mkdir(parents=True)
    (tmp_path / "train" / "999999999" / "_DONE").write_text("")
    (tmp_path / "train" / ".000000007.tmp-x").mkdir()                # not of the first shard
    (tmp_path / "train" / ".000000011.tmp-x").mkdir()
    done = L.list_split(tmp_path, "train").done
    todo = PendingScenes(ids, frozenset(i for i in done if i in ids))
    assert len(todo) == 250_000_000 - 1 and 999_999_999 not in todo and 999_999_995 in todo
    first = iter(todo)
    assert [next(first) for _ in range(3)] == [3, 7, 11]
    assert stale_temp_ids(tmp_path, "train", todo) == [7, 11]
    assert stale_temp_ids(tmp_path, "train", PendingScenes(shard_indices(10**9, (0, 4)), frozenset())) == []


def test_a_resume_whose_catalogue_changed_is_refused(dataset, tmp_path, capsys):
    # objects.json of the done run names obj 1 differently (as a changed category table would):
    # the scenes there refer to objects by obj_id, so the run must not go on in that folder.
    import json
    import shutil
    run = tmp_path / "run"
    shutil.copytree(dataset, run)
    objects = json.loads((run / "objects.json").read_text())
    objects["1"]["category"] = "something_else"
    (run / "objects.json").write_text(json.dumps(objects))
    before = digest(run)
    rc = _render(run, "--scenes", "3")
    err = capsys.readouterr().err
    assert rc == 2 and "its objects differ from this run's catalogue" in err and "obj 1 is" in err, err
    assert digest(run) == before and not (run / "train" / "000002").exists()
