"""Scores to Easy / Medium / Hard: tertiles are thirds in score order, thresholds are honoured."""

from __future__ import annotations

import numpy as np
import pytest

from lvs6d.config import SplitsConfig
from lvs6d.splits.assign import SUBSETS, assign_subsets, build_subsets

ORDER = {s: i for i, s in enumerate(SUBSETS)}


def tertiles(scores):
    return assign_subsets(scores, method="tertiles", easy_max_score=0.33, hard_min_score=0.66)


@pytest.mark.parametrize("n", range(1, 31))
def test_tertiles_are_roughly_equal_thirds_in_score_order(n):
    scores = {f"c{i:02d}": float(x) for i, x in enumerate(np.random.default_rng(n).random(n))}
    sub = tertiles(scores)
    sizes = [sum(v == s for v in sub.values()) for s in SUBSETS]
    assert sum(sizes) == n and all(abs(k - n / 3) <= 1 for k in sizes), sizes
    assert sizes[0] == sizes[2]  # symmetric
    ranked = sorted(scores, key=scores.get)
    assert [ORDER[sub[c]] for c in ranked] == sorted(ORDER[sub[c]] for c in ranked)  # monotone


def test_tertiles_of_26_are_9_8_9():
    sub = tertiles({f"c{i}": i / 25 for i in range(26)})
    assert [sum(v == s for v in sub.values()) for s in SUBSETS] == [9, 8, 9]


def test_tie_across_a_boundary_goes_to_medium_together():
    scores = {"a": 0.0, "b": 0.1, "c": 0.5, "d": 0.5, "e": 0.9, "f": 1.0}  # 2 / 2 / 2 boundary at c|d
    sub = tertiles({**scores, "b": 0.5})                                   # b ties with c and d
    assert sub["b"] == sub["c"] == sub["d"] == "medium"
    assert sub["a"] == "easy" and sub["f"] == "hard"
    assert set(tertiles({"x": 0.5, "y": 0.5}).values()) == {"medium"}
    assert tertiles({"only": 0.0}) == {"only": "medium"}


def test_tertiles_independent_of_input_order():
    rng = np.random.default_rng(1)
    scores = {f"c{i}": float(rng.random()) for i in range(20)}
    keys = list(scores)
    rng.shuffle(keys)
    assert tertiles(scores) == tertiles({k: scores[k] for k in keys})


def test_thresholds_honoured():
    rng = np.random.default_rng(2)
    scores = {f"c{i}": float(x) for i, x in enumerate(rng.random(200))}
    for lo, hi in ((0.33, 0.66), (0.2, 0.8), (0.5, 0.5)):
        sub = assign_subsets(scores, method="thresholds", easy_max_score=lo, hard_min_score=hi)
        for c, s in scores.items():
            assert sub[c] == ("easy" if s <= lo else "hard" if s >= hi else "medium")
    with pytest.raises(ValueError):
        assign_subsets(scores, method="thresholds", easy_max_score=0.7, hard_min_score=0.3)
    with pytest.raises(ValueError):
        assign_subsets(scores, method="quartiles", easy_max_score=0.3, hard_min_score=0.6)


def test_build_from_config():
    scores = {"a": 0.1, "b": 0.4, "c": 0.9}
    assert build_subsets(scores, SplitsConfig()) == {"a": "easy", "b": "medium", "c": "hard"}
    cfg = SplitsConfig(subset_method="thresholds", easy_max_score=0.45, hard_min_score=0.5)
    assert build_subsets(scores, cfg) == {"a": "easy", "b": "easy", "c": "hard"}
