"""The run's budget: a scenario's estimated memory and work checked before anything is allocated.

The estimate is :func:`bridge.config.limits.run_cost`; here it is made from the validated
sections, and a run over a budget is refused naming the field that dominates its cost.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from bridge.config.area import AreaSpec
from bridge.config.errors import FieldProblem
from bridge.config.flight import FlightSpec
from bridge.config.learning import LearningSpec
from bridge.config.limits import (
    AIRSPEED_GUESS_MPS,
    MEMORY_BUDGET_BYTES,
    OPS_PER_SECOND,
    WORK_BUDGET,
    RunSize,
    footprint_cells,
    run_cost,
    show_bytes,
)


@dataclass(frozen=True)
class RunShape:
    """The sections a run's cost depends on: area, team size, steps, estimator, learner, flight."""

    area: AreaSpec
    n: int
    steps: int
    estimator: str | None
    learning: LearningSpec | None
    flight: FlightSpec | None


def check_budget(run: RunShape) -> None:
    """Refuse a run whose estimated memory or work is over its budget, naming the field."""
    cost = run_cost(run_size(run))
    if cost.memory_bytes > MEMORY_BUDGET_BYTES:
        part = max(cost.memory, key=lambda k: cost.memory[k])
        path, value = _COST_FIELDS[part](run)
        raise FieldProblem(
            path, value,
            f"a run that fits in {show_bytes(MEMORY_BUDGET_BYTES)} (estimated "
            f"{show_bytes(cost.memory_bytes)}, {part} {show_bytes(cost.memory[part])})",
        )
    if cost.operations > WORK_BUDGET:
        part = max(cost.work, key=lambda k: cost.work[k])
        path, value = ("steps", run.steps) if run.learning is None else (
            "learning.n_eval", run.learning.n_eval)
        if part == "learner":
            path, value = _COST_FIELDS["learner"](run)
        raise FieldProblem(
            path, value,
            f"a run of at most {WORK_BUDGET:.0e} operations, about "
            f"{WORK_BUDGET / OPS_PER_SECOND / 60:.0f} min (estimated {cost.operations:.1e}, "
            f"{part} {cost.work[part]:.1e}): fewer steps, cells or vehicles",
        )


def run_size(run: RunShape) -> RunSize:
    """Give the sizes :func:`~bridge.config.limits.run_cost` estimates from (both phases' steps)."""
    n, steps = run.n, run.steps
    learner: dict[str, int] = {}
    if run.learning is not None:
        steps = run.learning.n_train + run.learning.n_eval
        if run.estimator == "learned":
            lm = run.learning.lm
            learner = {
                "learner_sets": 1 if run.learning.mode == "cl" else n,
                "learner_samples": n * lm.window, "hidden": run.learning.hidden,
                "iterations": lm.iterations,
            }
    a, flight = run.area, run.flight
    return RunSize(
        flyable_cells=(a.lx + 2 * a.margin) * (a.ly + 2 * a.margin),
        searched_cells=a.lx * a.ly, vehicles=n, steps=steps, flown=flight is not None,
        footprint_cells=0 if flight is None else footprint_cells(
            flight.footprint_radius_m, float(flight.cell_size_m)),
        aircraft_seconds=0.0 if flight is None else n * steps * _step_seconds(flight),
        **learner,
    )


def _learner_field(run: RunShape) -> tuple[str, Any]:
    """Name the learner setting that dominates its cost: the window when it outnumbers weights."""
    learning = run.learning
    if learning is None:  # no learner without [learning]
        return "learning", None
    feeders = run.n if learning.mode == "cl" else 1
    if learning.lm.window * feeders >= 8 * learning.hidden + 1:
        return "learning.lm.window", learning.lm.window
    return "learning.hidden", learning.hidden


def _sensing_field(run: RunShape) -> tuple[str, Any]:
    """Name the setting that dominates a flown run's look table: the footprint, else the team."""
    f = run.flight
    if f is not None and footprint_cells(f.footprint_radius_m, float(f.cell_size_m)) > (
        run.area.lx * run.area.ly
    ):
        return "flight.footprint_radius_m", f.footprint_radius_m
    return "team.count", run.n


def _step_seconds(flight: FlightSpec) -> float:
    """Seconds of flight per step: ``dt_step_s``, else a cell at the airspeed (or a guess)."""
    if flight.dt_step_s is not None:
        return float(flight.dt_step_s)
    return float(flight.cell_size_m) / float(flight.airspeed_mps or AIRSPEED_GUESS_MPS)


_COST_FIELDS: dict[str, Callable[[RunShape], tuple[str, Any]]] = {
    "viability": lambda r: ("area.lx", r.area.lx),
    "maps": lambda r: ("area.lx", r.area.lx),
    "team": lambda r: ("team.count", r.n),
    "sensing": _sensing_field,
    "learner": _learner_field,
}
"""The field a refusal names for each part of :func:`bridge.config.limits.run_cost`."""
