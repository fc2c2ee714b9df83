"""Pre-trained weights files: read safely, or not at all when a checkpoint brings every weight.

:func:`load_state_file` reads a state dict with ``torch.load(weights_only=True)`` (a pickle that
would run code is refused); backbones built inside :func:`without_pretrained_weights` (or on
torch's meta device) skip their weights file (:func:`building_without_weights`).
"""

from __future__ import annotations

import contextlib
import contextvars

import torch


def load_state_file(path: str, what: str) -> dict:
    """A state dict from ``path`` read with ``torch.load(weights_only=True)`` (tensors and plain
    data only: a pickle that would run code is refused); ValueError naming the file otherwise."""
    import pickle
    from pathlib import Path

    if not Path(path).is_file():
        raise FileNotFoundError(f"{path}: no such {what} weights file")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:
        raise ValueError(f"{path}: refused as {what} weights: the file holds Python objects other than "
                         f"tensors, which could run code when loaded ({str(e).splitlines()[0][:160]})") from None
    except Exception as e:
        raise ValueError(f"{path}: not a readable {what} weights file ({type(e).__name__}: {e})") from None
    if isinstance(state, dict) and "model" in state and isinstance(state["model"], dict):
        state = state["model"]
    if not isinstance(state, dict) or not all(torch.is_tensor(v) for v in state.values()):
        raise ValueError(f"{path}: not a state dict (a mapping of names to tensors) of {what}")
    return state


_NO_PRETRAINED = contextvars.ContextVar("lvs6d_no_pretrained", default=False)


@contextlib.contextmanager
def without_pretrained_weights():
    """Build backbones without reading their pretrained weights files: for a model whose every
    weight comes from a checkpoint next (a ``paper`` checkpoint then predicts without the DINOv2
    .pth it was trained from)."""
    token = _NO_PRETRAINED.set(True)
    try:
        yield
    finally:
        _NO_PRETRAINED.reset(token)


def building_without_weights() -> bool:
    """True inside ``with torch.device("meta")`` (shapes only) or :func:`without_pretrained_weights`:
    no weights to read."""
    return _NO_PRETRAINED.get() or torch.empty(0).device.type == "meta"


