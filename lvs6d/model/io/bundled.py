"""The trained ``tiny`` model that ships inside the package (``lvs6d/model/weights/``).

``lvs6d predict`` uses it when no ``--checkpoint`` is given. The folder holds packed checkpoints
(:func:`lvs6d.model.io.checkpoint.pack_checkpoint`: no optimiser state, no frozen EfficientNet-Lite0
weights, which come with the ``model`` extra and are checked against the digest recorded at
packing), ``manifest.json`` (the sha256 of each file, checked before a file is read, so a
damaged install says so instead of loading noise) and ``MODEL_CARD.md`` (data, seed, steps,
time and metrics). ``scripts/train_bundled.sh`` reproduces the files from scratch.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from lvs6d.atomic import atomic_write_bytes

WEIGHTS_DIR = Path(__file__).resolve().parents[1] / "weights"   # lvs6d/model/weights
MANIFEST = "manifest.json"
# role -> file name in WEIGHTS_DIR
FILES = {"detector": "tiny_unipr.pt", "classifier": "tiny_classifier.pt", "shape": "tiny_shape.pt"}


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def manifest(weights_dir: Path | None = None) -> dict:
    """``manifest.json`` of the weights folder (default :data:`WEIGHTS_DIR`): {"files": {name:
    sha256}, ...}; {} when absent."""
    path = Path(weights_dir or WEIGHTS_DIR) / MANIFEST
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
    except ValueError as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from None
    if not isinstance(data, dict) or not isinstance(data.get("files"), dict):
        raise ValueError(f"{path}: expected an object with a 'files' mapping")
    return data


def bundled_checkpoint(role: str, weights_dir: Path | None = None) -> Path | None:
    """The packaged checkpoint of ``role`` ("detector", "classifier" or "shape"), its sha256 checked
    against the manifest; None when this install ships none. ValueError naming the file when it
    is damaged."""
    if role not in FILES:
        raise ValueError(f"role must be one of {sorted(FILES)}, got {role!r}")
    weights_dir = Path(weights_dir or WEIGHTS_DIR)
    name = FILES[role]
    path = weights_dir / name
    if not path.is_file():
        return None
    want = manifest(weights_dir).get("files", {}).get(name)
    if want is None:
        raise ValueError(f"{path}: not listed in {weights_dir / MANIFEST}")
    if _sha256(path) != want:
        raise ValueError(f"{path}: damaged install (sha256 differs from {MANIFEST}); reinstall lvs6d")
    return path


def write_manifest(weights_dir: Path, info: dict | None = None) -> Path:
    """Record the sha256 of every FILES entry present in ``weights_dir`` (and ``info``)."""
    files = {n: _sha256(weights_dir / n) for n in sorted(FILES.values()) if (weights_dir / n).is_file()}
    out = weights_dir / MANIFEST
    atomic_write_bytes(out, (json.dumps({"files": files, **(info or {})}, indent=2) + "\n").encode())
    return out


def build_bundled(role: str) -> Path:
    """Factory: the packaged checkpoint of ``role``, or FileNotFoundError saying how to get one."""
    path = bundled_checkpoint(role)
    if path is None:
        raise FileNotFoundError(f"this install of lvs6d ships no {role} weights ({Path(WEIGHTS_DIR) / FILES[role]}); "
                                f"give --checkpoint, or run scripts/train_bundled.sh")
    return path
