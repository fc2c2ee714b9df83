"""lvs6d.optional: the one optional-import helper returns modules and names the pip command."""

from __future__ import annotations

import sys

import numpy
import pytest

from lvs6d.optional import MissingDependencyError, install_hint, is_available, optional_import, try_import


def test_an_installed_module_is_returned():
    assert optional_import("numpy", purpose="x") is numpy
    assert optional_import("numpy.linalg", purpose="x") is numpy.linalg
    assert try_import("numpy") is numpy
    assert is_available("numpy") and is_available("numpy.linalg")


def test_a_missing_module_names_purpose_package_and_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "mcubes", None)  # import mcubes -> ImportError
    with pytest.raises(MissingDependencyError) as info:
        optional_import("mcubes", purpose="mesh extraction", package="PyMCubes", extra="model", pip="pymcubes",
                        alternative="or skip meshes")
    msg = str(info.value)
    assert msg.startswith("mesh extraction needs PyMCubes, which cannot be imported (")
    assert msg.endswith(": pip install 'lvs6d[model]' (the 'model' extra; or pip install pymcubes); or skip meshes")
    assert isinstance(info.value.__cause__, ImportError)
    # callers written against either exception type still catch it
    assert isinstance(info.value, ImportError) and isinstance(info.value, RuntimeError)
    assert try_import("mcubes") is None


def test_the_error_class_can_be_chosen_and_defaults_name_the_module():
    class BackendError(RuntimeError):
        pass

    with pytest.raises(BackendError, match=r"^drawing needs lvs6d_no_such_pkg, .*: pip install lvs6d_no_such_pkg$"):
        optional_import("lvs6d_no_such_pkg.sub", purpose="drawing", error=BackendError)
    assert install_hint(package="pyrender", pip="pyrender PyOpenGL") == "pip install pyrender PyOpenGL"


def test_availability_is_checked_without_importing():
    assert not is_available("lvs6d_no_such_pkg")
    assert not is_available("lvs6d_no_such_pkg.sub")   # the parent is missing: False, not an error
    assert not is_available("")                         # malformed: False, not ValueError
    # a standard module nothing else here imports: found, and still not imported
    sys.modules.pop("wave", None)
    assert is_available("wave") and "wave" not in sys.modules


def test_call_sites_keep_their_messages(monkeypatch):
    from lvs6d.export.rle import mask_utils
    from lvs6d.loaders.optional_torch import require_torch

    monkeypatch.setitem(sys.modules, "pycocotools.mask", None)
    with pytest.raises(ImportError, match=r"COCO and UniPR exports needs pycocotools.*pip install 'lvs6d\[export\]'"
                                          r".*pip install pycocotools"):
        mask_utils()
    monkeypatch.setitem(sys.modules, "torch", None)
    with pytest.raises(ImportError, match=r"^the thing needs PyTorch.*pip install 'lvs6d\[model\]'"):
        require_torch("the thing")
