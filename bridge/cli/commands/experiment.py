"""``uavsearch experiment``: an experiment file's runs, its tables and its report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bridge.cli.commands.command import Command
from bridge.cli.exits import study_status
from bridge.cli.progress import print_note, study_progress
from flight.fleet import EXECUTORS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``uavsearch experiment``."""
    parser.add_argument("experiment", type=Path, help="experiment file (.toml)")
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: runs/experiments/<name>)"
    )
    parser.add_argument(
        "--executor", choices=EXECUTORS, default="local", help="local processes (default) or ray"
    )
    parser.add_argument(
        "--workers", type=int, default=None, help="parallel runs (default: the file's, or cores)"
    )
    parser.add_argument("--address", default=None, help="Ray cluster address (default: local)")
    parser.add_argument("--seeds", type=int, default=None, help="use seeds 0..N-1 instead")
    parser.add_argument("--no-report", action="store_true", help="skip figures and report.md")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """Run the experiment's unfinished runs, the tables and the report; print the folder."""
    from bridge.studies.experiment import run_study
    from bridge.studies.experiment_spec import ExperimentError

    if args.workers is not None and args.workers < 1:
        raise ExperimentError(f"--workers = {args.workers}: expected an integer >= 1")
    outcome = run_study(args.experiment, out=args.out, executor=args.executor,
                        workers=args.workers, address=args.address, seeds=args.seeds,
                        report=not args.no_report, progress=study_progress(args.quiet),
                        note=print_note)
    sys.stdout.write(f"{outcome.out}\n")
    return study_status(outcome)


COMMAND = Command(
    name="experiment",
    help="run an experiment (scenarios x variants x grid x seeds) and write its report",
    description=(
        "Run every run of an experiment file (base scenarios x variants x parameter grid x "
        "seeds, each through the Sec. 8 protocol: training with resets, then a frozen "
        "evaluation) on local processes (default) or Ray, with a progress bar. Each "
        "finished run is written at once to runs/<run_id>/ with the hash of its settings; a "
        "rerun skips finished runs and re-runs only those whose settings changed. "
        "Then runs.csv, certainty.csv, steps_to.csv, prediction_mae.csv, the figures and "
        "report.md (the paper's claims checked one by one) are written. A run that fails "
        'does not stop the others: its folder gets summary.json status "failed" with the '
        "error and error.txt with the traceback, the tables list it and leave it out of "
        "every statistic, a rerun retries it, and the command exits 1 after writing "
        "everything."
    ),
    add_arguments=add_arguments,
    run=run,
    examples=(
        "uavsearch experiment scenarios/experiments/paper.toml",
        "uavsearch experiment scenarios/experiments/smoke.toml --out /tmp/smoke --workers 1",
        "uavsearch experiment scenarios/experiments/paper.toml --executor ray",
    ),
)
"""``uavsearch experiment``."""
