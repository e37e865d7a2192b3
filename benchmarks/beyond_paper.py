"""Steps to 98 % at the paper's setting over 20 seeds: the claims look-ahead against the goal 157.

Setting: ``scenarios/beyond-paper.toml`` (15 UAVs, 20 x 20, eta 0.5, C 0.02, margin 1, south
edge, first move straight, random ties), its ``[strategy]`` replaced by each row's. Rows: greedy
and q = 2 plan-ahead (the paper's and its stated extension), the claims look-ahead at depths
2, 3 and 4 (one exchange per step), and the centralised sequential look-ahead (a reference:
``n - 1`` exchanges per step). The scan-count bound is 152 steps
(``planner.search_time.scan_bound_steps``). Deterministic: no wall-clock figure is printed.

Run: ``PYTHONPATH=. python benchmarks/beyond_paper.py [--seeds 20]``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from bridge.build import build_search
from bridge.config.scenario import load_scenario, scenario_from_dict
from bridge.studies.benchmark import bounds
from bridge.studies.stats import interval
from planner.certainty import steps_to
from planner.simulation import run_search

ROWS = {
    "greedy": {"kind": "greedy"},
    "greedy q=2 plan-ahead": {"kind": "greedy", "plan_ahead": 2},
    "claims depth 2": {"kind": "claims", "depth": 2},
    "claims depth 3 (beyond-paper.toml)": {"kind": "claims", "depth": 3},
    "claims depth 4": {"kind": "claims", "depth": 4},
    "sequential depth 3 (reference, centralised)": {"kind": "sequential", "depth": 3},
}
SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "beyond-paper.toml"


def steps_to_98(data: dict) -> int | None:
    parts = build_search(scenario_from_dict(data))
    return steps_to(run_search(parts.team, parts.z_prior, parts.strategy, parts.params,
                               parts.rng, parts.steps, losses=parts.losses), 98)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args()
    base = load_scenario(SCENARIO)
    print(f"scan-count bound: {bounds(base)[98]} steps; goal: mean <= 157 over {args.seeds} seeds")
    print(f"{'strategy':46s} {'mean':>7s} {'95 %':>6s} {'min':>4s} {'max':>4s}")
    for label, strategy in ROWS.items():
        data = base.model_dump(mode="json") | {"strategy": strategy | {"tie_break": "random"}}
        got = [steps_to_98(data | {"seed": s}) for s in range(args.seeds)]
        reached = [g for g in got if g is not None]
        mean, half = interval(reached)
        note = "" if len(reached) == len(got) else f"  ({len(reached)}/{len(got)} reached)"
        print(f"{label:46s} {mean:7.2f} {half:6.2f} {int(np.min(reached)):4d} "
              f"{int(np.max(reached)):4d}{note}")


if __name__ == "__main__":
    main()
