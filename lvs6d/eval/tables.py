"""Tables of one or several :class:`~lvs6d.eval.summary.EvalSummary`: Markdown and rich."""

from __future__ import annotations

import math

from lvs6d.eval.summary import SUBSETS, EvalSummary


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.3f}" if isinstance(v, float) else str(v)


def table_rows(summaries: list[EvalSummary], per_category: bool) -> tuple[list[str], list[list[str]]]:
    """(header, rows): one row per method and group (subsets, overall, then categories)."""
    metrics = list(summaries[0].metrics)
    header = ["group", "method", *metrics]
    groups = [(s.capitalize(), lambda e, s=s: e.subsets[s]) for s in SUBSETS]
    groups.append(("Overall", lambda e: e.overall))
    if per_category:
        cats = sorted({c for e in summaries for c in e.per_category})
        groups += [(c, lambda e, c=c: e.per_category.get(c)) for c in cats]
    rows = []
    for name, get in groups:
        for e in summaries:
            d = get(e)
            if d is None or d.get("n_categories", 1) == 0:
                continue
            rows.append([name, e.method, *[_fmt(d.get(m)) for m in metrics]])
    return header, rows


def to_markdown(summaries: list[EvalSummary], per_category: bool = True) -> str:
    """A Markdown report: protocol and split, then the table."""
    header, rows = table_rows(summaries, per_category)
    lines = [f"# lvs6d eval: protocol {summaries[0].protocol}, split {summaries[0].split}", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def print_rich(summaries: list[EvalSummary], per_category: bool = False) -> None:
    """Print the table on the terminal with rich."""
    from rich.console import Console
    from rich.table import Table

    header, rows = table_rows(summaries, per_category)
    t = Table(title=f"protocol {summaries[0].protocol}, split {summaries[0].split}")
    for h in header:
        t.add_column(h, justify="left" if h in ("group", "method") else "right")
    for r in rows:
        t.add_row(*r)
    # Wide enough for the 13 metric columns even when stdout is not a terminal (80 columns).
    console = Console()
    Console(width=max(console.width, 160)).print(t)
