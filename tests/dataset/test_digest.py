"""Dataset digests: equal for identical runs, blind to timings and dates, sensitive to content."""

import json

from lvs6d.dataset.digest import dataset_digest, file_digests


def _folder(root, created="2026-01-01", total=1.0, depth=b"\x00\x01"):
    (root / "train" / "000000" / "depth").mkdir(parents=True)
    (root / "dataset_info.json").write_text(json.dumps({"created": created, "seed": 3}))
    (root / "train" / "000000" / "scene_info.json").write_text(json.dumps({"seed": 3, "timings_s": {"total": total}}))
    (root / "train" / "000000" / "depth" / "000000.png").write_bytes(depth)
    return root


def test_timings_and_dates_do_not_count_but_content_does(tmp_path):
    a = _folder(tmp_path / "a")
    b = _folder(tmp_path / "b", created="2027-05-05", total=9.0)
    c = _folder(tmp_path / "c", depth=b"\x00\x02")
    assert dataset_digest(a) == dataset_digest(b)
    assert dataset_digest(a) != dataset_digest(c)
    diff = {k for k, v in file_digests(a).items() if file_digests(c)[k] != v}
    assert diff == {"train/000000/depth/000000.png"}
