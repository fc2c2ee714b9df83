"""A fixed run of every command that reads a dataset, reduced to fingerprints that hold on any CPU.

Restructuring the code must not change what it does (issue 19): the dataset a fixed render
writes, and what every reader makes of it (shape samples, splits, the oracle baseline, the
evaluation, both exports, the statistics, the torch ``Dataset``, a fixed model's predictions),
stay the same under the format's cross-machine promise (issue 33; ``docs/format.md``,
"Determinism across machines"): each output is reduced to what the promise covers
(``tests/golden_fingerprint.py``: JSON documents, texts' numbers as printed, image block means,
mesh faces and vertex bounds, array statistics), so another CPU's last bits pass and a real
change fails. ``tests/test_behaviour_golden.py`` compares a fresh run with
``tests/golden/behaviour.json``; a change that is meant to alter output regenerates that file with

    python tests/behaviour_golden.py --write

and says why in its commit.
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from golden_fingerprint import WALL_CLOCK_KEYS, array_fingerprint, file_fingerprint, text_fingerprint, tree_fingerprint  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
GOLDEN = REPO / "tests" / "golden" / "behaviour.json"
SMALL = str(REPO / "scenes" / "small.yaml")
# The model tests' widths (tests/model/conftest.py): a checkpoint trains in a few seconds.
MODEL_SETS = {
    "detector.input_hw": [112, 168], "detector.dim": 32, "detector.heads": 2, "detector.ffn_dim": 64,
    "detector.vit_dim": 32, "detector.vit_depth": 1, "detector.vit_heads": 2, "detector.tpv_u": 12,
    "detector.tpv_v": 8, "detector.tpv_d": 12, "detector.encoder_layers": 1, "detector.decoder_layers": 2,
    "detector.n_queries": 10, "vae.width": 32, "vae.heads": 2, "vae.decoder_depth": 1, "vae.n_latent_tokens": 8,
    "vae.n_subsample": 64, "vae.n_query": 512, "loss.n_occ_queries": 64, "mesh_resolution": 24,
    # the from-scratch ViT these settings were made for (tiny's default is the frozen EfficientNet-Lite0)
    "detector.backbone": "vit", "detector.backbone_layers": [], "detector.backbone_frozen": False,
}


# The run's temporary folder, replaced by "BASE" in text before it is fingerprinted.
_BASE: list[str] = []
# Top-level entries made by training: compared with the model profile (golden_fingerprint).
MODEL_ENTRIES = ("train_logs", "predict")


def _text(data: str) -> str:
    for b in _BASE:
        data = data.replace(b, "BASE")
    return data


def _tree(root: Path) -> dict[str, dict]:
    return tree_fingerprint(root, _text)


def _log(path: Path) -> dict:
    """A training log without its wall-clock columns."""
    import csv

    rows = list(csv.DictReader(path.open(newline="")))
    keep = [k for k in (rows[0] if rows else {}) if k not in WALL_CLOCK_KEYS]
    return text_fingerprint(json.dumps([{k: r[k] for k in keep} for r in rows]))


def _cli(*args: str) -> str:
    """Run one CLI command in-process; its stdout (the text a user sees)."""
    from lvs6d.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main([str(a) for a in args])
    assert rc == 0, f"lvs6d {' '.join(map(str, args))} exited {rc}"
    return _text(buf.getvalue())


def _sets() -> list[str]:
    out = []
    for k, v in MODEL_SETS.items():
        out += ["--set", f"{k}={json.dumps(v)}"]
    return out


def _torch_dataset(root: Path) -> dict[str, dict]:
    """Fingerprints of every item of the torch ``Dataset`` ("ITEM/KEY")."""
    from lvs6d.loaders import ItemContents, build_stereo_dataset

    out = {}
    ds = build_stereo_dataset(root, split="train", contents=ItemContents(with_masks=True, with_depth=True),
                              min_visible_px=0)
    for i in range(len(ds)):
        item = ds[i]
        for k in sorted(item):
            v = item[k]
            if isinstance(v, (dict, str, list, tuple)) and not hasattr(v, "numpy"):
                out[f"{i}/{k}"] = {"kind": "json", "value": json.loads(json.dumps(v, default=str))}
            else:
                out[f"{i}/{k}"] = array_fingerprint(v.numpy() if hasattr(v, "numpy") else np.asarray(v))
    return out


def run(base: Path) -> dict[str, object]:
    """Every digest of the fixed run, computed under ``base`` (an empty folder)."""
    import torch

    torch.set_num_threads(1)
    out: dict[str, object] = {}
    _BASE[:] = [str(base.resolve()), str(base)]
    root = base / "ds"
    _cli("render", "--config", SMALL, "--out", root, "--scenes", "2", "--seed", "5", "--quiet",
         "--set", "objects.instances_per_category=1")
    _cli("shapes", root, "--n-uniform", "2000", "--n-near", "1000", "--workers", "1", "--quiet")
    out["dataset"] = _tree(root)
    out["validate_stdout"] = text_fingerprint(_cli("validate", root))

    split_root = base / "split"
    shutil.copytree(root, split_root)
    _cli("split", split_root, "--samples", "2000", "--seed", "1", "--quiet")
    out["split"] = {k: v for k, v in _tree(split_root).items() if out["dataset"].get(k) != v}

    out["torch_dataset"] = _torch_dataset(root)

    pred = base / "oracle"
    _cli("baseline", root, "--method", "oracle", "--split", "train", "--out", pred / "predictions.json", "--quiet")
    out["oracle"] = _tree(pred)
    for protocol in ("lvs6d", "unipr"):
        rep = base / f"eval_{protocol}"
        stdout = _cli("eval", root, "--predictions", pred / "predictions.json", "--split", "train",
                      "--protocol", protocol, "--out", rep, "--per-category")
        out[f"eval_{protocol}"] = {"json": file_fingerprint(rep.with_suffix(".json"), "eval.json", _text),
                                   "md": file_fingerprint(rep.with_suffix(".md"), "eval.md", _text),
                                   "stdout": text_fingerprint(stdout)}

    for fmt in ("coco", "unipr"):
        exp = base / f"export_{fmt}"
        _cli("export", root, "--format", fmt, "--split", "train", "--out", exp)
        out[f"export_{fmt}"] = _tree(exp)
    out["bop_params_stdout"] = text_fingerprint(_cli("export", root, "--format", "bop-params"))
    out["stats_stdout"] = text_fingerprint(_cli("stats", root, "--no-plot"))

    model = base / "model"
    _cli("train-vae", root, "--out", model / "vae", "--quiet", "--batch-size", "2",
         *_sets(), "--set", "train_vae.steps=3")
    _cli("train", root, "--vae", model / "vae" / "checkpoint.pt", "--out", model / "det", "--quiet",
         "--max-frames", "2", "--set", "detector.query_init=learned", *_sets(), "--set", "train.steps=3")
    out["train_logs"] = {p: _log(model / p)
                         for p in ("vae/log.csv", "det/log.csv") if (model / p).is_file()}
    pdir = base / "predict"
    _cli("predict", "--checkpoint", model / "det" / "checkpoint.pt", "--dataset", root, "--split", "train",
         "--out", pdir, "--score-threshold", "0", "--max-objects", "3")
    out["predict"] = _tree(pdir)
    return out


def main(argv: list[str]) -> int:
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        got = run(Path(d))
    text = json.dumps(got, indent=1, sort_keys=True) + "\n"
    if "--write" in argv:
        GOLDEN.parent.mkdir(parents=True, exist_ok=True)
        GOLDEN.write_text(text)
        print(f"wrote {GOLDEN}")
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
