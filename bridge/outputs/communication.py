"""``communication.csv`` and the ``communication`` summary: what limited communication did in a run.

One row per step: ``step, true_certainty`` (from all scans), ``believed_mean, believed_min``
(the live vehicles' certainty by their own maps), ``disagreement`` (mean ``|z^i - z^j|`` over
live pairs and cells), ``sent, delivered, lost, bytes, records`` (messages of the step; bytes
and new scan records of the delivered ones), ``linked`` (vehicles linked to the ground
station), ``scans, repeat_scans`` (scans of searched cells; those of a cell scanned before,
plus all but one of several scans of a fresh cell). Under perfect communication every map
is the shared one (``planner.communication.perfect_stats``).
"""

from __future__ import annotations

import csv
from pathlib import Path
from types import TracebackType
from typing import Any, Self

import numpy as np
from numpy.typing import NDArray

from planner.communication import CommStats

COMM_COLUMNS = ("step", "true_certainty", "believed_mean", "believed_min", "disagreement", "sent",
                "delivered", "lost", "bytes", "records", "linked", "scans", "repeat_scans")
COMM_FILE = "communication.csv"


class CommLog:
    """Writer of ``communication.csv`` that also keeps the totals for the summary."""

    def __init__(self, folder: Path, shape: tuple[int, int]) -> None:
        self._file = (folder / COMM_FILE).open("w", newline="", encoding="utf-8")
        self._csv = csv.writer(self._file)
        self._csv.writerow(COMM_COLUMNS)
        self._seen = np.zeros(shape, dtype=bool)
        self.totals: dict[str, float] = dict.fromkeys(
            ("sent", "delivered", "lost", "bytes", "records", "scans", "repeat_scans"), 0)
        self._dis: list[float] = []
        self.last: dict[str, float] = {}

    def scans(self, counts: NDArray[np.int64]) -> tuple[int, int]:
        """Count scans and repeat scans in a step's (lx, ly) ``counts``; mark the cells seen."""
        hit = counts > 0
        total = int(counts.sum())
        repeats = total - int(np.count_nonzero(hit & ~self._seen))
        self._seen |= hit
        return total, repeats

    def add(self, step: int, certainty: float, comms: CommStats, scans: int,
            repeats: int) -> None:
        """Append step ``step``'s row."""
        live = comms.believed[np.isfinite(comms.believed)]
        mean = float(live.mean()) if live.size else float("nan")
        low = float(live.min()) if live.size else float("nan")
        row = {"sent": comms.sent, "delivered": comms.delivered, "lost": comms.lost,
               "bytes": comms.bytes, "records": comms.records, "scans": scans,
               "repeat_scans": repeats}
        for key, value in row.items():
            self.totals[key] += value
        self._dis.append(comms.disagreement)
        self.last = {"true_certainty": certainty, "believed_mean": mean, "believed_min": low}
        self._csv.writerow((step, f"{certainty:.6f}", f"{mean:.6f}", f"{low:.6f}",
                            f"{comms.disagreement:.6g}", comms.sent, comms.delivered, comms.lost,
                            comms.bytes, comms.records, comms.linked, scans, repeats))

    def summary(self) -> dict[str, Any]:
        """Totals over the run, mean disagreement, final believed certainty, repeat share."""
        scans = self.totals["scans"]
        return {
            **{k: int(v) for k, v in self.totals.items()},
            "mean_disagreement": float(np.mean(self._dis)) if self._dis else 0.0,
            "repeat_share": self.totals["repeat_scans"] / scans if scans else None,
            **{f"final_{k}": v for k, v in self.last.items()},
        }

    def close(self) -> None:
        """Close the file."""
        self._file.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()
