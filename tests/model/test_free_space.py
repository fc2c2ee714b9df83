"""lvs6d.model.infer.free_space: a detection whose disk the block matching sees through is
dropped; one on a surface, one behind an occluder, one over unmatched pixels and one with too few
matched pixels are kept; the stage runs in the pipeline by default and is switched by
postprocess.free_space."""

from __future__ import annotations

import numpy as np
import pytest

from lvs6d.model.infer.free_space import FreeSpaceParams, drop_see_through, see_through_fraction

K = np.array([[300.0, 0.0, 160.0], [0.0, 300.0, 100.0], [0.0, 0.0, 1.0]])
HW = (200, 320)


class Obj:
    def __init__(self, center_m, scale_m):
        self.center_m, self.scale_m = np.asarray(center_m, float), float(scale_m)


def _wall(z_m: float) -> np.ndarray:
    return np.full(HW, z_m)


def test_seen_through_is_dropped_and_a_surface_is_kept():
    depth = _wall(1.5)                       # a wall at 1.5 m, nothing in front of it
    ghost = Obj([0.0, 0.0, 0.8], 0.05)      # a detection floating 0.7 m in front of the wall
    on_wall = Obj([0.1, 0.0, 1.47], 0.05)   # one on it
    assert see_through_fraction(depth, K, ghost.center_m, ghost.scale_m) == 1.0
    assert see_through_fraction(depth, K, on_wall.center_m, on_wall.scale_m) == 0.0
    assert drop_see_through([ghost, on_wall], depth, K) == [on_wall]


def test_occluded_unmatched_and_sparse_disks_are_kept():
    p = FreeSpaceParams()
    behind = Obj([0.0, 0.0, 1.0], 0.05)
    occluded = _wall(0.6)                    # something nearer covers it: no evidence against it
    assert see_through_fraction(occluded, K, behind.center_m, behind.scale_m) == 0.0
    unmatched = np.full(HW, np.nan)          # a textureless or mirrored patch
    assert see_through_fraction(unmatched, K, behind.center_m, behind.scale_m) is None
    sparse = np.full(HW, np.nan)
    sparse[98:102, 158:163] = 3.0                    # 20 matched pixels in the disk, seen through
    assert p.min_pixels == 20 and see_through_fraction(sparse, K, behind.center_m, behind.scale_m) == 1.0
    sparse[98, 158] = np.nan                         # one too few to decide on
    assert see_through_fraction(sparse, K, behind.center_m, behind.scale_m) is None
    assert drop_see_through([behind], occluded, K) == [behind]
    assert drop_see_through([Obj([0.0, 0.0, -1.0], 0.05)], _wall(1.5), K)  # behind the camera: kept


def test_the_fraction_is_a_share_of_the_matched_pixels():
    depth = _wall(0.5)                                   # in front (no evidence) on the left half
    depth[:, 160:] = 2.0                                 # seen through on the right half
    depth[:, :150] = np.nan
    o = Obj([0.0, 0.0, 1.0], 0.1)                         # disk radius 0.7 * 30 = 21 px around (160, 100)
    f = see_through_fraction(depth, K, o.center_m, o.scale_m)
    assert 0.6 < f < 0.75                                # 160..181 of the matched 150..181 columns
    assert drop_see_through([o], depth, K, FreeSpaceParams(max_fraction=0.8)) == [o]
    assert drop_see_through([o], depth, K, FreeSpaceParams(max_fraction=0.5)) == []


def test_the_stage_is_in_the_pipeline_and_switched_by_the_config():
    from lvs6d.model.infer.postprocess import build_postprocess
    from lvs6d.model.infer.postprocess_config import STAGES, build_postprocess_config

    assert STAGES.index("refine") < STAGES.index("free_space") < STAGES.index("naming")
    cfg = build_postprocess_config(["postprocess.free_space=off", "postprocess.free_space_max_fraction=0.3"])
    stage = {s.name: s for s in build_postprocess(cfg).stages}["free_space"]
    assert stage.mode == "off" and stage.params()["free_space_max_fraction"] == 0.3
    from lvs6d.config import ConfigError
    with pytest.raises(ConfigError, match="postprocess.free_space_max_fraction"):
        build_postprocess_config(["postprocess.free_space_max_fraction=1.5"])
