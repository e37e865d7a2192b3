"""A flown run and its run folder: the grid-only files plus the flight outputs.

Besides what a grid-only run writes (``scenario.resolved.json``, ``metrics.csv`` and
``paths.csv`` flushed per step, ``final_map.npy``, ``summary.json``, ``certainty.png``,
``paths.png``; see :mod:`bridge.run_folder`), where ``paths.csv`` holds the *flown* cells and
headings, a flown run writes ``planned_tracks.parquet`` and ``flown_tracks.parquet``
(:data:`bridge.flight_outputs.TRACK_COLUMNS`), ``run.rrd`` (rerun recording),
``tracks3d.png`` and a ``flight`` section in ``summary.json``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bridge.closed_loop import StepEvent, fly_search, grid_only_certainty
from bridge.flight_outputs import FLIGHT_FILES, FlightRecord, flight_summary, write_tracks
from bridge.run_folder import RunFolder
from bridge.scenario import Scenario


@dataclass(frozen=True)
class FlightRunResult:
    """A finished flown run: its folder, summary (as written) and record."""

    out: Path
    summary: dict[str, Any]
    record: FlightRecord


def run_flight(
    scenario: Scenario,
    out: str | Path,
    *,
    progress: bool = True,
    plots: bool = True,
    recording: bool = True,
    compare_grid: bool = True,
    workers: int | None = None,
) -> FlightRunResult:
    """Fly ``scenario`` and write its run folder ``out``; returns the result.

    ``compare_grid`` also runs the same scenario, strategy and seed on the grid alone (cheap)
    for the summary's steps-to-98 % comparison.
    """
    out = Path(out)
    area, C = scenario.grid, float(scenario.sensor.C)
    bar = _progress_bar(scenario.steps) if progress else None
    with RunFolder(out, scenario.resolved()) as folder:
        ids = np.arange(scenario.team.n_vehicles, dtype=np.int64)

        def on_step(ev: StepEvent) -> None:
            folder.record_step(
                ev.step, total_uncertainty=float(ev.z.sum()), certainty=ev.certainty,
                fully_searched_cells=int(np.count_nonzero(ev.z <= C)), n_cells=area.n_cells,
                vehicle_ids=ids, x=ev.x, y=ev.y, heading=ev.o, alive=ev.alive,
            )
            folder.set_final_map(ev.z)
            if bar is not None and ev.step > 0:
                bar.update(1)
                bar.set_postfix(certainty=f"{ev.certainty:.3f}", live=int(ev.alive.sum()))

        try:
            record = fly_search(scenario, workers=workers, progress=on_step)
        finally:
            if bar is not None:
                bar.close()
        grid = grid_only_certainty(scenario) if compare_grid else None
        write_tracks(record, out)
        if recording:
            from bridge.recording import write_recording

            write_recording(record, out / FLIGHT_FILES["recording"], application_id="uavsearch")
        if plots:
            from bridge.plots3d import plot_tracks_3d

            plot_tracks_3d(record, out / FLIGHT_FILES["tracks_png"],
                           title=f"{scenario.name}: flown tracks over the final map")
        folder.extra["flight"] = flight_summary(record, grid)
    if plots:
        from bridge.plots import plot_run

        plot_run(out)
    summary = folder.summary("complete")
    return FlightRunResult(out, summary, record)


def _progress_bar(total: int) -> Any:
    """Make a tqdm bar on stderr counting flown steps."""
    from tqdm import tqdm

    return tqdm(total=total, unit="step", desc="flying", leave=True)
