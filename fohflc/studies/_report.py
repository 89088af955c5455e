"""What the studies' reports share: how a number is printed and how a Markdown table is laid out.

One owner, so that every study prints ``inf`` and a missing value the same way and its tables
have the same shape; a study keeps only its own headers and cell contents.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

__all__ = ["markdown_table", "number", "with_interval"]


def number(x: float | None, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits (``g`` format); ``"-"`` for None, ``"inf"``,
    ``"-inf"`` or ``"nan"`` for a non-finite value.

    Parameters
    ----------
    x : float or None
        The value.
    digits : int
        Significant digits.

    Returns
    -------
    str
    """
    if x is None:
        return "-"
    x = float(x)
    if not math.isfinite(x):
        return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")
    return f"{x:.{digits}g}"


def with_interval(t) -> str:
    """An estimate with its interval, ``(point, low, high)``, as ``"p [lo, hi]"`` (3 digits).

    Parameters
    ----------
    t : sequence of 3 floats
        The point estimate and the interval's bounds.

    Returns
    -------
    str
    """
    return f"{t[0]:.3g} [{t[1]:.3g}, {t[2]:.3g}]"


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[str]],
                   right_from: int | None = None) -> str:
    """A Markdown table: ``header``, its rule, then one line per row.

    Parameters
    ----------
    header : sequence of str
        The column titles.
    rows : iterable of sequences of str
        The cells of each row, as many as ``header``.
    right_from : int, optional
        Right-align the columns from this index on (numbers); default: all left-aligned.

    Returns
    -------
    str
        The table's lines joined by newlines (no trailing newline).

    Raises
    ------
    ValueError
        A row has another number of cells than ``header``.
    """
    n = len(header)
    rule = ["---:" if right_from is not None and i >= right_from else "---" for i in range(n)]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(rule) + "|"]
    for row in rows:
        if len(row) != n:
            raise ValueError(f"a table row must have {n} cells (the header's), got {len(row)}")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)
