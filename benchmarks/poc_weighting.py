"""What POC weighting gains: POS at 25/50/75 % of the mission, with and without, over 10 seeds.

Grid-only, on a shipped scenario with a non-uniform containment map (default
``scenarios/poc-grid.toml``); prints mean +- sd of POS and of certainty at each share of the
mission's steps. ``PYTHONPATH=. python benchmarks/poc_weighting.py [SCENARIO] [--seeds N]``.
"""

from __future__ import annotations

import argparse

import numpy as np

from bridge.build import build_search
from bridge.config.scenario import load_scenario, scenario_from_dict
from planner.simulation import run_search
from planner.uncertainty import probability_of_success

SHARES = (0.25, 0.50, 0.75)


def curves(path: str, weight: str, seed: int) -> tuple[np.ndarray, np.ndarray]:
    base = load_scenario(path, seed=seed)
    data = base.dump(mode="python")
    data["strategy"]["weight"] = weight
    scenario = scenario_from_dict(data)
    parts = build_search(scenario)
    poc = scenario.poc
    assert poc is not None, "the scenario needs area.poc"
    pos, cert = [], []
    for rec in run_search(parts.team, parts.z_prior, parts.strategy, parts.params, parts.rng,
                          parts.steps, estimator=parts.estimator, losses=parts.losses):
        pos.append(probability_of_success(rec.z, poc))
        cert.append(rec.certainty)
    return np.array(pos), np.array(cert)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("scenario", nargs="?", default="scenarios/poc-grid.toml")
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()
    steps = load_scenario(args.scenario).steps
    at = [round(s * steps) for s in SHARES]
    print(f"{args.scenario}: {args.seeds} seeds, POS (and certainty) at steps {at} of {steps}")
    print("| weight | " + " | ".join(f"POS at {int(100 * s)} %" for s in SHARES)
          + " | " + " | ".join(f"certainty at {int(100 * s)} %" for s in SHARES) + " |")
    print("|---" * (1 + 2 * len(SHARES)) + "|")
    for weight in ("uniform", "poc"):
        runs = [curves(args.scenario, weight, seed) for seed in range(args.seeds)]
        pos = np.array([r[0][at] for r in runs])
        cert = np.array([r[1][at] for r in runs])
        cells = [f"{100 * pos[:, j].mean():.1f} ± {100 * pos[:, j].std(ddof=1):.1f}"
                 for j in range(len(at))]
        cells += [f"{100 * cert[:, j].mean():.1f} ± {100 * cert[:, j].std(ddof=1):.1f}"
                  for j in range(len(at))]
        print(f"| {weight} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
