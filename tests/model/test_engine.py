"""``train.epochs`` sets the detector's step count to whole passes over the split."""

from __future__ import annotations

import csv
from dataclasses import replace

from lvs6d.model.engine import TrainRun, train_detector, train_vae


def test_epochs_replace_steps(tmp_path, tiny_dataset, test_cfg):
    vae_cfg = replace(test_cfg, train_vae=replace(test_cfg.train_vae, steps=1, batch_size=2))
    vae = train_vae(tiny_dataset, tmp_path / "vae", vae_cfg, run=TrainRun(progress=None))
    cfg = replace(test_cfg, train=replace(test_cfg.train, steps=1000, epochs=2, batch_size=1, warmup_steps=1))
    r = train_detector(tiny_dataset, tmp_path / "det", cfg, vae_checkpoint=vae.checkpoint, max_frames=2,
                       run=TrainRun(progress=None))
    assert r.steps == 4    # 2 epochs x 2 frames / batch 1, not 1000
    with open(r.log) as f:
        assert [int(row["step"]) for row in csv.DictReader(f)] == [1, 2, 3, 4]
