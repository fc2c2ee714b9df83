"""``train.epochs`` sets the detector's step count to whole passes over the split."""

from __future__ import annotations

import csv
from dataclasses import replace

from lvs6d.model.train.engine import TrainRun, train_detector, train_vae


def test_epochs_replace_steps(tmp_path, tiny_dataset, test_cfg):
    vae_cfg = replace(test_cfg, train_vae=replace(test_cfg.train_vae, steps=1, batch_size=2))
    vae = train_vae(tiny_dataset, tmp_path / "vae", vae_cfg, run=TrainRun(progress=None))
    cfg = replace(test_cfg, train=replace(test_cfg.train, steps=1000, epochs=2, batch_size=1, warmup_steps=1))
    r = train_detector(tiny_dataset, tmp_path / "det", cfg, vae_checkpoint=vae.checkpoint, max_frames=2,
                       run=TrainRun(progress=None))
    assert r.steps == 4    # 2 epochs x 2 frames / batch 1, not 1000
    with open(r.log) as f:
        assert [int(row["step"]) for row in csv.DictReader(f)] == [1, 2, 3, 4]


def test_a_second_run_into_a_locked_folder_is_refused_before_writing(tmp_path, tiny_dataset, test_cfg):
    """While one run holds OUT's lock, another (a resumed one too) is refused naming the folder,
    and writes no checkpoint or log; once the first ends, the folder trains again."""
    import pytest

    from lvs6d.model.train.engine import CHECKPOINT, LOG, training_lock

    vae_cfg = replace(test_cfg, train_vae=replace(test_cfg.train_vae, steps=1, batch_size=2))
    out = tmp_path / "vae"
    out.mkdir()
    with training_lock(out):
        for resume in (False, True):
            with pytest.raises(RuntimeError, match=r"vae: another training run is writing this folder"):
                train_vae(tiny_dataset, out, vae_cfg, run=TrainRun(progress=None, resume=resume))
        assert not (out / CHECKPOINT).exists() and not (out / LOG).exists()
    assert train_vae(tiny_dataset, out, vae_cfg, run=TrainRun(progress=None)).steps == 1
