"""Seen / unseen instances and train / test backgrounds, from names alone.

Both splits work before any dataset exists (``lvs6d render --split test`` calls them on the
catalogue to sample unseen instances only). Each item gets a pseudo-random draw,
``sha256(seed, name)`` read as an integer; within a group (an instance's category; all
HDRIs form one group) the items with the lowest draws are held out. So a split depends on
the seed and the names only, never on the order of the input or on Python's ``hash``, and
raising the fraction only moves more items to the held-out side.

How many are held out of a group of n: round(fraction x n) (half up), then at least one
when n >= 2 and fraction > 0, and at most n - 1, so every category keeps a seen instance.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Mapping, Sequence

from lvs6d.catalogue.base import ObjectKey

TRAIN, TEST = "train", "test"
SPLITS = (TRAIN, TEST)


def draw(seed: int, name: str) -> int:
    """The pseudo-random draw of one item: sha256 of "seed/name" as a 256-bit integer."""
    return int.from_bytes(hashlib.sha256(f"{int(seed)}/{name}".encode("utf-8")).digest(), "big")


def n_held_out(n: int, fraction: float) -> int:
    """Items held out of a group of ``n`` (see the module docstring)."""
    if not 0.0 <= fraction < 1.0:
        raise ValueError(f"held-out fraction must be in [0, 1), got {fraction}")
    if n <= 1 or fraction == 0.0:
        return 0
    return min(max(int(fraction * n + 0.5), 1), n - 1)


def _split_group(names: Sequence[str], fraction: float, seed: int) -> dict[str, str]:
    order = sorted(set(names), key=lambda s: (draw(seed, s), s))
    k = n_held_out(len(order), fraction)
    return {s: (TEST if i < k else TRAIN) for i, s in enumerate(order)}


def instance_split(keys: Sequence[ObjectKey], *, unseen_fraction: float, seed: int) -> dict[ObjectKey, str]:
    """Seen ("train") / unseen ("test") instances, per category.

    Parameters
    ----------
    keys : sequence of ObjectKey
        The objects (any order; duplicates count once).
    unseen_fraction : float
        Share of each category's instances held out, in [0, 1).
    seed : int
        Split seed (``splits.seed``).

    Returns
    -------
    dict ObjectKey -> "train" | "test", in the order of ``keys``.
    """
    by_cat: dict[str, list[ObjectKey]] = {}
    for k in keys:
        by_cat.setdefault(k.category, []).append(k)
    split: dict[ObjectKey, str] = {}
    for cat_keys in by_cat.values():
        names = {str(k): k for k in cat_keys}  # "source/category/instance", unique per key
        for name, s in _split_group(list(names), unseen_fraction, seed).items():
            split[names[name]] = s
    return {k: split[k] for k in keys}


def hdri_split(names: Sequence[str], *, test_fraction: float, seed: int) -> dict[str, str]:
    """Train / test backgrounds: the same rule as :func:`instance_split`, one group.

    names : sequence of str, stable HDRI names (file names, not absolute paths, so that the
    split survives moving the folder). Returns dict name -> "train" | "test", input order.
    """
    split = _split_group([str(n) for n in names], test_fraction, seed)
    return {n: split[str(n)] for n in names}


def filter_keys(keys: Iterable[ObjectKey], split_map: Mapping[ObjectKey, str], split: str) -> list[ObjectKey]:
    """The keys whose split is ``split``, in input order; a key missing from the map raises."""
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    keys = list(keys)
    missing = [str(k) for k in keys if k not in split_map]
    if missing:
        raise ValueError(f"{len(missing)} keys have no split, e.g. {missing[0]}")
    return [k for k in keys if split_map[k] == split]


def build_instance_split(keys: Sequence[ObjectKey], splits_cfg) -> dict[ObjectKey, str]:
    """Factory: the instance split an :class:`lvs6d.config.SplitsConfig` describes."""
    return instance_split(keys, unseen_fraction=splits_cfg.unseen_fraction, seed=splits_cfg.seed)


def build_hdri_split(names: Sequence[str], splits_cfg) -> dict[str, str]:
    """Factory: the HDRI split an :class:`lvs6d.config.SplitsConfig` describes."""
    return hdri_split(names, test_fraction=splits_cfg.hdri_test_fraction, seed=splits_cfg.seed)
