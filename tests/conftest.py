"""Shared fixtures: a tiny rendered dataset (1 scene x 2 stereo pairs, 320 x 200) with shape
samples, rendered once per session (used by tests/data and tests/export)."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def render_tiny_dataset(base: Path) -> Path:
    """Render into ``base/tiny_lvs6d`` unless a previous fixture of this session did."""
    from lvs6d.cli import main

    root = base / "tiny_lvs6d"
    if (root / ".fixture_ready").is_file():
        return root
    assert main(["render", "--config", str(REPO / "scenes" / "small.yaml"), "--out", str(root),
                 "--scenes", "1", "--quiet", "--set", "objects.instances_per_category=1"]) == 0
    assert main(["shapes", str(root), "--n-uniform", "2000", "--n-near", "1000", "--workers", "1",
                 "--quiet"]) == 0
    (root / ".fixture_ready").write_text("ok\n")
    return root


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory) -> Path:
    return render_tiny_dataset(tmp_path_factory.getbasetemp())
