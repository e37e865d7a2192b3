"""Search efficiency at the paper's setting: steps to 50/75/90/98 % certainty per strategy.

Setting (paper Sec. 8): 15 vehicles, 20 x 20 cells, no a priori information, eta = 0.5,
C = 0.02, margin 1, vehicles spread evenly along the southern edge heading north
(``planner.layouts.south_edge_layout``), first move straight, ties broken at random.
Strategies: random allowed move, lawn-mower tour, greedy, cooperative with the uniform
competitor estimator (no learning). Mean and standard deviation over the seeds, each beside
its ratio to the lower bound below. The lawn-mower draws no random numbers, so its spread is 0.

Lower bound on the steps to certainty ``X``. A scan of a cell at uncertainty ``z`` removes
``(1 - eta) z`` from the total (Eq. 2), simultaneous scans of one cell multiply, so every scan
removes at most what it would remove alone. The ``j``-th scan of a cell (from ``z = 1``)
removes at most ``(1 - eta) eta**(j-1)``, a value that falls with ``j``; so the fewest scans
``S(X)`` that can remove ``X Z(0)`` take the largest available reductions first: all ``A``
first scans, then all second scans, and so on, until the sum reaches ``X Z(0)``. ``N``
vehicles make ``N`` scans at ``t = 0`` (start cells) and ``N`` per step after, so ``N (t + 1)
>= S(X)``, i.e. ``t >= ceil(S(X) / N) - 1``. For ``X -> 1`` with ``C`` this is Eq. 11's
argument; for the paper's setting the bounds are 26, 53, 90 and 152 steps (Eq. 11, full
search: 160).

Run: ``.venv/bin/python benchmarks/search_efficiency.py [--seeds N] [--steps T]``.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from planner.certainty import CERTAINTY_LEVELS, reaches, steps_to
from planner.estimators import UniformCompetitorEstimator
from planner.layouts import south_edge_layout
from planner.simulation import run_search
from planner.strategies import (
    CooperativeStrategy,
    GreedyStrategy,
    LawnMowerStrategy,
    RandomStrategy,
    Strategy,
)
from planner.team import make_team
from planner.team_step import SearchParams
from planner.uncertainty import initial_map
from planner.viability import Area

N_VEHICLES, SIDE, ETA, C = 15, 20, 0.5, 0.02


def lower_bound_steps(level: float, n_cells: int, n_vehicles: int, eta: float) -> int:
    """Fewest steps for ``n_vehicles`` to reach certainty ``level`` from an all-ones map."""
    need = level * n_cells
    removed, scans, j = 0.0, 0, 0
    while True:
        per_scan = (1.0 - eta) * eta**j
        if removed + n_cells * per_scan >= need - 1e-12:
            scans += math.ceil((need - removed) / per_scan - 1e-9)
            return max(math.ceil(scans / n_vehicles) - 1, 0)
        removed += n_cells * per_scan
        scans += n_cells
        j += 1


def make_strategy(name: str, area: Area) -> Strategy:
    if name == "random":
        return RandomStrategy()
    if name == "lawn-mower":
        return LawnMowerStrategy(area)
    if name == "greedy":
        return GreedyStrategy(ETA)
    return CooperativeStrategy(ETA, UniformCompetitorEstimator())


def steps_to_levels(name: str, seed: int, max_steps: int) -> list[float]:
    area = Area(SIDE, SIDE, 1)
    x, y, o = south_edge_layout(area, N_VEHICLES)
    curve = []
    for rec in run_search(
        make_team(area, x, y, o),
        initial_map(area, C),
        make_strategy(name, area),
        SearchParams(area, ETA, C),
        np.random.default_rng(seed),
        max_steps,
    ):
        curve.append(rec)
        if reaches(rec.certainty, max(CERTAINTY_LEVELS)):
            break
    return [math.nan if (s := steps_to(curve, p)) is None else s for p in CERTAINTY_LEVELS]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="runs per strategy (>= 10)")
    parser.add_argument("--steps", type=int, default=1000, help="step limit per run")
    args = parser.parse_args()
    bounds = [lower_bound_steps(p / 100, SIDE * SIDE, N_VEHICLES, ETA) for p in CERTAINTY_LEVELS]
    print(
        f"paper setting: {N_VEHICLES} vehicles, {SIDE}x{SIDE}, eta {ETA}, C {C}, margin 1, "
        f"{args.seeds} seeds; cells: mean +- std (mean / lower bound)"
    )
    head = "".join(f"{f'{p} %':>22}" for p in CERTAINTY_LEVELS)
    print(f"{'strategy':<13}{head}")
    print(f"{'lower bound':<13}" + "".join(f"{b:>22d}" for b in bounds))
    for name in ("random", "lawn-mower", "greedy", "cooperative"):
        runs = np.array([steps_to_levels(name, s, args.steps) for s in range(args.seeds)])
        cells = []
        for k, b in enumerate(bounds):
            col = runs[:, k]
            miss = int(np.isnan(col).sum())
            text = f"{np.nanmean(col):.1f} +- {np.nanstd(col):.1f} ({np.nanmean(col) / b:.2f})"
            cells.append(text + (f" [{miss} unreached]" if miss else ""))
        print(f"{name:<13}" + "".join(f"{c:>22}" for c in cells))


if __name__ == "__main__":
    main()
