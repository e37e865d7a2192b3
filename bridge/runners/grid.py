"""Run a grid-only scenario (no flight): the planner's ``run_search`` driving a run folder.

Everything is built by :func:`bridge.build.build_search` (its docstring says which seeded
stream draws what and what ``[learning]`` means).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bridge.build import SearchParts, area_report, build_search
from bridge.config.scenario import Scenario
from bridge.outputs.folder_lock import Claim
from bridge.outputs.run_folder import RunFolder
from bridge.outputs.run_writer import RunWriter, StepHook
from bridge.outputs.targets import TARGET_FILES
from bridge.outputs.training import write_training
from planner.simulation import run_search

PLOT_FILES = ("certainty.png", "paths.png")
"""The plots of every run folder (:func:`bridge.views.plots.plot_run`)."""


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
    written for the finished steps (``"interrupted"`` on KeyboardInterrupt, which is re-raised;
    :meth:`~bridge.outputs.run_writer.RunWriter.run`). ``out``: a folder claimed by the caller,
    or a path claimed here (see :class:`RunFolder`).
    """
    from tqdm import tqdm

    parts = build_search(scenario)
    tracker = parts.targets
    expected = [*(TARGET_FILES if tracker is not None else ()),
                *(PLOT_FILES if plots else ()), *(("train.csv",) if parts.protocol else ())]
    folder = RunFolder(out, scenario.resolved(), expected=expected,
                       with_pos=parts.containment is not None)
    with (
        folder,
        tqdm(total=parts.steps, disable=not progress, unit="step", desc=scenario.name,
             leave=False) as bar,
    ):
        writer = RunWriter(folder, scenario.grid,
                           communication=scenario.communication is not None,
                           tracker=tracker, sense_rng=parts.sense_rng,
                           loss_schedule=scenario.loss_schedule, bar=bar, hook=on_step)
        outputs = writer.outputs(plot=(lambda path: plot_run(path)) if plots else None)

        def search() -> None:
            begin_run(folder, scenario, parts)
            for event in run_search(parts.team, parts.z_prior, parts.strategy, parts.params,
                                    parts.rng, parts.steps, estimator=parts.estimator,
                                    losses=parts.losses, communication=parts.communication,
                                    containment=parts.containment):
                writer.on_step(event)
                if folder.all_lost:  # nobody left to search: as a flown run, stop here
                    break

        summary = writer.run(search, lambda partial: outputs)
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
