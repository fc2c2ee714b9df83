"""Paired ``save_*`` / ``load_*`` for the files of a dataset: JSON, PNG images, depth, PLY.

Every save is atomic: the bytes go to a temporary file beside the target, which is renamed
over it when complete, so an interrupted run never leaves a half-written file under its
final name (:func:`lvs6d.atomic.atomic_write_bytes`). A write that fails (a full disk) raises
:class:`lvs6d.atomic.WriteError` naming the file.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from lvs6d.atomic import atomic_write_bytes
from lvs6d.dataset.png import encode_png


def _json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def dumps_json(content, compact_lists: bool = True) -> str:
    """JSON text: sorted keys, one entry per line, and BOP-style flat numeric lists kept on one line."""
    text = json.dumps(content, indent=2, sort_keys=True, default=_json_default)
    if compact_lists:
        # Collapse lists of plain numbers onto one line (as bop_toolkit writes cam_R_m2c etc.).
        import re
        text = re.sub(r"\[\s*([-0-9eE.+,\s]+?)\s*\]",
                      lambda m: "[" + ", ".join(x.strip() for x in m.group(1).split(",")) + "]", text)
    return text + "\n"


def save_json(path: str | Path, content) -> None:
    atomic_write_bytes(Path(path), dumps_json(content).encode())


def load_json(path: str | Path, keys_to_int: bool = False):
    """Read JSON; ``keys_to_int`` turns the top-level keys into ints (im_id / obj_id keys)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: missing") from None
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from None
    except RecursionError:
        raise ValueError(f"{path}: not valid JSON (nested deeper than the JSON reader allows)") from None
    if keys_to_int and isinstance(data, dict):
        data = {int(k): v for k, v in data.items()}
    return data


def save_png(path: str | Path, image: np.ndarray, compression: int = 1) -> None:
    """Write (H, W, 3) uint8 RGB, (H, W) uint8 or (H, W) uint16 as PNG."""
    if image.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"{path}: PNG needs uint8 or uint16, got {image.dtype}")
    atomic_write_bytes(Path(path), encode_png(image, compression))


def load_png(path: str | Path) -> np.ndarray:
    """Read a PNG written by :func:`save_png` (RGB order, dtype as stored)."""
    import cv2
    path = Path(path)
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ValueError(f"{path}: missing or not a readable PNG")
    return img[:, :, ::-1].copy() if img.ndim == 3 else img


def decode_png(data: bytes, where: str) -> np.ndarray:
    """A PNG's pixels from its bytes (a shard member), exactly as :func:`load_png` reads the same
    bytes from a file (one decoder: OpenCV's libpng); ValueError naming ``where`` otherwise."""
    import cv2
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) if len(data) else None
    if img is None:
        raise ValueError(f"{where}: not a readable PNG")
    return img[:, :, ::-1].copy() if img.ndim == 3 else img


def depth_to_png_values(depth_m: np.ndarray, depth_scale: float) -> np.ndarray:
    """(H, W) float metres -> (H, W) uint16 with value * depth_scale = mm; 0 = no surface.

    Depths beyond the uint16 range (65535 * depth_scale mm) are stored as 0 (invalid), not
    clipped, so that no stored value is wrong.
    """
    v = np.rint(np.asarray(depth_m, np.float64) * 1000.0 / depth_scale)
    v[(v > 65535) | ~np.isfinite(v) | (v < 0)] = 0
    return v.astype(np.uint16)


def save_depth(path: str | Path, depth_m: np.ndarray, depth_scale: float, compression: int = 1) -> None:
    save_png(path, depth_to_png_values(depth_m, depth_scale), compression)


def load_depth(path: str | Path, depth_scale: float) -> np.ndarray:
    """(H, W) float64 metres (0 where no surface)."""
    return png_values_to_depth(load_png(path), depth_scale, str(path))


def png_values_to_depth(values: np.ndarray, depth_scale: float, where: str) -> np.ndarray:
    """A depth PNG's (H, W) uint16 values as (H, W) float64 metres (0 where no surface);
    ValueError naming ``where`` for another dtype."""
    if values.dtype != np.uint16:
        raise ValueError(f"{where}: depth must be uint16 PNG, got {values.dtype}")
    return values.astype(np.float64) * depth_scale / 1000.0


def save_ply_mm(path: str | Path, vertices_mm: np.ndarray, faces: np.ndarray,
                vertex_colors: np.ndarray | None, normals: np.ndarray | None = None) -> None:
    """Binary PLY (BOP models): (V, 3) float vertices in mm, (F, 3) faces, (V, 3|4) uint8 colours."""
    import trimesh
    m = trimesh.Trimesh(vertices=np.asarray(vertices_mm, np.float64), faces=faces, process=False,
                        vertex_normals=normals)
    if vertex_colors is not None:
        m.visual = trimesh.visual.ColorVisuals(m, vertex_colors=np.asarray(vertex_colors, np.uint8))
    data = trimesh.exchange.ply.export_ply(m, encoding="binary", include_attributes=False)
    atomic_write_bytes(Path(path), data)


def load_ply(path: str | Path):
    """A PLY model as a trimesh.Trimesh (units as stored: mm for BOP models)."""
    import trimesh
    path = Path(path)
    try:
        return trimesh.load(path, force="mesh", process=False)
    except Exception as e:  # trimesh raises many kinds
        raise ValueError(f"{path}: cannot read mesh ({e})") from None
