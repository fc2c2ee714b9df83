"""torch is an optional dependency (the ``model`` extra): imported at first use, never at import."""

from __future__ import annotations

from lvs6d.optional import optional_import


def require_torch(what: str):
    """The ``torch`` module, or an ImportError naming ``what`` needs it and how to install it."""
    return optional_import("torch", purpose=what, package="PyTorch", extra="model", pip="torch")
