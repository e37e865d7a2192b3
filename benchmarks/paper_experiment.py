"""Wall time of the paper experiment (scenarios/experiments/paper.toml): local processes vs one.

Runs the experiment twice into fresh temporary folders, once on ``--workers`` local processes
(default 2, the machine's cores) and once in this one process, each run with one torch
thread, and prints both wall times, the time per run and the ratio. ``--seeds`` shrinks the
experiment to seeds ``0..seeds-1`` (default 2: 62 of the 310 runs), so it finishes in a few
minutes on a two-core machine; ``--seeds 10`` is the full experiment. The size run is printed.

    .venv/bin/python benchmarks/paper_experiment.py [--seeds 2] [--workers 2]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from bridge.studies.experiment import run_experiment
from bridge.studies.experiment_spec import expand, load_experiment

PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "experiments" / "paper.toml"


def timed_run(seeds: int, workers: int) -> float:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        run_experiment(PAPER, out=out, workers=workers, seeds=seeds)
        return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    spec = load_experiment(PAPER).model_copy(update={"seeds": args.seeds})
    n_runs = len(expand(spec, PAPER.parent))
    full = len(expand(load_experiment(PAPER), PAPER.parent))
    print(f"paper experiment, {args.seeds} seed(s) per point: {n_runs} of {full} runs")
    parallel = timed_run(args.seeds, args.workers)
    serial = timed_run(args.seeds, 1)
    print(f"{'':28s}{'wall (s)':>10s}{'per run (s)':>13s}")
    print(f"{f'{args.workers} local processes':28s}{parallel:10.1f}{parallel / n_runs:13.2f}")
    print(f"{'one process':28s}{serial:10.1f}{serial / n_runs:13.2f}")
    print(f"{'ratio one/processes':28s}{serial / parallel:10.2f}")


if __name__ == "__main__":
    main()
