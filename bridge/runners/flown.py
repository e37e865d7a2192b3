"""A flown run and its run folder: the grid-only files plus the flight outputs.

Besides what a grid-only run writes (``scenario.resolved.json``, ``metrics.csv`` and
``paths.csv`` flushed per step, ``final_map.npy``, ``summary.json``, ``certainty.png``,
``paths.png``; see :mod:`bridge.outputs.run_folder`), where ``paths.csv`` holds the *flown*
cells and
headings, a flown run writes ``planned_tracks.parquet`` and ``flown_tracks.parquet``
(:data:`bridge.outputs.flight_records.TRACK_COLUMNS`), ``run.rrd`` (rerun recording),
``tracks3d.png`` and a ``flight`` section in ``summary.json``. A run stopped by Ctrl-C or an
error writes all of these for the steps it finished (``flight.partial``, ``flight.steps_flown``).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bridge.build import area_report, build_search
from bridge.config.scenario import Scenario
from bridge.loop.closed_loop import StepEvent, fly_search, grid_only_certainty
from bridge.loop.flight_log import FlightLog
from bridge.loop.preflight import FlightProfile, preflight
from bridge.outputs.flight_records import FLIGHT_FILES, FlightRecord, flight_summary, write_tracks
from bridge.outputs.mission import airspace_violations
from bridge.outputs.run_folder import RunFolder
from bridge.outputs.targets import write_targets
from bridge.outputs.training import write_training
from bridge.runners.export import mission_of_record
from planner.uncertainty import probability_of_success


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
    profile: FlightProfile | None = None,
) -> FlightRunResult:
    """Fly ``scenario`` and write its run folder ``out``; returns the result.

    ``compare_grid`` also runs the same scenario, strategy and seed on the grid alone (cheap)
    for the summary's steps-to-98 % comparison. A flight interrupted (``KeyboardInterrupt``)
    or failing part way still writes every output for the steps it finished, its ``flight``
    section marked ``"partial": true`` with ``steps_flown`` (no grid-only comparison), and
    the summary's status ``"interrupted"`` or ``"failed"``; then the exception carries on.
    ``profile``: the scenario's pre-flight profile; without one :func:`preflight` runs first,
    so a refused scenario writes no folder.
    """
    if profile is None:
        profile = preflight(scenario)
    out = Path(out)
    area, C = scenario.grid, float(scenario.sensor.C)
    parts = build_search(scenario)
    tracker = parts.targets
    bar = _progress_bar(parts.steps) if progress else None
    log = FlightLog()
    try:
        poc = scenario.poc
        with RunFolder(out, scenario.resolved(), with_pos=poc is not None) as folder:
            ids = np.arange(scenario.team.n_vehicles, dtype=np.int64)
            report = area_report(scenario)
            if report is not None:
                folder.extra["area"] = report
            if parts.protocol is not None:
                folder.extra["protocol"] = write_training(
                    folder.path, parts.train(), parts.protocol, parts.copies)

            def on_step(ev: StepEvent) -> None:
                folder.record_step(
                    ev.step, total_uncertainty=float(ev.z.sum()), certainty=ev.certainty,
                    fully_searched_cells=int(np.count_nonzero(ev.z <= C)),
                    n_cells=area.n_cells, vehicle_ids=ids, x=ev.x, y=ev.y, heading=ev.o,
                    alive=ev.alive,
                    pos=None if poc is None else probability_of_success(ev.z, poc),
                )
                folder.set_final_map(ev.z)
                if tracker is not None:  # targets are sensed from the flown scans
                    tracker.observe(ev.counts, ev.step, parts.sense_rng)
                if bar is not None and ev.step > 0:
                    bar.update(1)
                    bar.set_postfix(certainty=f"{ev.certainty:.3f}", live=int(ev.alive.sum()))

            try:
                record = fly_search(scenario, workers=workers, progress=on_step, log=log,
                                    profile=profile, parts=parts)
            except BaseException:
                if bar is not None:
                    bar.close()
                    bar = None
                if log.started:  # write what finished, then let the exception carry on
                    _write_flight_outputs(folder, log.record(), None, scenario,
                                          plots=plots, recording=recording, partial=True)
                if tracker is not None:
                    folder.extra["targets"] = write_targets(folder.path, tracker)
                raise
            if bar is not None:
                bar.close()
                bar = None
            if tracker is not None:
                folder.extra["targets"] = write_targets(folder.path, tracker)
            grid = grid_only_certainty(scenario) if compare_grid else None
            _write_flight_outputs(folder, record, grid, scenario, plots=plots,
                                  recording=recording, partial=False)
    except BaseException:
        if bar is not None:
            bar.close()
        if plots and log.started:
            _plot_run_quietly(out)
        raise
    if plots:
        from bridge.views.plots import plot_run

        plot_run(out)
    summary = folder.summary("complete")
    return FlightRunResult(out, summary, record)


def _plot_label(scenario: Scenario) -> str:
    """Name the scenario in plot titles, with its steady wind when it has one."""
    wind = scenario.flight.wind if scenario.flight is not None else None
    if wind is None or float(wind.speed_mps) == 0.0:
        return scenario.name
    turb = "" if wind.turbulence == "none" else f", {wind.turbulence} turbulence"
    speed, origin = float(wind.speed_mps), float(wind.from_deg)
    return f"{scenario.name} (wind {speed:g} m/s from {origin:g} deg{turb})"


def _write_flight_outputs(
    folder: RunFolder, record: FlightRecord, grid: NDArray[np.float64] | None,
    scenario: Scenario, *, plots: bool, recording: bool, partial: bool,
) -> None:
    """Write tracks, mission/, the recording and the 3D PNG of ``record``; set ``flight``.

    A place with keep-outs adds ``flight.airspace``: flown samples inside a keep-out, and each
    entry with its aircraft and times.

    ``partial``: the flight stopped early (the section says so, with ``steps_flown``); a file
    that cannot be written then is named in ``outputs_failed`` rather than hiding the error
    that stopped the flight.
    """
    out = folder.path
    name = _plot_label(scenario)
    section: dict[str, Any] = {}
    failed: dict[str, str] = {}

    def attempt(what: str, write: Callable[[], object]) -> None:
        if not partial:
            write()
            return
        try:
            write()
        except Exception as err:  # keep the original error; say which output is missing
            failed[what] = f"{type(err).__name__}: {err}"

    def tracks() -> None:
        write_tracks(record, out)

    def rrd() -> None:
        from bridge.views.recording import write_recording

        write_recording(record, out / FLIGHT_FILES["recording"], application_id="uavsearch")

    def png() -> None:
        from bridge.views.plots3d import plot_tracks_3d

        what = "flown tracks" if not partial else f"flown tracks ({record.steps} steps, partial)"
        plot_tracks_3d(record, out / FLIGHT_FILES["tracks_png"],
                       title=f"{name}: {what} over the final map")

    def summary() -> None:
        section.update(flight_summary(record, grid))
        place = scenario.area.placed
        if place is not None and place.keep_outs_ll:
            section["airspace"] = airspace_violations(record.flown, place.keep_outs_ll)

    def mission() -> None:
        mission_of_record(record, scenario, out)

    attempt("tracks", tracks)
    attempt("mission", mission)
    if recording:
        attempt("recording", rrd)
    if plots:
        attempt("tracks_png", png)
    attempt("summary", summary)
    if partial:
        section["partial"] = True
        section["steps_flown"] = record.steps
        if failed:
            section["outputs_failed"] = failed
    folder.extra["flight"] = section


def _plot_run_quietly(out: Path) -> None:
    """Draw the run folder's certainty and paths plots after a stopped run, never raising.

    The run is already ending with its own error; a plot of too few rows must not replace it.
    """
    from bridge.views.plots import plot_run

    with contextlib.suppress(Exception):
        plot_run(out)


def _progress_bar(total: int) -> Any:
    """Make a tqdm bar on stderr counting flown steps."""
    from tqdm import tqdm

    return tqdm(total=total, unit="step", desc="flying", leave=True)
