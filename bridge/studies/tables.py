"""The studies' two table writers: CSV files and markdown tables, each written one way.

Every table a study writes (run folders' ``eval.csv``, ``runs.csv``, ``benchmark.csv``, the
reports' CSV files) goes through :func:`write_csv`, and every markdown table of a report
through :func:`markdown_table` (``tabulate``, in the compact pipe layout the reports have
always had: no padding, a ``|---|`` rule under the header).
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from tabulate import DataRow, TableFormat, tabulate

Row = Mapping[str, Any] | Sequence[Any]
"""A table row: values by column name, or values in column order."""


def write_csv(path: Path, columns: Sequence[str], rows: Iterable[Row]) -> None:
    """Write ``rows`` under a header of ``columns`` as CSV (UTF-8, CRLF line ends).

    A mapping row gives its values by column name (a column it lacks, or None, is empty); a
    sequence row gives them in column order. No rows: the header line only.
    """
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([row.get(c) for c in columns] if isinstance(row, Mapping) else row)


def _rule(widths: list[int], aligns: list[str]) -> str:
    """Draw the line under a markdown table's header: ``|---|`` per column, at any width."""
    return "|" + "---|" * len(widths)


COMPACT_PIPE = TableFormat(
    lineabove=None, linebelowheader=_rule, linebetweenrows=None, linebelow=None,
    headerrow=DataRow("| ", " | ", " |"), datarow=DataRow("| ", " | ", " |"), padding=0,
    with_header_hide=None,
)
"""``tabulate`` layout of the reports' tables: ``| a | b |`` rows, unpadded, ``|---|---|``."""


def markdown_table(columns: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """Render a markdown table (no final newline); every cell as ``str`` renders it, kept as is.

    Cells are not parsed as numbers nor aligned: the caller formats them (digits, units).
    """
    cells = [[str(c) for c in row] for row in rows]
    return tabulate(cells, headers=list(columns), tablefmt=COMPACT_PIPE, disable_numparse=True,
                    stralign=None, numalign=None)
