"""A run's output folder, written as the run goes so an interrupted run stays readable.

Files (all in one folder):

- ``scenario.resolved.json``: the scenario as resolved (defaults filled in, start states);
  ``uavsearch run`` accepts it back as a scenario file.
- ``metrics.csv``: one row per finished step ``t`` (``t = 0`` is the start, after the start
  cells are scanned): ``step, total_uncertainty, certainty, fully_searched_cells,
  live_vehicles``; flushed after every row.
- ``paths.csv``: one row per vehicle per step: ``step, vehicle_id, x, y, heading, alive``
  (cells in the flyable frame, heading 0..7 clockwise from north); flushed with the metrics.
- ``final_map.npy``: the uncertainty map after the last finished step, (lx, ly) float64.
- ``summary.json``: ``status`` (``"complete"``, ``"interrupted"`` or ``"failed"``),
  ``steps_run``, ``steps_to_certainty`` (keys ``"50"``, ``"75"``, ``"90"``, ``"98"``: first
  step whose certainty reaches that percentage, or null), ``final_certainty``, and more;
  written when the run ends, however it ends.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from types import TracebackType
from typing import Any, Self, TextIO

import numpy as np
from numpy.typing import NDArray

from planner.certainty import CERTAINTY_LEVELS, reaches

METRICS_COLUMNS = (
    "step",
    "total_uncertainty",
    "certainty",
    "fully_searched_cells",
    "live_vehicles",
)
PATHS_COLUMNS = ("step", "vehicle_id", "x", "y", "heading", "alive")
RESOLVED_NAME = "scenario.resolved.json"
SUMMARY_NAME = "summary.json"


class RunFolder:
    """Writer of one run folder; use as a context manager so the summary is always written.

    Leaving the ``with`` block normally marks the run ``"complete"``; a ``KeyboardInterrupt``
    marks it ``"interrupted"`` and any other exception ``"failed"`` (with the error), after
    which the exception carries on. Rows already written stay on disk either way.
    """

    def __init__(
        self, path: str | Path, resolved_scenario: dict[str, Any], *, with_pos: bool = False
    ) -> None:
        self.path = Path(path)
        self.with_pos = with_pos
        self.path.mkdir(parents=True, exist_ok=True)
        (self.path / RESOLVED_NAME).write_text(
            json.dumps(resolved_scenario, indent=2) + "\n", encoding="utf-8"
        )
        self._metrics_file: TextIO = (self.path / "metrics.csv").open(
            "w", newline="", encoding="utf-8"
        )
        self._paths_file: TextIO = (self.path / "paths.csv").open("w", newline="", encoding="utf-8")
        self._metrics = csv.writer(self._metrics_file)
        self._paths = csv.writer(self._paths_file)
        self._metrics.writerow(METRICS_COLUMNS + (("pos",) if with_pos else ()))
        self._paths.writerow(PATHS_COLUMNS)
        self._flush()
        self.steps_to_certainty: dict[str, int | None] = {str(p): None for p in CERTAINTY_LEVELS}
        self.steps_to_pos: dict[str, int | None] = {str(p): None for p in CERTAINTY_LEVELS}
        self.last: dict[str, float | int] | None = None
        self.fully_searched_step: int | None = None
        self.extra: dict[str, Any] = {}
        self._final_map: NDArray[np.float64] | None = None
        self._closed = False

    def record_step(
        self,
        step: int,
        *,
        total_uncertainty: float,
        certainty: float,
        fully_searched_cells: int,
        n_cells: int,
        vehicle_ids: NDArray[np.int64],
        x: NDArray[np.int64],
        y: NDArray[np.int64],
        heading: NDArray[np.int64],
        alive: NDArray[np.bool_],
        pos: float | None = None,
    ) -> None:
        """Append step ``step``'s metrics row and one path row per vehicle, then flush both.

        Positions are the cells at step ``step`` in the flyable frame, each (n,) int64;
        ``pos`` the probability of success (needed when the folder was made ``with_pos``).
        """
        live = int(np.count_nonzero(alive))
        row: tuple[Any, ...] = (
            step,
            repr(float(total_uncertainty)),
            repr(float(certainty)),
            int(fully_searched_cells),
            live,
        )
        if self.with_pos:
            if pos is None:
                raise ValueError("this run folder records POS: pass pos")
            row += (repr(float(pos)),)
            for level, first in self.steps_to_pos.items():
                if first is None and pos >= int(level) / 100.0:
                    self.steps_to_pos[level] = step
        self._metrics.writerow(row)
        for i, xi, yi, oi, ai in zip(
            np.asarray(vehicle_ids).tolist(),
            np.asarray(x).tolist(),
            np.asarray(y).tolist(),
            np.asarray(heading).tolist(),
            np.asarray(alive).tolist(),
            strict=True,
        ):
            self._paths.writerow((step, i, xi, yi, oi, int(ai)))
        self._flush()
        for level, first in self.steps_to_certainty.items():
            if first is None and reaches(certainty, int(level)):
                self.steps_to_certainty[level] = step
        if self.fully_searched_step is None and fully_searched_cells >= n_cells:
            self.fully_searched_step = step
        self.last = {
            "step": step,
            "total_uncertainty": float(total_uncertainty),
            "certainty": float(certainty),
            "fully_searched_cells": int(fully_searched_cells),
            "live_vehicles": live,
        }

    def set_final_map(self, z: NDArray[np.float64]) -> None:
        """Keep the latest uncertainty map, (lx, ly); written as ``final_map.npy`` on close."""
        self._final_map = z

    def summary(self, status: str, error: str | None = None) -> dict[str, Any]:
        """Return the summary as it stands: status, steps to each certainty level, final values."""
        last = self.last or {}
        out: dict[str, Any] = {
            "status": status,
            "steps_run": last.get("step"),
            "steps_to_certainty": dict(self.steps_to_certainty),
            "final_certainty": last.get("certainty"),
            "final_total_uncertainty": last.get("total_uncertainty"),
            "final_fully_searched_cells": last.get("fully_searched_cells"),
            "final_live_vehicles": last.get("live_vehicles"),
            "fully_searched_step": self.fully_searched_step,
        }
        if self.with_pos:
            out["steps_to_pos"] = dict(self.steps_to_pos)
        out.update(self.extra)
        if error is not None:
            out["error"] = error
        return out

    def close(self, status: str = "complete", error: str | None = None) -> dict[str, Any]:
        """Write ``final_map.npy`` and ``summary.json``, close the tables; returns the summary."""
        summary = self.summary(status, error)
        if self._closed:
            return summary
        self._closed = True
        self._metrics_file.close()
        self._paths_file.close()
        if self._final_map is not None:
            np.save(self.path / "final_map.npy", self._final_map)
        (self.path / SUMMARY_NAME).write_text(
            json.dumps(_json_safe(summary), indent=2) + "\n", encoding="utf-8"
        )
        return summary

    def _flush(self) -> None:
        self._metrics_file.flush()
        self._paths_file.flush()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if kind is None:
            self.close("complete")
        elif issubclass(kind, KeyboardInterrupt):
            self.close("interrupted")
        else:
            self.close("failed", f"{kind.__name__}: {error}")


def _json_safe(value: Any) -> Any:
    """Replace non-finite floats (not valid JSON) by null, recursively."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def read_metrics(path: str | Path) -> dict[str, NDArray[Any]]:
    """Read a run folder's ``metrics.csv`` into columns (step and counts int64, others float64).

    ``pos`` is present only for runs with a containment map.
    """
    table = np.genfromtxt(Path(path) / "metrics.csv", delimiter=",", names=True, ndmin=1)
    floats = ("total_uncertainty", "certainty", "pos")
    names = [n for n in (*METRICS_COLUMNS, "pos") if table.dtype.names and n in table.dtype.names]
    return {name: table[name].astype(np.float64 if name in floats else np.int64) for name in names}


def read_paths(path: str | Path) -> dict[str, NDArray[np.int64]]:
    """Read a run folder's ``paths.csv`` into int64 columns (``alive`` 0/1; empty if no rows)."""
    lines = (Path(path) / "paths.csv").read_text(encoding="utf-8").splitlines()[1:]
    if not lines:  # a run that failed before its first step
        return {name: np.zeros(0, dtype=np.int64) for name in PATHS_COLUMNS}
    table = np.loadtxt(lines, delimiter=",", dtype=np.int64, ndmin=2)
    return {name: table[:, j] for j, name in enumerate(PATHS_COLUMNS)}
