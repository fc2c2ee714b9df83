"""Optional dependencies: imported at the point of use, with one message saying how to install them.

lvs6d imports without its extras (``model``, ``export``, ``sim``, ``blender``, ``ray``); a
function that needs one calls :func:`optional_import` where it runs, which returns the module or
raises :class:`MissingDependencyError` naming what needs it and the pip command, e.g.::

    mcubes = optional_import("mcubes", purpose="mesh extraction", package="PyMCubes", extra="model")
    # -> MissingDependencyError: mesh extraction needs PyMCubes, which cannot be imported
    #    (No module named 'mcubes'): pip install 'lvs6d[model]' (the 'model' extra; or pip install
    #    pymcubes)

:func:`is_available` answers "is it installed?" without importing it (for ``auto`` choices and
test skips, where importing would be slow or bind global state such as OpenGL's platform), and
:func:`try_import` returns the module or None where a missing module has a fallback.

This is the only module of lvs6d that catches ImportError (tests/test_single_optional_import.py).
"""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType


class MissingDependencyError(ImportError, RuntimeError):
    """An optional dependency is missing (or broken). Both an ImportError and a RuntimeError, so
    callers that caught either before the helper existed still catch it."""


def install_hint(*, package: str, extra: str | None = None, pip: str | None = None) -> str:
    """The pip command for ``package``: ``pip install 'lvs6d[EXTRA]' (the 'EXTRA' extra; or pip
    install PIP)`` with an extra, ``pip install PIP`` without one (``pip`` defaults to ``package``)."""
    pip = pip or package
    if extra:
        return f"pip install 'lvs6d[{extra}]' (the '{extra}' extra; or pip install {pip})"
    return f"pip install {pip}"


def optional_import(module: str, *, purpose: str, package: str | None = None, extra: str | None = None,
                    pip: str | None = None, alternative: str = "",
                    error: type[Exception] = MissingDependencyError) -> ModuleType:
    """The module ``module`` (dotted names allowed), imported now, or ``error`` with the message
    "PURPOSE needs PACKAGE, which cannot be imported (WHY): pip install ...[; ALTERNATIVE]".

    Parameters
    ----------
    module : the import name, e.g. "pycocotools.mask".
    purpose : what needs it, the message's subject, e.g. "mesh extraction".
    package : the name users know it by (default: ``module``'s top-level name), e.g. "PyMCubes".
    extra : the lvs6d pip extra that installs it ("model", "export", "sim", "blender", "ray").
    pip : the requirement to pip install without the extra (default: ``package``), e.g.
        "open3d-cpu==0.20.0".
    alternative : appended after "; " (another way that needs no install), e.g. "or use method='exact'".
    error : the exception class raised (one argument: the message); the cause is the ImportError.
    """
    try:
        return importlib.import_module(module)
    except ImportError as e:
        hint = install_hint(package=package or module.split(".")[0], extra=extra, pip=pip)
        alt = f"; {alternative}" if alternative else ""
        raise error(f"{purpose} needs {package or module.split('.')[0]}, which cannot be imported "
                    f"({e}): {hint}{alt}") from e


def try_import(module: str) -> ModuleType | None:
    """The module ``module``, or None when it cannot be imported (for code with a fallback)."""
    try:
        return importlib.import_module(module)
    except ImportError:
        return None


def is_available(module: str) -> bool:
    """Whether ``module`` is installed, found without importing it (a dotted name imports only
    its parent packages); False when a parent is missing or the name is malformed."""
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False
