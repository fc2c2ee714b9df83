"""torch is an optional dependency (the ``model`` extra): imported at first use, never at import."""

from __future__ import annotations

INSTALL_HINT = "pip install 'lvs6d[model]' (or pip install torch)"


def require_torch(what: str):
    """The ``torch`` module, or an ImportError naming ``what`` needs it and how to install it."""
    try:
        import torch
    except ImportError as e:
        raise ImportError(f"{what} needs PyTorch, which is not installed: {INSTALL_HINT}") from e
    return torch
