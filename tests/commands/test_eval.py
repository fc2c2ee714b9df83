"""lvs6d.commands.eval.print_tables: the terminal tables of ``lvs6d eval`` (rich), drawn from
the rows that lvs6d.eval.tables returns (the library prints nothing)."""

from __future__ import annotations

import math

from lvs6d.commands.eval import print_tables
from lvs6d.eval.summary import EvalSummary
from lvs6d.eval.tables import gt_rows, table_rows, to_markdown

METRICS = ("AP50", "APE")


def _counts(objects: int, kept: int) -> dict:
    return {"objects": objects, "kept": kept, "left_out": {"small": objects - kept}}


def _summary(method: str, ap: float) -> EvalSummary:
    return EvalSummary(
        method=method, protocol="lvs6d", split="test", metrics=METRICS,
        per_category={"mug": {"AP50": ap, "APE": 0.25, "subset": "easy"},
                      "bowl": {"AP50": math.nan, "APE": 0.5, "subset": "hard"}},
        subsets={"easy": {"AP50": ap, "APE": 0.25, "n_categories": 1},
                 "medium": {"AP50": math.nan, "APE": math.nan, "n_categories": 0},
                 "hard": {"AP50": 0.125, "APE": 0.5, "n_categories": 1}},
        overall={"AP50": ap / 2, "APE": 0.375, "n_categories": 2},
        gt_counts={"reasons": {"small": "< 200 px visible"},
                   "per_category": {"mug": _counts(4, 3), "bowl": _counts(2, 2)},
                   "subsets": {"easy": _counts(4, 3), "medium": _counts(0, 0), "hard": _counts(2, 2),
                               "none": _counts(0, 0)},
                   "overall": _counts(6, 5)})


def test_every_row_of_the_library_tables_is_printed(capsys):
    summaries = [_summary("oracle", 1.0), _summary("sgbm", 0.5)]
    print_tables(summaries, per_category=True)
    out = capsys.readouterr().out
    assert "protocol lvs6d, split test" in out and "ground truth scored" in out
    lines = out.splitlines()
    for rows in (table_rows(summaries, True)[1], gt_rows(summaries[0], True)[1]):
        for row in rows:   # each row is one printed line holding its cells in order
            assert any(_in_order(line, row) for line in lines), row
    # The medium subset has no category: no score row, only its ground-truth row, in the
    # terminal as in the Markdown.
    assert sum("Medium" in line for line in lines) == 1
    assert sum("| Medium |" in line for line in to_markdown(summaries).splitlines()) == 1


def test_without_per_category_only_the_scores_are_printed(capsys):
    print_tables([_summary("oracle", 1.0)])
    out = capsys.readouterr().out
    assert "ground truth scored" not in out and "mug" not in out
    assert "Overall" in out and "0.500" in out


def _in_order(line: str, cells: list[str]) -> bool:
    pos = 0
    for c in cells:
        pos = line.find(c, pos)
        if pos < 0:
            return False
        pos += len(c)
    return True
