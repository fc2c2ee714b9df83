"""Pack trained checkpoints into lvs6d/model/weights/ (what `lvs6d predict` uses by default).

    python scripts/pack_bundled.py [--detector RUN/det/checkpoint.pt] [--classifier RUN/cls/checkpoint.pt] \
        [--shape RUN/shape/checkpoint.pt] [--out lvs6d/model/weights] [--info KEY=VALUE ...]

Each checkpoint is packed (lvs6d.model.io.checkpoint.pack_checkpoint: no optimiser state, no frozen
EfficientNet-Lite0 weights, which come with the `model` extra, their digest kept), written under
its bundled name, and manifest.json records the sha256 of each file plus the --info entries (the
entries already there are kept unless given again; a role not given keeps its file). The
packed files are then loaded back and checked to predict exactly what the originals predict on
a fixed input. Refuses to write more than 30 MB in all.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from lvs6d.model.io.bundled import FILES, WEIGHTS_DIR, manifest, write_manifest  # noqa: E402
from lvs6d.model.io.checkpoint import load_classifier, load_unipr, load_vae, pack_checkpoint, update_checkpoint  # noqa: E402

MAX_BYTES = 30 * 1024 * 1024


def _same_detector(a: Path, b: Path) -> bool:
    (ma, cfg, _), (mb, _, _) = load_unipr(a), load_unipr(b)
    H, W = cfg.detector.input_hw
    x = torch.rand(1, 3, H, W, generator=torch.Generator().manual_seed(0))
    K = torch.tensor([[[0.4 * W, 0, W / 2], [0, 0.4 * W, H / 2], [0, 0, 1]]])
    with torch.no_grad():
        oa, ob = ma(x, x.roll(3, -1), K, torch.tensor([0.13]))[-1], mb(x, x.roll(3, -1), K, torch.tensor([0.13]))[-1]
    oa.pop("dense", None), ob.pop("dense", None)
    return all(torch.equal(oa[k], ob[k]) for k in oa)


def _same_classifier(a: Path, b: Path) -> bool:
    (ma, cfg, _), (mb, _, _) = load_classifier(a), load_classifier(b)
    H, W = cfg["input_hw"]
    x = torch.rand(1, 3, H, W, generator=torch.Generator().manual_seed(0))
    boxes = torch.tensor([[10.0, 10.0, 60.0, 50.0], [0.3 * W, 0.2 * H, 0.8 * W, 0.9 * H]])
    with torch.no_grad():
        return torch.equal(ma.head(ma.pooled(x, boxes)), mb.head(mb.pooled(x, boxes)))   # names and box deltas


def _same_shape(a: Path, b: Path) -> bool:
    (va, _, _), (vb, _, _) = load_vae(a), load_vae(b)
    g = torch.Generator().manual_seed(0)
    pts, q = torch.rand(2, 1024, 3, generator=g) * 1.2 - 0.6, torch.rand(2, 512, 3, generator=g) * 2 - 1
    with torch.no_grad():
        return torch.equal(va.decode(va.encode(pts)[0], q), vb.decode(vb.encode(pts)[0], q))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--detector", default="")
    p.add_argument("--classifier", default="")
    p.add_argument("--shape", default="", help="checkpoint of lvs6d train-vae trained on single views (the completer)")
    p.add_argument("--out", default=str(WEIGHTS_DIR))
    p.add_argument("--info", action="append", default=[], metavar="KEY=VALUE", help="extra manifest entries")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a top-level detector config field to change in the packed file, e.g. score_threshold=0.2 "
                        "(the prediction settings chosen on a validation split)")
    p.add_argument("--extent-prior-from", default="", metavar="DATASET",
                   help="write the category proportions of DATASET's training instances into the packed "
                        "classifier (for the box fit; train-classifier records them itself since they exist)")
    a = p.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    pairs = []
    for src, role, same in ((a.detector, "detector", _same_detector), (a.classifier, "classifier", _same_classifier),
                            (a.shape, "shape", _same_shape)):
        if src:
            pairs.append((Path(src), out / FILES[role], same))
    if not pairs:
        raise SystemExit("give at least one of --detector, --classifier, --shape")
    old_info = {k: v for k, v in manifest(out).items() if k != "files"}
    for src, dst, same in pairs:
        pack_checkpoint(src, dst)
        if not same(src, dst):
            raise SystemExit(f"{dst}: the packed checkpoint does not predict what {src} does")
        print(f"{src} ({src.stat().st_size / 1e6:.1f} MB) -> {dst} ({dst.stat().st_size / 1e6:.1f} MB)")
    import yaml

    sets = {k: yaml.safe_load(v) for k, v in (item.split("=", 1) for item in a.set)}
    if sets and a.detector:
        update_checkpoint(out / FILES["detector"], config=sets)
        print(f"detector settings: {sets}")
    if a.extent_prior_from and a.classifier:
        from lvs6d.model.infer.boxfit import extent_prior_of

        prior = extent_prior_of(a.extent_prior_from, "train")
        update_checkpoint(out / FILES["classifier"], extra={"extent_prior": {c: list(e) for c, e in prior.items()}})
        print(f"classifier extent prior: {len(prior)} categories from {a.extent_prior_from}")
    total = sum((out / name).stat().st_size for name in FILES.values() if (out / name).is_file())
    if total > MAX_BYTES:
        raise SystemExit(f"{out}: {total / 1e6:.1f} MB of weights, more than the 30 MB the package may carry")
    info = {**old_info, **dict(item.split("=", 1) for item in a.info)}
    if a.classifier:  # the names the bundled model can give
        info["categories"] = sorted(set(load_classifier(out / FILES["classifier"])[2]["extra"]["category_names"].values()))
    print(f"wrote {write_manifest(out, info)} ({total / 1e6:.1f} MB of weights)")


if __name__ == "__main__":
    main()
