"""No behaviour change: a fixed run of every dataset reader and the model matches its golden digests.

``tests/behaviour_golden.py`` renders a fixed dataset, runs shapes, split, the oracle baseline,
both evaluation protocols, the COCO / UniPR / bop-params exports, stats, the torch ``Dataset``,
a 3-step VAE and detector training and ``predict --dataset``, and reduces every output to sha256
(wall-clock fields and the temporary folder's path left out). This test fails on any byte of
difference from ``tests/golden/behaviour.json``, and lists what differs.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

pytest.importorskip("torch")
pytest.importorskip("mcubes")

sys.path.insert(0, str(Path(__file__).resolve().parent))
import behaviour_golden  # noqa: E402


def _diff(a, b, prefix=""):
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            yield from _diff(a.get(k), b.get(k), f"{prefix}/{k}")
    elif a != b:
        yield prefix


@pytest.mark.slow
def test_fixed_run_matches_golden_digests(tmp_path):
    golden = json.loads(behaviour_golden.GOLDEN.read_text())
    got = json.loads(json.dumps(behaviour_golden.run(tmp_path)))
    differ = list(_diff(golden, got))
    assert not differ, f"{len(differ)} outputs differ from tests/golden/behaviour.json: {differ[:20]}"


def test_golden_covers_every_reader():
    golden = json.loads(behaviour_golden.GOLDEN.read_text())
    for key in ("dataset", "split", "torch_dataset", "oracle", "eval_lvs6d", "eval_unipr", "export_coco",
                "export_unipr", "bop_params_stdout", "stats_stdout", "validate_stdout", "predict"):
        assert golden.get(key), key
    files = golden["dataset"]
    assert any(k.startswith("train/000001/rgb_right/") for k in files)
    assert any(k.startswith("shapes/obj_") for k in files) and any(k.startswith("models/obj_") for k in files)
    assert "predictions.json" in golden["predict"] and any(k.startswith("meshes/") for k in golden["predict"])
