"""Paired save / load of sampled scenes as JSON (what ``lvs6d sample`` writes)."""

from __future__ import annotations

import json
import os
from pathlib import Path

from lvs6d.scene.data import Scene


def scene_to_json(scene: Scene) -> str:
    """Canonical JSON text of a scene: same scene, same bytes."""
    return json.dumps(scene.to_dict(), indent=1, sort_keys=True) + "\n"


def save_scene(path: str | Path, scene: Scene) -> Path:
    """Write ``scene`` atomically (temporary file, then rename)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        tmp.write_text(scene_to_json(scene))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def load_scene(path: str | Path) -> Scene:
    """Read a scene written by :func:`save_scene`."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: cannot read scene JSON ({e})") from None
    try:
        return Scene.from_dict(data)
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{path}: not a scene file (missing or bad field {e})") from None
