"""Fixtures of the loader tests."""

from __future__ import annotations

import pytest
from shards_cases import render_multi_dataset


@pytest.fixture(scope="module")
def multi(tmp_path_factory):
    """The shared 3-scene x 2-pair dataset (:func:`shards_cases.render_multi_dataset`)."""
    return render_multi_dataset(tmp_path_factory.getbasetemp())
