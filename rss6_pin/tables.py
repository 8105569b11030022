"""The one table renderer: the same rows as Markdown (reports) or as aligned plain text (the console).

Cells are strings, already formatted with their units in the header; the HTML form of a report table is
rendered by :class:`rss6_pin.analysis.report.Report` from the same rows.
"""

from __future__ import annotations

import unicodedata
from collections.abc import Sequence


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A Markdown table; a '|' inside a cell (|Δf|) is escaped so that it does not split the cell."""

    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"

    return "\n".join([line(headers), "|" + "|".join("---" for _ in headers) + "|", *(line(r) for r in rows)])


def console_table(headers: Sequence[str], rows: Sequence[Sequence[str]], indent: str = "  ") -> str:
    """Plain text table: first column left-aligned, the others right-aligned, under a rule."""
    widths = [max(text_width(cell) for cell in column) for column in zip(headers, *rows, strict=True)]

    def line(cells: Sequence[str]) -> str:
        first, *rest = cells
        padded = [first + " " * (widths[0] - text_width(first))]
        padded += [" " * (w - text_width(c)) + c for c, w in zip(rest, widths[1:], strict=True)]
        return (indent + "  ".join(padded)).rstrip()

    rule = indent + "  ".join("-" * w for w in widths)
    return "\n".join([line(headers), rule, *(line(row) for row in rows)])


def text_width(text: str) -> int:
    """Printed width of ``text``: combining marks (the dot of θ̇) take no column."""
    return sum(not unicodedata.combining(c) for c in text)
