"""``lvs6d export --format unipr`` into a folder holding an earlier export of the split: refused,
or with --overwrite its images and annotations replaced (other splits and files stay)."""

from __future__ import annotations

from lvs6d.export.unipr import clear_unipr_export, earlier_unipr_export


def test_overwrite_clears_only_the_splits_own_files(tmp_path):
    out = tmp_path / "out"
    for split in ("train", "test"):
        for view in ("left", "right"):
            d = out / f"lvs6d_{split}" / f"s3d_data_{view}"
            (d / "rgb").mkdir(parents=True)
            (d / "coco_annotations.json").write_text("{}\n")
            (d / "rgb" / "000000_000001.png").write_text("x")
    (out / "lvs6d_train" / "s3d_data_left" / "rgb" / "mine.png").write_text("x")
    (out / "category_info.json").write_text("{}\n")
    assert len(earlier_unipr_export(out, "train")) == 4 and earlier_unipr_export(out, "val") == []
    clear_unipr_export(out, "train")
    left = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert left == ["category_info.json", "lvs6d_test/s3d_data_left/coco_annotations.json",
                    "lvs6d_test/s3d_data_left/rgb/000000_000001.png", "lvs6d_test/s3d_data_right/coco_annotations.json",
                    "lvs6d_test/s3d_data_right/rgb/000000_000001.png", "lvs6d_train/s3d_data_left/rgb/mine.png"]
    assert not (out / "lvs6d_train" / "s3d_data_right").exists()


def test_a_symlinked_image_is_removed_as_a_link(tmp_path):
    target = tmp_path / "dataset.png"
    target.write_text("the dataset's image")
    rgb = tmp_path / "out" / "lvs6d_train" / "s3d_data_left" / "rgb"
    rgb.mkdir(parents=True)
    (rgb / "000000_000000.png").symlink_to(target)
    clear_unipr_export(tmp_path / "out", "train")
    assert target.read_text() == "the dataset's image" and not (tmp_path / "out" / "lvs6d_train").exists()
