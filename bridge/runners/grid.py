"""Run a grid-only scenario (no flight): the planner's ``run_search`` driving a run folder.

Everything is built by :func:`bridge.build.build_search` (its docstring says which seeded
stream draws what and what ``[learning]`` means).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bridge.build import SearchParts, area_report, build_search
from bridge.config.scenario import Scenario
from bridge.outputs.communication import CommLog
from bridge.outputs.folder_lock import Claim
from bridge.outputs.run_folder import Output, RunFolder
from bridge.outputs.targets import TARGET_FILES, write_targets
from bridge.outputs.training import write_training
from bridge.process import raise_if_stopping, stopped_by_signal
from planner.simulation import run_search
from planner.uncertainty import probability_of_success

PLOT_FILES = ("certainty.png", "paths.png")
"""The plots of every run folder (:func:`bridge.views.plots.plot_run`)."""

StepHook = Callable[[int], None]
"""Called with each finished step number after its rows are written (tests use it to stop)."""


@dataclass(frozen=True)
class GridRunResult:
    """Where a run was written and its summary (as in ``summary.json``)."""

    path: Path
    summary: dict[str, Any]


def default_run_dir(scenario: Scenario, root: str | Path = "runs") -> Path:
    """Default run folder ``runs/<scenario name>-<seed>`` (claimed with a suffix if it exists)."""
    return Path(root) / f"{scenario.name}-{scenario.seed}"


def run_grid(
    scenario: Scenario,
    out: str | Path | Claim,
    *,
    progress: bool = True,
    plots: bool = True,
    on_step: StepHook | None = None,
) -> GridRunResult:
    """Run the scenario's search on the grid and write the run folder ``out``.

    Built by :func:`bridge.build.build_search`; with ``[learning]`` the protocol's training
    phase runs first (``train.csv``) and the search is its evaluation phase. Rows are flushed
    as steps finish; a team all lost ends the run there (status ``"all-lost"``). However the run
    ends, the targets' files, the plots (``plots=False`` skips them) and ``summary.json`` are
    written for the finished steps (``"interrupted"`` on KeyboardInterrupt, which is re-raised).
    ``out``: a folder claimed by the caller, or a path claimed here (see :class:`RunFolder`).
    """
    from tqdm import tqdm

    parts = build_search(scenario)
    grid, tracker = scenario.grid, parts.targets
    poc = scenario.containment
    expected = [*(TARGET_FILES if tracker is not None else ()),
                *(PLOT_FILES if plots else ()), *(("train.csv",) if parts.protocol else ())]
    folder = RunFolder(out, scenario.resolved(), expected=expected, with_pos=poc is not None)
    comm_log = CommLog(folder.path, (grid.lx, grid.ly))

    def communication() -> None:
        comm_log.close()
        if scenario.communication is not None:
            folder.extra["communication"] = comm_log.summary()

    outputs: list[Output] = [("communication", communication)]
    if tracker is not None:
        outputs.append(("targets", lambda: folder.extra.update(
            targets=write_targets(folder.path, tracker))))
    if plots:
        outputs.append(("plots", lambda: plot_run(folder.path)))
    with (
        folder,
        tqdm(total=parts.steps, disable=not progress, unit="step", desc=scenario.name,
             leave=False) as bar,
    ):
        try:
            folder.extra["lost_vehicles"] = {}
            begin_run(folder, scenario, parts)
            records = run_search(parts.team, parts.z_prior, parts.strategy, parts.params,
                                 parts.rng, parts.steps, estimator=parts.estimator,
                                 losses=parts.losses, communication=parts.communication)
            for record in records:
                state = record.state
                if record.comms is not None:
                    comm_log.add(record.step, record.certainty, record.comms,
                                 *comm_log.scans(record.counts))
                folder.record_step(
                    record.step,
                    total_uncertainty=record.total_uncertainty,
                    certainty=record.certainty,
                    fully_searched_cells=record.fully_searched,
                    n_cells=grid.n_cells,
                    vehicle_ids=state.ids,
                    x=state.x,
                    y=state.y,
                    heading=state.o,
                    alive=state.alive,
                    pos=None if poc is None else probability_of_success(record.z, poc),
                )
                folder.set_final_map(record.z)
                for vid in record.lost:  # lost at the start of its scheduled step
                    folder.extra["lost_vehicles"][str(vid)] = scenario.loss_schedule[vid]
                if tracker is not None:
                    tracker.observe(record.counts, record.step, parts.sense_rng)
                if record.step > 0:
                    bar.update(1)
                    bar.set_postfix(certainty=f"{record.certainty:.3f}", refresh=False)
                if on_step is not None:
                    on_step(record.step)
                if folder.all_lost:  # nobody left to search: as a flown run, stop here
                    break
                raise_if_stopping()
        except BaseException as err:
            bar.close()
            folder.stop(err, outputs)
            if not isinstance(err, KeyboardInterrupt) and stopped_by_signal(err):
                raise KeyboardInterrupt from err  # the stop, as a native call passed it on
            raise
        summary = folder.close(folder.end_status, outputs=outputs)
    return GridRunResult(folder.path, summary)


def begin_run(folder: RunFolder, scenario: Scenario, parts: SearchParts) -> None:
    """Start a run's summary: what a place leaves out, and the training phase (``train.csv``)."""
    report = area_report(scenario)
    if report is not None:
        folder.extra["area"] = report
    if parts.protocol is not None:
        folder.extra["protocol"] = write_training(
            folder.path, parts.train(), parts.protocol, parts.copies)


def plot_run(path: Path) -> None:
    """Draw the run folder's plots (matplotlib imported only when a run draws them)."""
    from bridge.views.plots import plot_run as draw

    draw(path)
