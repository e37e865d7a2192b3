"""Reading a study's ``runs.csv``: its rows, their statuses, and the lines that count them.

Shared by the experiment reports (:mod:`bridge.studies.report`,
:mod:`bridge.studies.communication_report`, :mod:`bridge.studies.flyability`), so each counts
runs by status and lists the failed ones the same way.
"""

from __future__ import annotations

import csv
from collections import Counter
from collections.abc import Iterable
from pathlib import Path

from bridge.studies.status import COMPLETE, ERROR_FILE, FAILED


def number(text: str | None) -> float | None:
    """Read a ``runs.csv`` cell as a number (empty, or ``None``: None)."""
    if text is None or text == "" or text == "None":
        return None
    return float(text)




def read_table(out_dir: Path) -> list[dict[str, str]]:
    """Read the rows of ``runs.csv``, every run the experiment recorded (failed ones too)."""
    with (out_dir / "runs.csv").open(encoding="utf-8") as f:
        return list(csv.DictReader(f))


def tabled_status(row: dict[str, str]) -> str:
    """Read a ``runs.csv`` row's status (the column is there only when a run is not complete)."""
    return row.get("status") or COMPLETE


def failed_rows(rows: Iterable[dict[str, str]]) -> list[dict[str, str]]:
    """Select the rows of failed runs: they have no figures and stay out of every statistic."""
    return [r for r in rows if tabled_status(r) == FAILED]


def status_line(statuses: Iterable[str]) -> str:
    """Count the runs by status, saying how many failed ones the figures leave out."""
    counts = Counter(statuses)
    text = "Runs by status: " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())) + "."
    if counts[FAILED]:
        text += (f" The {counts[FAILED]} failed run(s) are left out of every table and figure "
                 "(listed with their errors below; a rerun retries them).")
    return text


def failed_section(rows: Iterable[dict[str, str]]) -> list[str]:
    """Markdown list of the failed runs with their error and traceback file (none: no lines)."""
    failed = failed_rows(rows)
    if not failed:
        return []
    return ["## Failed runs (left out of the statistics)", "", *(
        f"- `{r['run_id']}`: {r.get('reason')} (traceback: runs/{r['run_id']}/{ERROR_FILE})"
        for r in failed), ""]
