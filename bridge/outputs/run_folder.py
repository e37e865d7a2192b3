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
- ``summary.json``: ``status``, ``steps_run``, ``steps_to_certainty`` (keys ``"50"``, ``"75"``,
  ``"90"``, ``"98"``: first step whose certainty reaches that percentage, or null),
  ``final_certainty``, and more.

The folder is claimed first (:mod:`bridge.outputs.folder_lock`: never another run's folder, one
writer at a time). ``summary.json`` says ``"running"`` (with the pid, the start time and the
steps so far, refreshed at most every :data:`RUNNING_REFRESH_S`) from the start, so a run killed
outright (SIGKILL) leaves a summary that says it is partial; when the run ends it becomes
``"complete"``, ``"all-lost"`` (every vehicle lost: the run stops there), ``"interrupted"``
(Ctrl-C, SIGTERM; ``"signal"`` names it) or ``"failed"`` (with ``"error"``). While the end-of-run
outputs are written it keeps the final status and lists them in ``"outputs_pending"``; after,
``"outputs_failed"`` names any that could not be written (with the error) and
``"outputs_missing"`` any expected file that is not there. Every end-of-run file is written
atomically (:mod:`bridge.outputs.atomic`), with SIGINT and SIGTERM held meanwhile.
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import time
from collections.abc import Callable, Iterable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any, Self, TextIO

import numpy as np
from numpy.typing import NDArray

from bridge.outputs.atomic import replacing, write_text
from bridge.outputs.folder_lock import Claim, claim_folder
from bridge.process import deferred_signals, stop_signal, stopped_by_signal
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
FINAL_MAP_NAME = "final_map.npy"
RUNNING_REFRESH_S = 1.0
"""Least time between two rewrites of a running run's summary, s."""

Output = tuple[str, Callable[[], object]]
"""An end-of-run output: its name (as listed in the summary) and the function writing it."""


class RunFolder:
    """Writer of one run folder; use as a context manager so the summary is always written.

    Leaving the ``with`` block normally marks the run ``"complete"`` (``"all-lost"`` when no
    vehicle is left); a ``KeyboardInterrupt`` marks it ``"interrupted"`` and any other exception
    ``"failed"`` (with the error), after which the exception carries on. Rows already written
    stay on disk either way. Runners with end-of-run outputs call :meth:`close` (or
    :meth:`stop`) themselves with them.

    ``path``: a folder claimed by the caller (:func:`~bridge.outputs.folder_lock.claim_folder`; the
    caller releases it), or a path claimed here (an existing folder must be empty) and released
    on close. ``expected``: the files the run should leave, checked at the end.
    """

    def __init__(
        self, path: str | Path | Claim, resolved_scenario: dict[str, Any], *,
        expected: Iterable[str] = (), with_pos: bool = False,
    ) -> None:
        self._claim = path if isinstance(path, Claim) else claim_folder(path)
        self._owns_claim = not isinstance(path, Claim)
        self.path = self._claim.path
        self.with_pos = with_pos
        self.started = datetime.now(UTC)
        self.expected = [FINAL_MAP_NAME, *expected]
        self.steps_to_certainty: dict[str, int | None] = {str(p): None for p in CERTAINTY_LEVELS}
        self.steps_to_pos: dict[str, int | None] = {str(p): None for p in CERTAINTY_LEVELS}
        self.last: dict[str, float | int] | None = None
        self.fully_searched_step: int | None = None
        self.extra: dict[str, Any] = {}
        self._final_map: NDArray[np.float64] | None = None
        self._closed = False
        self._refreshed = 0.0
        try:
            write_text(self.path / RESOLVED_NAME, json.dumps(resolved_scenario, indent=2) + "\n")
            self._write_running()
            self._metrics_file: TextIO = (self.path / "metrics.csv").open(
                "w", newline="", encoding="utf-8"
            )
            self._paths_file: TextIO = (self.path / "paths.csv").open(
                "w", newline="", encoding="utf-8")
        except BaseException:
            if self._owns_claim:
                self._claim.release()
            raise
        self._metrics = csv.writer(self._metrics_file)
        self._paths = csv.writer(self._paths_file)
        self._metrics.writerow(METRICS_COLUMNS + (("pos",) if with_pos else ()))
        self._paths.writerow(PATHS_COLUMNS)
        self._flush()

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
                if first is None and reaches(pos, int(level)):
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
        if time.monotonic() - self._refreshed >= RUNNING_REFRESH_S:
            self._write_running()

    @property
    def all_lost(self) -> bool:
        """Whether the last finished step had no live vehicle (the run cannot go on)."""
        return self.last is not None and self.last["live_vehicles"] == 0

    @property
    def end_status(self) -> str:
        """The status of a run that ran to its end: ``"all-lost"`` or ``"complete"``."""
        return "all-lost" if self.all_lost else "complete"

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
        if status == "interrupted" and (signum := stop_signal()) is not None:
            out["signal"] = signal.Signals(signum).name
        if error is not None:
            out["error"] = error
        return out

    def stop(self, err: BaseException, outputs: Sequence[Output] = ()) -> dict[str, Any]:
        """Close a run stopped by ``err``: ``"interrupted"`` (by a stop signal) or ``"failed"``."""
        if stopped_by_signal(err):
            return self.close("interrupted", outputs=outputs)
        return self.close("failed", f"{type(err).__name__}: {err}", outputs=outputs)

    def close(
        self, status: str = "complete", error: str | None = None, *,
        outputs: Sequence[Output] = (),
    ) -> dict[str, Any]:
        """Write ``final_map.npy``, then ``outputs``, then ``summary.json``; returns the summary.

        SIGINT and SIGTERM are held meanwhile. An output that fails is named in
        ``outputs_failed``; in a run that had not failed already, the status becomes
        ``"failed"`` and the first such error is raised once the summary is written.
        """
        if self._closed:
            return self.summary(status, error)
        self._closed = True
        first: Exception | None = None
        with deferred_signals():
            try:
                self._metrics_file.close()
                self._paths_file.close()
                if self._final_map is not None:
                    with replacing(self.path / FINAL_MAP_NAME) as tmp:
                        np.save(tmp, self._final_map)
                pending = self.summary(status, error)
                if outputs:
                    pending["outputs_pending"] = [name for name, _ in outputs]
                    self._write_summary(pending)
                failed: dict[str, str] = {}
                for name, write in outputs:
                    try:
                        write()
                    except Exception as err:  # name it, keep writing the others
                        failed[name] = f"{type(err).__name__}: {err}"
                        first = first or err
                if first is not None and status in ("complete", "all-lost"):
                    status, error = "failed", f"{type(first).__name__}: {first}"
                else:
                    first = None
                summary = self.summary(status, error)
                if failed:
                    summary["outputs_failed"] = failed
                missing = [n for n in self.expected if not (self.path / n).exists()]
                if missing:
                    summary["outputs_missing"] = missing
                self._write_summary(summary)
            finally:
                if self._owns_claim:
                    self._claim.release()
        if first is not None:
            raise first
        return summary

    def _write_running(self) -> None:
        """Write the summary of a run in progress: ``"running"``, its pid, start, steps so far."""
        running = self.summary("running")
        running["pid"] = os.getpid()
        running["started"] = self.started.isoformat()
        self._write_summary(running)
        self._refreshed = time.monotonic()

    def _write_summary(self, summary: dict[str, Any]) -> None:
        write_text(self.path / SUMMARY_NAME, json.dumps(_json_safe(summary), indent=2) + "\n")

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
            self.close(self.end_status)
        elif error is not None:
            self.stop(error)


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
