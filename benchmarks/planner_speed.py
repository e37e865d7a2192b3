"""Planner speed: vehicle-decisions per second for greedy and cooperative strategies.

A *vehicle-decision* is one vehicle choosing its next move; one call of
``planner.team_step.decide`` makes ``n`` of them at once (context building with flat indices
and ``np.bincount``, then the strategy). Measured at (15 vehicles, 20 x 20), (100, 100 x 100)
and (1000, 300 x 300), margin 1, eta 0.5, C 0.02, vehicles at random viable states, after a
few warm-up steps. Also measured: the whole team step (decide, move, scan). The scaling table
gives, between consecutive sizes, the ratio of vehicles and the ratio of time per call: cost
linear in vehicles (or better, where fixed per-call overhead still dominates) shows as a time
ratio no larger than the vehicle ratio. A last table holds the area at 300 x 300 and grows the
team from 1000 to 8000, separating the cost per vehicle from the cost per cell.

Run: ``.venv/bin/python benchmarks/planner_speed.py [--repeats N]``.
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np

from planner.estimators import UniformCompetitorEstimator
from planner.strategies import CooperativeStrategy, GreedyStrategy
from planner.team import make_team
from planner.team_step import SearchParams, decide, team_step
from planner.uncertainty import initial_map
from planner.viability import Area

SIZES = ((15, 20), (100, 100), (1000, 300))


def random_team(area: Area, n: int, rng: np.random.Generator):
    viable = np.argwhere(area.viable)
    pick = viable[rng.integers(0, len(viable), n)]
    m = area.margin
    x, y, o = pick[:, 0] - m, pick[:, 1] - m, pick[:, 2]
    allowed = area.allowed_moves(x, y, o)
    first = np.argmax(np.where(allowed, rng.random(allowed.shape), -1.0), axis=1)
    return make_team(area, x, y, o, first_moves=first)


def measure(n: int, side: int, name: str, repeats: int) -> tuple[float, float]:
    """Seconds per decide call and per team step."""
    area = Area(side, side, 1)
    params = SearchParams(area, 0.5, 0.02)
    rng = np.random.default_rng(0)
    strategy = (
        GreedyStrategy(0.5)
        if name == "greedy"
        else CooperativeStrategy(0.5, UniformCompetitorEstimator())
    )
    team, z = random_team(area, n, rng), initial_map(area, 0.02)
    for _ in range(10):
        team, z, _ = team_step(team, z, strategy, params, rng)
    best_decide, best_step = np.inf, np.inf
    for _ in range(5):  # best of 5 rounds: the machine is shared
        t0 = time.perf_counter()
        for _ in range(repeats):
            decide(team, z, strategy, area, rng)
        best_decide = min(best_decide, (time.perf_counter() - t0) / repeats)
        t0 = time.perf_counter()
        s, zz = team, z
        for _ in range(repeats):
            s, zz, _ = team_step(s, zz, strategy, params, rng)
        best_step = min(best_step, (time.perf_counter() - t0) / repeats)
    return best_decide, best_step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200, help="calls per timing round")
    args = parser.parse_args()
    rows = {}
    print(
        f"{'strategy':<12}{'vehicles':>9}{'area':>10}{'decide us':>11}{'decisions/s':>14}"
        f"{'us/vehicle':>12}{'step us':>10}{'steps/s':>10}"
    )
    for name in ("greedy", "cooperative"):
        for n, side in SIZES:
            d, s = measure(n, side, name, args.repeats)
            rows[name, n] = d
            print(
                f"{name:<12}{n:>9}{f'{side}x{side}':>10}{d * 1e6:>11.1f}{n / d:>14,.0f}"
                f"{d * 1e6 / n:>12.3f}{s * 1e6:>10.1f}{1 / s:>10,.0f}"
            )
    print(
        "\nscaling of decide time per call between sizes (linear cost: time ratio <= vehicle ratio)"
    )
    print(f"{'strategy':<12}{'from -> to':>14}{'vehicles x':>12}{'time x':>9}{'per-vehicle x':>15}")
    for name in ("greedy", "cooperative"):
        for (n0, _), (n1, _) in itertools.pairwise(SIZES):
            tr = rows[name, n1] / rows[name, n0]
            print(
                f"{name:<12}{f'{n0} -> {n1}':>14}{n1 / n0:>12.1f}{tr:>9.2f}{tr / (n1 / n0):>15.3f}"
            )
    print("\nfixed 300 x 300 area, growing team: decide time per call")
    print(
        f"{'strategy':<12}{'vehicles':>9}{'decide us':>11}{'decisions/s':>14}{'time x':>9}"
        f"{'vehicles x':>12}"
    )
    for name in ("greedy", "cooperative"):
        base = rows[name, 1000]
        for n in (1000, 2000, 4000, 8000):
            d = base if n == 1000 else measure(n, 300, name, args.repeats)[0]
            print(
                f"{name:<12}{n:>9}{d * 1e6:>11.1f}{n / d:>14,.0f}{d / base:>9.2f}{n / 1000:>12.1f}"
            )
    target = min(1000 / rows["greedy", 1000], 1000 / rows["cooperative", 1000])
    print(
        f"\ntarget >= 1,000,000 vehicle-decisions/s at 1000 vehicles: "
        f"{'met' if target >= 1e6 else 'NOT met'} (slowest strategy {target:,.0f}/s)"
    )


if __name__ == "__main__":
    main()
