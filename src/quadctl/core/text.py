"""Plain-text tables for the terminal: one formatter for every command's tables."""

from __future__ import annotations

from collections.abc import Sequence


def text_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """Columns padded to their widest cell: the first left-aligned, the others right-aligned.

    Parameters
    ----------
    header
        Column titles.
    rows
        Rows of already formatted cells, as many as ``header`` each.

    Returns
    -------
    str
        The header, a rule of dashes and the rows, one line each.
    """
    widths = [max([len(h), *(len(r[i]) for r in rows)]) for i, h in enumerate(header)]

    def line(cells: Sequence[str]) -> str:
        padded = (c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(cells, widths)))
        return "  ".join(padded)

    return "\n".join([line(header), line(["-" * w for w in widths])] + [line(r) for r in rows])
