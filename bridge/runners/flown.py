"""A flown run and its run folder: the grid-only files plus the flight outputs.

Besides what a grid-only run writes (``scenario.resolved.json``, ``metrics.csv`` and
``paths.csv`` flushed per step, ``final_map.npy``, ``summary.json``, ``communication.csv``,
``certainty.png``, ``paths.png``; see :mod:`bridge.outputs.run_folder`), where ``paths.csv``
holds the *flown* cells and headings, a flown run writes ``planned_tracks.parquet`` and
``flown_tracks.parquet`` (:data:`bridge.loop.flight_record.TRACK_COLUMNS`),
``scheduled.csv`` (the scheduled cell of every vehicle and step beside the flown one,
:data:`~bridge.outputs.flight_files.SCHEDULED_COLUMNS`), ``run.rrd`` (rerun recording),
``tracks3d.png`` and a ``flight`` section in ``summary.json`` (with ``flight.separation``,
:mod:`bridge.loop.separation`). A run stopped by Ctrl-C, SIGTERM or an error writes all of
these for the steps it finished (``flight.partial``, ``flight.steps_flown``). The recording's
id is the run's own (:func:`run_recording_id`).
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bridge.build import SearchParts, build_search
from bridge.config.scenario import Scenario
from bridge.loop.closed_loop import fly_search, grid_only_certainty
from bridge.loop.flight_log import FlightLog
from bridge.loop.flight_record import FlightRecord
from bridge.loop.preflight import FlightProfile, preflight
from bridge.outputs.flight_files import (
    FLIGHT_FILES,
    flight_summary,
    write_scheduled,
    write_tracks,
)
from bridge.outputs.folder_lock import Claim
from bridge.outputs.mission import airspace_violations
from bridge.outputs.run_folder import Output, RunFolder
from bridge.outputs.run_writer import RunWriter
from bridge.outputs.targets import TARGET_FILES
from bridge.runners.export import mission_of_record
from bridge.runners.grid import PLOT_FILES, begin_run, plot_run
from flight.fleet import Executor


@dataclass(frozen=True)
class FlightRunResult:
    """A finished flown run: its folder, summary (as written) and record."""

    out: Path
    summary: dict[str, Any]
    record: FlightRecord


def run_flight(
    scenario: Scenario,
    out: str | Path | Claim,
    *,
    progress: bool = True,
    plots: bool = True,
    recording: bool = True,
    compare_grid: bool = True,
    workers: int | None = None,
    executor: Executor = "local",
    address: str | None = None,
    profile: FlightProfile | None = None,
) -> FlightRunResult:
    """Fly ``scenario`` and write its run folder ``out``; returns the result.

    ``compare_grid`` also runs the same scenario, strategy and seed on the grid alone (cheap)
    for the summary's steps-to-98 % comparison. A flight interrupted (``KeyboardInterrupt``)
    or failing part way still writes every output for the steps it finished, its ``flight``
    section marked ``"partial": true`` with ``steps_flown`` (no grid-only comparison), and
    the summary's status ``"interrupted"`` or ``"failed"``; then the exception carries on.
    A team all lost ends the flight there, status ``"all-lost"``.
    ``profile``: the scenario's pre-flight profile; without one :func:`preflight` runs first,
    so a refused scenario writes no folder. ``out``: a folder claimed by the caller, or a path
    claimed here (see :class:`~bridge.outputs.run_folder.RunFolder`). ``workers`` (default:
    the scenario's ``flight.workers``) and ``executor``: the fleet's processes, besides this
    one local processes or Ray actors (see :func:`fleet_session`; ``address``: the Ray cluster
    to join); the flight is the same on any.
    """
    if profile is None:
        profile = preflight(scenario)
    with fleet_session(scenario, executor, workers, address):  # before the folder is made
        parts = build_search(scenario)
        expected = _expected_files(parts, plots=plots, recording=recording)
        folder = RunFolder(out, scenario.resolved(), expected=expected,
                           with_pos=parts.containment is not None)
        label = _plot_label(scenario)
        recording_id = run_recording_id(scenario, folder.started)
        log = FlightLog()
        with folder:
            writer = RunWriter(folder, scenario.grid,
                               communication=scenario.communication is not None,
                               sense_rng=parts.sense_rng, tracker=parts.targets,
                               bar=_progress_bar(parts.steps) if progress else None)
            done: dict[str, Any] = {}

            def flight() -> None:
                begin_run(folder, scenario, parts)
                done["record"] = fly_search(scenario, workers=workers, executor=executor,
                                            progress=writer.on_step, log=log, profile=profile,
                                            parts=parts)
                done["grid"] = grid_only_certainty(scenario) if compare_grid else None

            def outputs(partial: bool) -> list[Output]:
                """List the end-of-run outputs (no flight ones if the flight never started)."""
                record = (log.record() if log.started else None) if partial else done["record"]
                if record is None:
                    return writer.outputs()
                grid = None if partial else done["grid"]
                extra = _flight_outputs(folder, record, grid, scenario, label, plots=plots,
                                        recording=recording, recording_id=recording_id,
                                        partial=partial)
                return writer.outputs(extra, plot=plot_run if plots else None)

            summary = writer.run(flight, outputs)
        return FlightRunResult(folder.path, summary, done["record"])


def _expected_files(parts: SearchParts, *, plots: bool, recording: bool) -> list[str]:
    """List the files a flown run of ``parts`` leaves besides the grid-only run's own."""
    return [FLIGHT_FILES["planned"], FLIGHT_FILES["flown"], FLIGHT_FILES["scheduled"],
            *((FLIGHT_FILES["recording"],) if recording else ()),
            *((FLIGHT_FILES["tracks_png"], *PLOT_FILES) if plots else ()),
            *(TARGET_FILES if parts.targets is not None else ()),
            *(("train.csv",) if parts.protocol is not None else ())]


def run_recording_id(scenario: Scenario, started: datetime) -> str:
    """Name a run's rerun recording: scenario name, seed and start time (UTC, microseconds).

    Rerun merges recordings that share an id; this one is the run's own.
    """
    return f"{scenario.name}-seed{scenario.seed}-{started.strftime('%Y%m%dT%H%M%S.%fZ')}"


def fleet_session(
    scenario: Scenario, executor: Executor, workers: int | None, address: str | None
) -> contextlib.AbstractContextManager[object]:
    """Return the Ray session a fleet on ``executor`` flies in (local: its workers' CPUs).

    Nothing for local processes; for Ray, :func:`~bridge.runners.executors.ray_session` (the
    session running, or one started here for the flight and shut down after it).
    """
    if executor != "ray":
        return contextlib.nullcontext()
    from bridge.runners.executors import ray_session

    spec = scenario.flight
    cpus = workers if workers is not None else (1 if spec is None else int(spec.workers))
    return ray_session(cpus, address)


def _plot_label(scenario: Scenario) -> str:
    """Name the scenario in plot titles, with its steady wind when it has one."""
    wind = scenario.flight.wind if scenario.flight is not None else None
    if wind is None or float(wind.speed_mps) == 0.0:
        return scenario.name
    turb = "" if wind.turbulence == "none" else f", {wind.turbulence} turbulence"
    speed, origin = float(wind.speed_mps), float(wind.from_deg)
    return f"{scenario.name} (wind {speed:g} m/s from {origin:g} deg{turb})"


def _flight_outputs(
    folder: RunFolder, record: FlightRecord, grid: NDArray[np.float64] | None,
    scenario: Scenario, name: str, *, plots: bool, recording: bool, recording_id: str,
    partial: bool,
) -> list[Output]:
    """List the flight's end-of-run outputs: ``flight`` section, tracks, mission/, recording, PNG.

    A place with keep-outs adds ``flight.airspace``: flown samples inside a keep-out, and each
    entry with its aircraft and times. ``partial``: the flight stopped early (the section says
    so, with ``steps_flown``).
    """
    out = folder.path

    def section() -> None:
        flight = flight_summary(record, grid)
        if partial:
            flight.update(partial=True, steps_flown=record.steps)
        place = scenario.area.placed
        if place is not None and place.keep_outs_ll:
            flight["airspace"] = airspace_violations(record.flown, place.keep_outs_ll)
        folder.extra["flight"] = flight

    def rrd() -> None:
        from bridge.views.recording import write_recording

        place = scenario.area.placed
        write_recording(record, out / FLIGHT_FILES["recording"], recording_id=recording_id,
                        area_ll=None if place is None else place.area_ll,
                        keep_outs_ll=() if place is None else place.keep_outs_ll)

    def png() -> None:
        from bridge.views.plots3d import plot_tracks_3d

        what = "flown tracks" if not partial else f"flown tracks ({record.steps} steps, partial)"
        plot_tracks_3d(record, out / FLIGHT_FILES["tracks_png"],
                       title=f"{name}: {what} over the final map")

    done: list[Output] = [("flight", section), ("tracks", lambda: write_tracks(record, out)),
                          ("scheduled", lambda: write_scheduled(record, out)),
                          ("mission", lambda: mission_of_record(record, scenario, out))]
    if recording:
        done.append(("recording", rrd))
    if plots:
        done.append(("tracks_png", png))
    return done


def _progress_bar(total: int) -> Any:
    """Make a tqdm bar on stderr counting flown steps."""
    from tqdm import tqdm

    return tqdm(total=total, unit="step", desc="flying", leave=True)
