"""The interface every evaluation protocol implements (:data:`lvs6d.config.evaluators.EVALUATORS`).

A protocol scores each category of a split from the ground truth and a predictions file, says
which ground-truth objects it leaves out and why, and combines categories into a subset's (or
the overall) values; :mod:`lvs6d.eval.summary` does the rest (per-subset tables, ground-truth
bookkeeping, reports), the same for every protocol.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from typing import Any, Protocol


class CategoryScores(Protocol):
    """What a protocol gives per category: its metric values and counts."""

    @property
    def metrics(self) -> dict: ...

    @property
    def n_gt(self) -> int: ...

    @property
    def n_pred(self) -> int: ...

    @property
    def n_matched(self) -> int: ...


class Evaluator(abc.ABC):
    """One protocol.

    Class attributes: ``metrics`` (names, in display order) and ``has_overall`` (whether it has
    an overall row beside the Easy / Medium / Hard subsets); ``name`` is the name it is
    registered under.
    """

    metrics: tuple[str, ...] = ()
    has_overall: bool = True
    name: str = ""          # its registered name; :func:`lvs6d.eval.summary.build_evaluator` sets it

    @abc.abstractmethod
    def exclusion_texts(self) -> dict[str, str]:
        """Reason key -> the words the reports use for ground truth left out for that reason."""

    @abc.abstractmethod
    def gt_exclusion(self, g: Any) -> str | None:
        """Why ground-truth object ``g`` (:class:`lvs6d.eval.ground_truth.GTObject`) is not
        scored (a key of :meth:`exclusion_texts`), or None when it is."""

    @abc.abstractmethod
    def evaluate(self, gt: Any, preds: Any) -> Mapping[str, CategoryScores]:
        """Category -> its scores, for a :class:`~lvs6d.eval.ground_truth.GroundTruth` and the
        predictions of that split."""

    @abc.abstractmethod
    def combine(self, results: list[Any]) -> dict:
        """The metric values of a group of categories (a subset, or all), plus ``n_categories``."""
