"""The status of a study's run, as its ``summary.json`` records it and the tables show it.

Statuses: ``"complete"`` (ran to its end), ``"all-lost"`` (its whole team lost by the end),
``"refused"`` (a flown point the pre-flight checks refuse) and ``"failed"`` (raised; its folder
holds the error and :data:`ERROR_FILE`, and the next invocation retries it). Written here, below
the experiment machinery and its reports, so both read statuses one way.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

COMPLETE, ALL_LOST, REFUSED, FAILED = "complete", "all-lost", "refused", "failed"
"""The statuses of a study's runs."""

ERROR_FILE = "error.txt"
"""The traceback of a failed run, in its folder."""


def run_status(summary: Mapping[str, Any]) -> str:
    """Read a run's status from its summary (a complete grid-only run's names none: complete)."""
    status = summary.get("status", COMPLETE)
    return status if isinstance(status, str) else COMPLETE
