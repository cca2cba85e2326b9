"""Markdown tables of benchmark rows."""

from __future__ import annotations

from collections.abc import Sequence

PART = "part"  # a row key that splits one benchmark's rows into tables of their own


def _cell(value: object) -> str:
    if isinstance(value, float):
        if value != value:  # NaN
            return "n/a"
        return f"{value:.4g}" if abs(value) < 1e4 else f"{value:.0f}"
    return str(value)


def markdown_table(rows: Sequence[dict[str, object]]) -> str:
    """Rows as a GitHub-flavoured markdown table; columns are the union of keys, in order."""
    if not rows:
        return "(no rows)"
    keys = list(dict.fromkeys(key for row in rows for key in row))
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(_cell(row.get(k, "")) for k in keys) + " |" for row in rows]
    return "\n".join(lines)


def markdown_tables(rows: Sequence[dict[str, object]]) -> str:
    """One benchmark's rows as markdown: one table, or, when its rows carry a ``part`` key
    (e.g. the stripe benchmark's profiles, sweep and speed rows), one table per part in the
    order the parts first appear, each under its name in bold and without the ``part``
    column, so that each table has only its own columns."""
    parts = list(dict.fromkeys(row.get(PART) for row in rows))
    if parts in ([], [None]):
        return markdown_table(rows)
    blocks = []
    for part in parts:
        mine = [{k: v for k, v in row.items() if k != PART}
                for row in rows if row.get(PART) == part]
        table = markdown_table(mine)
        blocks.append(table if part is None else f"**{part}**\n\n{table}")
    return "\n\n".join(blocks)
