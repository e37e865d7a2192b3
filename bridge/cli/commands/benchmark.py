"""``uavsearch benchmark``: every strategy on the suite in scenarios/suite/ over seeds."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bridge.cli.commands.command import Command
from bridge.cli.exits import study_status
from bridge.cli.progress import study_progress
from bridge.config.scenario import InputError
from bridge.studies.benchmark import DEFAULT_STRATEGIES, SUITE_DIR
from flight.fleet import EXECUTORS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``uavsearch benchmark``."""
    parser.add_argument("--strategies", nargs="+", default=None, metavar="NAME",
                        help="strategies to compare (default: " + " ".join(DEFAULT_STRATEGIES)
                        + "); plugin:package.module:Factory for a plug-in")
    parser.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1 (default 10)")
    parser.add_argument("--suite", type=Path, default=SUITE_DIR,
                        help=f"folder of suite scenarios (default {SUITE_DIR})")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default runs/benchmark)")
    parser.add_argument("--executor", choices=EXECUTORS, default="local",
                        help="local processes (default) or ray")
    parser.add_argument("--workers", type=int, default=None, help="parallel runs (default cores)")
    parser.add_argument("--address", default=None, help="Ray cluster address (default: local)")
    parser.add_argument("--no-plot", action="store_true", help="skip benchmark.png")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """Run the suite's unfinished runs, then print the table and where it was written."""
    from bridge.studies.benchmark import failures_markdown, markdown, run_benchmark
    from bridge.studies.experiment import StudyOutcome

    if args.seeds < 1:
        raise InputError(f"--seeds = {args.seeds}: expected an integer >= 1")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers = {args.workers}: expected an integer >= 1")
    out, rows, failed = run_benchmark(
        suite=args.suite, strategies=args.strategies, seeds=args.seeds, out=args.out,
        executor=args.executor, workers=args.workers, address=args.address,
        progress=study_progress(args.quiet), figure=not args.no_plot)
    sys.stdout.write(markdown(rows) + failures_markdown(failed))
    sys.stdout.write(f"wrote {out}/benchmark.csv, benchmark.md"
                     + ("" if args.no_plot else ", benchmark.png") + "\n")
    return study_status(StudyOutcome(out, len(failed), ("benchmark.md",)))


COMMAND = Command(
    name="benchmark",
    help="compare strategies on the suite in scenarios/suite/ over seeds (table, plot)",
    description=(
        "Run every strategy (built-ins, or plugin:package.module:Factory) on every scenario "
        "of the suite (default scenarios/suite/: the paper's setting, 30 x 18 with a prior, "
        "100 x 100 with 100 UAVs, scheduled losses) for seeds 0..N-1, on local processes or "
        "Ray; finished runs are skipped on a rerun. Writes benchmark.csv, benchmark.md and "
        "benchmark.png: steps to 50/75/90/98 % (mean, 95 % interval), the ratio to the "
        "scan-count bound, the repeat-scan share and decisions per second."
    ),
    add_arguments=add_arguments,
    run=run,
    examples=(
        "uavsearch benchmark --seeds 20",
        "uavsearch benchmark --strategies greedy claims --seeds 5 --executor ray",
    ),
)
"""``uavsearch benchmark``."""
