"""Tables of one or several :class:`~lvs6d.eval.summary.EvalSummary`: rows of strings and Markdown.

Two tables: the scores (one row per group and method) and the ground truth each group keeps
(objects, kept, and the count left out for each reason of the protocol). Library code returns
them; the terminal rendering (rich) is the CLI's, :mod:`lvs6d.commands.eval`.
"""

from __future__ import annotations

import math

from lvs6d.eval.summary import NO_SUBSET, SUBSETS, EvalSummary


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.3f}" if isinstance(v, float) else str(v)


def table_rows(summaries: list[EvalSummary], per_category: bool) -> tuple[list[str], list[list[str]]]:
    """(header, rows): one row per method and group (subsets, overall if the protocol has one,
    then categories)."""
    metrics = list(summaries[0].metrics)
    header = ["group", "method", *metrics]
    # (row name, where the row's values are in a summary: "subsets" / "overall" / "per_category", key)
    groups: list[tuple[str, str, str]] = [(s.capitalize(), "subsets", s) for s in SUBSETS]
    groups.append(("Overall", "overall", ""))
    if per_category:
        cats = sorted({c for e in summaries for c in e.per_category})
        groups += [(c, "per_category", c) for c in cats]
    rows = []
    for name, part, key in groups:
        for e in summaries:
            d = e.overall if part == "overall" else getattr(e, part).get(key)
            if d is None or d.get("n_categories", 1) == 0:
                continue
            rows.append([name, e.method, *[_fmt(d.get(m)) for m in metrics]])
    return header, rows


def gt_rows(summary: EvalSummary, per_category: bool) -> tuple[list[str], list[list[str]]]:
    """(header, rows) of the ground-truth table: per subset, the categories in no subset (not
    in any subset row), all objects, then per category."""
    counts = summary.gt_counts
    reasons = counts["reasons"]
    header = ["group", "objects", "scored", *reasons.values()]
    groups = [(s.capitalize(), counts["subsets"][s]) for s in SUBSETS]
    if counts["subsets"][NO_SUBSET]["objects"]:
        groups.append(("(no subset)", counts["subsets"][NO_SUBSET]))
    groups.append(("All", counts["overall"]))
    if per_category:
        groups += list(counts["per_category"].items())
    rows = [[name, str(c["objects"]), str(c["kept"]), *[str(c["left_out"][r]) for r in reasons]]
            for name, c in groups]
    return header, rows


def _markdown_table(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + ["| " + " | ".join(r) + " |" for r in rows]


def to_markdown(summaries: list[EvalSummary], per_category: bool = True) -> str:
    """A Markdown report: protocol and split, the scores, then the ground truth kept."""
    s0 = summaries[0]
    lines = [f"# lvs6d eval: protocol {s0.protocol}, split {s0.split}", ""]
    lines += _markdown_table(*table_rows(summaries, per_category))
    lines += ["", "## Ground truth scored", "",
              "Objects of each group, how many the protocol scores, and why the rest are not "
              "(an object counts under the first reason that applies). Categories in no subset "
              "are in no subset row.", ""]
    lines += _markdown_table(*gt_rows(s0, per_category))
    return "\n".join(lines) + "\n"
