"""``uavsearch bounds``: the paper's search-time bounds of a scenario (Eqs. 11 and 18) as JSON."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from bridge.cli.commands.command import Command
from bridge.config.scenario import InputError, load_scenario


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``uavsearch bounds``."""
    parser.add_argument("scenario", type=Path, help="scenario file (.toml, or a resolved .json)")


def run(args: argparse.Namespace) -> int:
    """Print Eq. 11 (lower) and Eq. 18 (upper) search-time bounds of a scenario as JSON."""
    from planner.search_time import scans_to_full_search, search_time_bounds

    scenario = load_scenario(args.scenario)
    eta, c = scenario.sensor.eta, scenario.sensor.C
    n = scenario.team.n_vehicles
    try:
        bounds = search_time_bounds(scenario.grid, n, eta, c, scenario.prior)
        scans_per_cell = scans_to_full_search(eta, c)
    except ValueError as err:
        raise InputError(f"{args.scenario}: sensor: {err}") from None
    upper = bounds["upper_bound_steps"]
    out = {
        "scenario": scenario.name,
        "lower_bound_steps": bounds["lower_bound_steps"],
        "upper_bound_steps": upper,
        "upper_bound_steps_approx": f"{float(upper):.4e}",
        "n_vehicles": n,
        "cells": scenario.grid.n_cells,
        "cells_of_no_interest": scenario.cells_of_no_interest,
        "scans_per_cell": scans_per_cell,
        "eta": eta,
        "C": c,
    }
    print(json.dumps(out, indent=2))
    return 0


COMMAND = Command(
    name="bounds",
    help="print the paper's search-time bounds (Eqs. 11 and 18) as JSON",
    description=(
        "Print the strategy-independent lower bound on the search time (Eq. 11, "
        "(A - I) / N * ceil(log_eta C), whole steps; cells of no interest counted from the "
        "a priori map) and the upper bound of Prop. 4 (Eq. 18, A * 14**(L+8) / N * "
        "ceil(log_eta C), an exact integer) for a scenario, as JSON with keys "
        "lower_bound_steps and upper_bound_steps."
    ),
    add_arguments=add_arguments,
    run=run,
    examples=("uavsearch bounds scenarios/paper-greedy.toml   # lower 160, upper 1.9756e+34",),
)
"""``uavsearch bounds``."""
