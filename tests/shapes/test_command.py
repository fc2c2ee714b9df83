"""``lvs6d shapes DIR`` (lvs6d/commands/shapes.py) and its ``--preview`` PNG."""

import argparse

import numpy as np
import pytest

from lvs6d.commands import shapes as command

pytest.importorskip("open3d")
pytest.importorskip("igl")


def _run(*argv) -> int:
    parser = argparse.ArgumentParser()
    command.register(parser.add_subparsers())
    args = parser.parse_args(["shapes", *map(str, argv)])
    return args.func(args)


def test_writes_every_model_then_skips(small_dataset, capsys):
    assert _run(small_dataset, "--workers", 1, "--n-uniform", 2000, "--n-near", 1000) == 0
    out = capsys.readouterr().out
    assert "3 written" in out
    for obj_id in (1, 2, 7):
        with np.load(small_dataset / "shapes" / f"obj_{obj_id:06d}.npz") as z:
            assert z["query_points"].shape == (4000, 3) and int(z["n_uniform"]) == 2000
    assert _run(small_dataset, "--workers", 1) == 0
    assert "3 skipped" in capsys.readouterr().out


def test_broken_model_exits_non_zero_naming_it(small_dataset, capsys):
    (small_dataset / "models" / "obj_000001.ply").write_text("garbage")
    assert _run(small_dataset, "--workers", 1, "--n-uniform", 1000, "--n-near", 500) == 1
    err = capsys.readouterr().err
    assert "obj_000001.ply" in err


def test_not_a_dataset_folder(tmp_path, capsys):
    assert _run(tmp_path) == 1
    assert "models" in capsys.readouterr().err


def test_preview_png_shows_the_slices(small_dataset, tmp_path):
    from PIL import Image

    from lvs6d.shapes.preview import PANEL_PX, TITLE_PX

    png = tmp_path / "p.png"
    assert _run(small_dataset, "--preview", 2, "--preview-out", png, "--n-uniform", 4000, "--n-near", 2000) == 0
    assert (small_dataset / "shapes" / "obj_000002.npz").exists()
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape == (2 * (PANEL_PX + TITLE_PX), 3 * PANEL_PX, 3)
    # The z = 0 slice of a torus (major 0.04, minor 0.012 m; radius 0.052 m) is an annulus of
    # radii 1 and 0.028 / 0.052: pi (1 - 0.5385^2) / (2 * 1.1)^2 = 0.46 of the panel, less the
    # pixels that dots and outlines cover.
    panel = img[PANEL_PX + 2 * TITLE_PX:, :PANEL_PX]
    blue = np.all(panel == (170, 200, 255), axis=-1).mean()
    assert 0.40 < blue < 0.47, blue
    # And the centre of the panel (the hole of the torus) is not inside.
    c = PANEL_PX // 2
    assert not np.all(panel[c, c] == (170, 200, 255))
