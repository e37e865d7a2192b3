"""Run a grid-only scenario (no flight): the planner's ``run_search`` driving a run folder.

Everything is built from the validated :class:`~bridge.config.scenario.Scenario`; one generator
seeded with ``scenario.seed`` makes every planner draw (tie breaks, random moves), and a
second stream spawned from the same seed draws the target sensor readings, so adding
targets to a scenario does not change the vehicles' paths.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bridge.config.scenario import Scenario
from bridge.outputs.run_folder import RunFolder
from planner.simulation import run_search
from planner.targets import TargetTracker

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
    """Run ``scenario.steps`` steps on the grid and write the run folder ``out``.

    Rows are flushed as steps finish; ``summary.json`` is written however the run ends
    (``"interrupted"`` on KeyboardInterrupt, which is re-raised). Plots are drawn from the
    folder's files at the end of a complete run (``plots=False`` skips them).
    """
    from tqdm import tqdm

    seeds = np.random.SeedSequence(scenario.seed)
    rng = np.random.default_rng(seeds)
    sense_rng = np.random.default_rng(seeds.spawn(1)[0])
    estimator = scenario.build_estimator(rng)
    strategy = scenario.build_strategy(rng, estimator)
    tracker = scenario.build_targets()
    grid = scenario.grid
    records = run_search(
        scenario.build_team(),
        scenario.initial_map(),
        strategy,
        scenario.search_params,
        rng,
        scenario.steps,
        estimator=estimator,
        losses=scenario.planner_losses,
    )
    folder = RunFolder(out, scenario.resolved())
    with (
        folder,
        tqdm(
            total=scenario.steps, disable=not progress, unit="step", desc=scenario.name, leave=False
        ) as bar,
    ):
        folder.extra["lost_vehicles"] = {}
        try:
            for record in records:
                state = record.state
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
                    tracker.observe(record.counts, record.step, sense_rng)
                if record.step > 0:
                    bar.update(1)
                    bar.set_postfix(certainty=f"{record.certainty:.3f}", refresh=False)
                if on_step is not None:
                    on_step(record.step)
        finally:
            if tracker is not None:
                folder.extra["targets"] = _write_targets(folder.path, tracker)
    summary = folder.summary("complete")
    if plots:
        from bridge.views.plots import plot_run

        plot_run(folder.path)
    return GridRunResult(folder.path, summary)


def _write_targets(path: Path, tracker: TargetTracker) -> dict[str, Any]:
    """Write ``targets.csv`` and ``final_belief.npy``; return the targets' part of the summary."""
    first = tracker.first_confirmed
    with (path / "targets.csv").open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(("target", "x", "y", "first_confirmed_step", "final_belief"))
        belief = tracker.belief
        for i, (x, y) in enumerate(zip(tracker.tx.tolist(), tracker.ty.tolist(), strict=True)):
            step = int(first[i])
            writer.writerow((i, x, y, step if step >= 0 else "", repr(float(belief[x, y]))))
    np.save(path / "final_belief.npy", tracker.belief)
    confirmed = first >= 0
    return {
        "count": int(first.size),
        "confirmed": int(np.count_nonzero(confirmed)),
        "first_confirmed_step": [int(s) if s >= 0 else None for s in first.tolist()],
        "all_confirmed_step": int(first.max()) if confirmed.all() else None,
        "false_confirmed_cells": int(np.count_nonzero(tracker.false_confirmed)),
        "confirm_belief": float(tracker.confirm_belief),
    }
