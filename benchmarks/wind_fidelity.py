"""Coupling fidelity in wind: the wind scenario flown over seeds, planned in the wind vs not.

Each seed of ``scenarios/flight-wind.toml`` (four c172x, 6 m/s with light turbulence) is flown
twice, side by side in one run: with the trajectory generator planning in the steady wind
(``flight.wind.planned = true``, the default) and planning in still air (``false``: the
autopilot's path following alone absorbs the drift, as before the generator knew the wind).
Per seed and in total it prints the share of scheduled cell visits flown (target >= 99.5 %),
steps to 98 % certainty flown vs the grid-only run of the same plan (target within 5 %),
generator fallbacks, aircraft lost and the worst per-step p95 cross-track error.

Usage: ``python benchmarks/wind_fidelity.py [--seeds 1 2 3 4 5 6 7] [--processes 2]
[--scenario PATH] [--steps N]``. About 20 s of CPU per flight.
"""

from __future__ import annotations

import argparse
import os
import tomllib
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from bridge.config.scenario import scenario_from_dict
from bridge.loop.closed_loop import fly_search, grid_only_certainty
from planner.certainty import steps_to

ROOT = Path(__file__).resolve().parents[1]


def fly(path: str, seed: int, planned: bool, steps: int | None) -> dict[str, Any]:
    """Fly one seed with the wind planned or not; return the fidelity figures."""
    with open(path, "rb") as f:
        data = tomllib.load(f)
    data["seed"] = seed
    if steps is not None:
        data["steps"] = steps
    data["flight"]["wind"] = dict(data["flight"]["wind"]) | {"planned": planned}
    sc = scenario_from_dict(data, source=path, base_dir=Path(path).parent)
    rec = fly_search(sc)
    grid = grid_only_certainty(sc)
    return {
        "seed": seed, "planned": planned, "visits": rec.visit_share,
        "flown98": steps_to(rec.certainty, 98), "grid98": steps_to(grid, 98),
        "fallbacks": int(rec.fallbacks["fallbacks"]), "solves": int(rec.fallbacks["solves"]),
        "lost": [f"{x.vehicle_id} at {x.time_s:.0f} s ({x.reason})" for x in rec.losses],
        "xt95": float(rec.cross_track_m.get("worst_p95", float("nan"))),
        "max_bank": float(rec.envelope["realised"]["max_bank_deg"]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios/flight-wind.toml")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6, 7])
    parser.add_argument("--processes", type=int, default=min(2, os.cpu_count() or 1))
    parser.add_argument("--steps", type=int, default=None, help="fewer steps than the scenario")
    args = parser.parse_args()

    jobs = [(str(args.scenario), s, p, args.steps) for s in args.seeds for p in (True, False)]
    print(f"{args.scenario.name}: seeds {args.seeds}, wind planned vs still-air plans, "
          f"{args.processes} processes; load average {os.getloadavg()[0]:.2f}")
    with ProcessPoolExecutor(args.processes) as pool:
        rows = list(pool.map(fly, *zip(*jobs, strict=True)))

    print(f"{'seed':>4} {'wind in plan':>12} {'visits flown':>12} {'98 % flown/grid':>15} "
          f"{'fallbacks':>9} {'xt p95 m':>8} {'bank':>5}  lost")
    for r in rows:
        print(f"{r['seed']:4d} {'yes' if r['planned'] else 'no':>12} {100 * r['visits']:11.2f}% "
              f"{str(r['flown98']) + ' / ' + str(r['grid98']):>15} {r['fallbacks']:9d} "
              f"{r['xt95']:8.1f} {r['max_bank']:5.1f}  {', '.join(r['lost']) or '-'}")
    print()
    print(f"{'over all seeds':<16} {'visits flown':>12} {'seeds >= 99.5 %':>15} "
          f"{'98 % within 5 %':>15} {'fallbacks':>9} {'aircraft lost':>13}")
    for planned in (True, False):
        sel = [r for r in rows if r["planned"] is planned]
        within = sum(1 for r in sel if r["flown98"] is not None and r["grid98"]
                     and r["flown98"] <= 1.05 * r["grid98"])
        label = "wind planned" if planned else "still-air plans"
        print(f"{label:<16} {100 * np.mean([r['visits'] for r in sel]):11.2f}% "
              f"{sum(r['visits'] >= 0.995 for r in sel):>9d} of {len(sel)} "
              f"{within:>9d} of {len(sel)} {sum(r['fallbacks'] for r in sel):9d} "
              f"{sum(len(r['lost']) for r in sel):13d}")


if __name__ == "__main__":
    main()
