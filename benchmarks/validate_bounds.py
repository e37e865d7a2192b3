"""Does ``validate --fly`` bound the missions? The share of flyability points it bounds.

Over the points of a flown experiment (default ``scenarios/experiments/flyability.toml``),
validate's worst bank, minimum airspeed margin and p95 cross-track against the worst seed's
flown mission (:mod:`bridge.studies.validate_bounds`), strictly and within the figures' resolution
(``bridge.studies.validate_bounds.RESOLUTION``); target 100 % of points bounded.

Usage: ``python benchmarks/validate_bounds.py [--experiment PATH] [--runs DIR]
[--select TEXT] [--workers N] [--missions N]``. ``--runs``: an experiment output folder flown
(otherwise the experiment is flown into ``runs/<name>``, resuming what is there);
``--select``: only the variants whose name contains TEXT (e.g. ``c172x``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from bridge.studies.experiment import load_experiment, run_experiment
from bridge.studies.validate_bounds import FIGURES, bound_rows, bounded_shares

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    """Fly (or read) the experiment, validate each point, print the bounded-share table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", type=Path,
                        default=ROOT / "scenarios/experiments/flyability.toml")
    parser.add_argument("--runs", type=Path, default=None)
    parser.add_argument("--select", default=None)
    parser.add_argument("--workers", type=int, default=2,
                        help="local processes flying the experiment and validating its points")
    parser.add_argument("--missions", type=int, default=0,
                        help="whole missions validate flies besides its routes (--missions)")
    parser.add_argument("--routes", action="store_true",
                        help="print, per point, the routes that gave validate's worst figures")
    args = parser.parse_args()
    runs = args.runs
    if runs is None:
        runs = ROOT / "runs" / load_experiment(args.experiment).name
        run_experiment(args.experiment, out=runs, workers=args.workers)
    rows = bound_rows(args.experiment, runs, args.select, args.workers, args.missions)
    keys = list(FIGURES)
    print(f"{'variant':<16} {'wind':>5} " + " ".join(
        f"{FIGURES[k][2] + ' v/f':>24}" for k in keys) + f" {'visits v/f':>14}")
    for r in rows:
        wind = r["params"].get("flight.wind.speed_mps", 0.0)
        cells = " ".join(
            f"{r[f'validate:{k}']:9.2f} /{r[f'flown:{k}']:8.2f} "
            f"{'ok' if r[f'bounded:{k}'] else 'NO':>3}" for k in keys)
        visits = f"{100 * r['validate:visit_share_flown']:6.1f}/"
        print(f"{r['variant']:<16} {wind:5g} {cells} "
              f"{visits}{100 * r['flown:visit_share_flown']:5.1f}")
        if args.routes:
            for model, worst in r["worst_routes"].items():
                print(f"    {model}: " + ", ".join(f"{k} {v}" for k, v in worst.items()))
    for kind in ("bounded", "near"):
        shares = bounded_shares(rows, kind)
        print(f"{'strictly' if kind == 'bounded' else 'within resolution'}: points {len(rows)}, "
              + ", ".join(f"{FIGURES[k][2] if k in FIGURES else k} {100 * v:.0f} %"
                          for k, v in shares.items()))

if __name__ == "__main__":
    main()
