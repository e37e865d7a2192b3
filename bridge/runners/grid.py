"""Run a grid-only scenario (no flight): the planner's ``run_search`` driving a run folder.

Everything is built by :func:`bridge.build.build_search` (its docstring says which seeded
stream draws what and what ``[learning]`` means).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bridge.build import build_search
from bridge.config.scenario import Scenario
from bridge.outputs.communication import CommLog
from bridge.outputs.run_folder import RunFolder
from bridge.outputs.targets import write_targets
from bridge.outputs.training import write_training
from planner.simulation import run_search

StepHook = Callable[[int], None]
"""Called with each finished step number after its rows are written (tests use it to stop)."""


@dataclass(frozen=True)
class GridRunResult:
    """Where a run was written and its summary (as in ``summary.json``)."""

    path: Path
    summary: dict[str, Any]


def default_run_dir(scenario: Scenario, root: str | Path = "runs") -> Path:
    """Default run folder ``runs/<scenario name>-<seed>``."""
    return Path(root) / f"{scenario.name}-{scenario.seed}"


def run_grid(
    scenario: Scenario,
    out: str | Path,
    *,
    progress: bool = True,
    plots: bool = True,
    on_step: StepHook | None = None,
) -> GridRunResult:
    """Run the scenario's search on the grid and write the run folder ``out``.

    Built by :func:`bridge.build.build_search`; with ``[learning]`` the protocol's training
    phase runs first (``train.csv``) and the search is its evaluation phase. Rows are flushed
    as steps finish; ``summary.json`` is written however the run ends (``"interrupted"`` on
    KeyboardInterrupt, which is re-raised). Plots are drawn from the folder's files at the end
    of a complete run (``plots=False`` skips them).
    """
    from tqdm import tqdm

    parts = build_search(scenario)
    grid, tracker = scenario.grid, parts.targets
    folder = RunFolder(out, scenario.resolved())
    with (
        folder,
        tqdm(total=parts.steps, disable=not progress, unit="step", desc=scenario.name,
             leave=False) as bar,
    ):
        folder.extra["lost_vehicles"] = {}
        if parts.protocol is not None:
            folder.extra["protocol"] = write_training(
                folder.path, parts.train(), parts.protocol, parts.copies)
        records = run_search(parts.team, parts.z_prior, parts.strategy, parts.params, parts.rng,
                             parts.steps, estimator=parts.estimator, losses=parts.losses,
                             communication=parts.communication)
        comm_log = CommLog(folder.path, (grid.lx, grid.ly))
        try:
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
        finally:
            comm_log.close()
            if scenario.communication is not None:
                folder.extra["communication"] = comm_log.summary()
            if tracker is not None:
                folder.extra["targets"] = write_targets(folder.path, tracker)
    summary = folder.summary("complete")
    if plots:
        from bridge.views.plots import plot_run

        plot_run(folder.path)
    return GridRunResult(folder.path, summary)
