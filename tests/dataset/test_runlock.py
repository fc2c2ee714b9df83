"""The run lock: one live run per scene of a folder, refused runs write nothing, a killed holder
blocks nobody, and two real `lvs6d render` runs on one folder never leave a broken scene."""

import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lvs6d.dataset import layout as L
from lvs6d.dataset.runlock import Claim, RunLockedError, _runs_of, build_run_lock, holds, live_holders
from lvs6d.pipeline import shard_indices

ROOT = Path(__file__).resolve().parents[2]
SMALL = str(ROOT / "scenes" / "small.yaml")
N = 10  # scenes of the run in the unit tests


def _lock(root, shard=(0, 1), split="train", n=N):
    return build_run_lock(root, split, shard_indices(n, shard), shard=shard, wait_s=5.0)


def _tree(root: Path) -> dict[str, tuple[int, int]]:
    """(size, mtime in ns) of every file and folder below ``root``: what a refused run must not change."""
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns) for p in root.rglob("*")}


def test_scene_runs_round_trip_any_set():
    rng = np.random.default_rng(0)
    for _ in range(200):
        ids = set(rng.choice(60, size=int(rng.integers(1, 40)), replace=False).tolist())
        runs = _runs_of(ids)
        assert sorted(s for r in runs for s in r) == sorted(ids)
    assert _runs_of(shard_indices(100_000, (3, 7))) == (range(3, 100_000, 7),)  # a shard is one run


def test_overlap_is_set_intersection():
    rng = np.random.default_rng(1)
    for _ in range(300):
        a, b = (set(rng.choice(40, size=int(rng.integers(1, 15)), replace=False).tolist()) for _ in "ab")
        ca, cb = Claim("train", _runs_of(a)), Claim("train", _runs_of(b))
        assert ca.overlaps(cb) == cb.overlaps(ca) == bool(a & b)
        assert not ca.overlaps(Claim("test", _runs_of(a)))  # another split never conflicts


def test_claims_on_a_billion_scenes_cost_nothing(tmp_path):
    t0 = time.perf_counter()
    with _lock(tmp_path, (0, 2), n=10**9), _lock(tmp_path, (1, 2), n=10**9):
        with pytest.raises(RunLockedError, match="shard 1/2, 500000000 scenes"):
            _lock(tmp_path, (999_999_999, 10**9), n=10**9).acquire()  # scene 999999999: odd
    assert time.perf_counter() - t0 < 1.0


def test_second_acquire_is_refused_naming_the_holder_and_writes_nothing(tmp_path):
    root = tmp_path / "ds"
    with _lock(root) as first:
        before = _tree(root)
        with pytest.raises(RunLockedError) as e:
            _lock(root).acquire()
        msg = str(e.value)
        assert "\n" not in msg and str(root) in msg
        h = first.holder
        assert f"host {socket.gethostname()}" in msg and f"pid {os.getpid()}" in msg
        assert f"since {h.started}" in msg and "shard 0/1" in msg and "split train" in msg
        assert _tree(root) == before, "a refused run changed the folder"
        assert [x.run_id for x in live_holders(root)] == [h.run_id]
    assert live_holders(root) == []
    assert sorted(p.name for p in (root / L.LOCK_DIR).iterdir()) == ["runs.json"]
    with _lock(root):  # released: the next run gets it
        pass


@pytest.mark.parametrize("a, b, conflict", [
    ((0, 1), (0, 2), True), ((0, 2), (0, 1), True), ((0, 2), (0, 2), True), ((0, 2), (0, 3), True),
    ((0, 2), (1, 2), False), ((1, 2), (2, 4), False), ((1, 3), (2, 3), False)])
def test_overlapping_shards_conflict_and_disjoint_ones_do_not(tmp_path, a, b, conflict):
    with _lock(tmp_path, a):
        if conflict:
            with pytest.raises(RunLockedError, match=f"shard {a[0]}/{a[1]}"):
                _lock(tmp_path, b).acquire()
        else:
            with _lock(tmp_path, b):
                assert len(live_holders(tmp_path)) == 2


def test_other_splits_and_scenes_beyond_the_run_do_not_conflict(tmp_path):
    with _lock(tmp_path, split="train"), _lock(tmp_path, split="test"):
        assert {h.claim.split for h in live_holders(tmp_path)} == {"train", "test"}
    # --scenes 4 --shard 0/1 holds 0..3; scenes 4..9 of another run (shard 4/10 .. 9/10) are free
    with _lock(tmp_path, n=4), _lock(tmp_path, (5, 10)):
        with pytest.raises(RunLockedError):
            _lock(tmp_path, (3, 10)).acquire()


def test_a_killed_holder_does_not_block_its_resume(tmp_path):
    code = ("import sys, time; from lvs6d.dataset.runlock import build_run_lock; "
            "build_run_lock(sys.argv[1], 'train', range(10)).acquire(); print('held', flush=True); time.sleep(60)")
    proc = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "held"
        with pytest.raises(RunLockedError, match=f"pid {proc.pid}"):
            _lock(tmp_path).acquire()
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    dead = live_holders(tmp_path)
    assert dead == [] and len(list((tmp_path / L.LOCK_DIR).glob("*.lock"))) == 1  # left, but not live
    with _lock(tmp_path) as lk:
        assert [p.name for p in (tmp_path / L.LOCK_DIR).glob("*.lock")] == [f"{lk.holder.run_id}.lock"]


def test_the_registry_is_untrusted_and_rebuilt_from_the_claim_files(tmp_path):
    import json
    victim = tmp_path / "victim.lock"
    victim.write_text("keep me")
    with _lock(tmp_path / "ds") as live:
        reg = tmp_path / "ds" / L.LOCK_DIR / "runs.json"
        rec = dict(live.holder.record(), run_id="../../victim", split="train")
        reg.write_text(json.dumps([rec]))  # a run id that names a file outside: no claim
        with _lock(tmp_path / "ds"):
            pass
        assert victim.read_text() == "keep me"
        reg.write_text("{garbage")  # unreadable: the live claim is still found in its own file
        with pytest.raises(RunLockedError, match=re.escape(live.holder.started)):
            _lock(tmp_path / "ds").acquire()


def test_clear_stale_temp_dirs_needs_the_lock_and_spares_live_attempts(tmp_path):
    from lvs6d.dataset.writer import clear_stale_temp_dirs
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(gone.stdout)
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    host = socket.gethostname()
    names = {"dead": f".000000.tmp-{host}-{dead_pid}-0a1b2c3d", "live": f".000001.tmp-{host}-{sleeper.pid}-0a1b2c3d",
             "mine": f".000002.tmp-{host}-{os.getpid()}-0a1b2c3d", "other_host": ".000003.tmp-elsewhere-1-0a1b2c3d",
             "old_tag": ".000004.tmp-host-123", "unclaimed": f".000007.tmp-{host}-{dead_pid}-0a1b2c3d"}
    try:
        for n in names.values():
            (tmp_path / "train" / n / "rgb").mkdir(parents=True)
        with pytest.raises(RuntimeError, match="run lock"):
            clear_stale_temp_dirs(tmp_path, "train", range(5))
        assert len(list((tmp_path / "train").iterdir())) == len(names)
        with build_run_lock(tmp_path, "train", range(5)):
            assert holds(tmp_path, "train", range(5)) and not holds(tmp_path, "train", [7])
            assert clear_stale_temp_dirs(tmp_path, "train", range(5)) == 4
        left = {p.name for p in (tmp_path / "train").iterdir()}
        assert left == {names["live"], names["unclaimed"]}
    finally:
        sleeper.kill()
        sleeper.wait()


def test_scene_writer_never_finishes_a_folder_removed_under_it(tmp_path, monkeypatch):
    import shutil

    from lvs6d.atomic import WriteError
    from lvs6d.dataset import writer
    from lvs6d.dataset.bop_io import save_png
    monkeypatch.setattr(writer, "scene_info_record", lambda scene, timings, split: {})
    with writer.SceneWriter(tmp_path, "train", 0, depth_scale=1.0) as w:
        for k in range(3):
            w._submit(save_png, w.tmp / L.RGB_TPL.format(sfx="", im_id=k), np.zeros((4, 4, 3), np.uint8))
        w._drain(block=True)
        shutil.rmtree(w.tmp)  # what the old start-up clearing of another run did
        w._submit(save_png, w.tmp / L.RGB_TPL.format(sfx="", im_id=3), np.zeros((4, 4, 3), np.uint8))
        with pytest.raises(WriteError, match="3 of 5 files vanished"):
            w.finish(None, {})
    assert not L.scene_dir(tmp_path, "train", 0).exists() and not list((tmp_path / "train").iterdir())


def test_render_refused_while_another_run_holds_the_scenes(tmp_path, capsys):
    from lvs6d.cli import main
    out = tmp_path / "ds"
    with _lock(out, (0, 1), n=2) as other:
        before = _tree(out)
        rc = main(["render", "--out", str(out), "--config", SMALL, "--scenes", "2", "--shard", "0/2",
                   "--frames-per-scene", "1", "--quiet"])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and len(err.splitlines()) == 1, err
        assert str(out) in err and f"pid {os.getpid()}" in err and f"since {other.holder.started}" in err
        assert _tree(out) == before  # no dataset file, no split folder, no temp folder


def _render_cmd(out: Path, scenes: int) -> list[str]:
    return [sys.executable, "-m", "lvs6d.cli", "render", "--out", str(out), "--config", SMALL, "--scenes",
            str(scenes), "--frames-per-scene", "1", "--quiet", "--set", "objects.instances_per_category=1"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "ds"
    subprocess.run(_render_cmd(out, 3), check=True, capture_output=True)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("offset_s", [0.0, 1.5])
def test_two_renders_on_one_folder_leave_only_whole_scenes(reference, tmp_path, offset_s):
    from lvs6d.dataset.digest import file_digests
    from lvs6d.dataset.validate import validate_dataset
    out = tmp_path / "ds"
    env = dict(os.environ, PYOPENGL_PLATFORM=os.environ.get("PYOPENGL_PLATFORM", "osmesa"))
    first = subprocess.Popen(_render_cmd(out, 3), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    time.sleep(offset_s)
    second = subprocess.Popen(_render_cmd(out, 3), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    runs = [(p.wait(timeout=600), p.stderr.read().strip()) for p in (first, second)]
    assert sorted(rc for rc, _ in runs)[0] == 0 and all(rc in (0, 2) for rc, _ in runs), runs
    for rc, err in runs:
        if rc == 2:
            assert "another run is rendering" in err and str(out) in err and "pid" in err, err
    assert not list((out / "train").glob(".*")), "temporary folder left"
    assert validate_dataset(out).ok
    ref, got = file_digests(reference), file_digests(out)
    for i in range(3):  # every scene there is done and whole: its files are the reference's
        pre = f"train/{i:06d}/"
        assert (out / pre / L.DONE_FILE).is_file()
        assert {k: v for k, v in got.items() if k.startswith(pre)} == {k: v for k, v in ref.items() if k.startswith(pre)}
    assert got == ref
