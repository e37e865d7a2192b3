"""The ``uavsearch`` command line: one small function per command, all registered in COMMANDS.

To add a command, write ``add_<name>(parser)`` and ``cmd_<name>(args) -> int`` (import heavy
modules inside ``cmd_<name>`` so ``--help`` stays fast) and append one :class:`Command` to
:data:`COMMANDS`.

Errors reach the user as one line on stderr, never a traceback: a
:class:`~bridge.config.errors.ScenarioError` (bad input, including an output folder that cannot be
used, :class:`~bridge.outputs.folder_lock.OutputFolderError`) prints ``error: <message>`` and exits
2; a run that fails part way (:class:`RunFailed`) prints ``error: <what failed> (<where the finished
steps are>)`` and exits 1, its run folder's ``summary.json`` keeping ``"status": "failed"`` and the
error text; Ctrl-C exits 130 and SIGTERM 143, both keeping the finished steps
(:class:`~bridge.process.StopHandler`); any other exception (a bug) prints ``error: <type>:
<message>`` and exits 1. ``--debug`` or ``UAVSEARCH_DEBUG=1`` re-raises instead, with the full
traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import textwrap
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from bridge.cli.exits import EXIT_FAILED, EXIT_USAGE, stopped_status
from bridge.cli.messages import failed_runs_line, place_lines, result_lines, stopped_line
from bridge.config.scenario import ScenarioError, load_scenario

if TYPE_CHECKING:
    from bridge.studies.experiment import StudyOutcome

DEBUG_ENV = "UAVSEARCH_DEBUG"
"""Environment variable that, set to anything but ``""`` or ``0``, shows errors' tracebacks."""


class RunFailed(Exception):
    """A run that failed part way; the message names what failed and where its steps are.

    Raised from the original error (``__cause__``), so ``--debug`` shows both tracebacks.
    """


def run_failure(err: Exception, out: Path) -> RunFailed:
    """Describe ``err`` ending a run writing ``out``: what failed and where the finished steps are.

    Reads ``out/summary.json`` (written, status ``"failed"``, before the error left the run)
    for the number of finished steps; a folder without one is named as such.
    """
    from flight.models import TrimError  # lazily: the CLI starts without JSBSim

    plain = isinstance(err, RuntimeError) and str(err)  # its text names what failed already
    what = str(err) if plain else f"{type(err).__name__}: {err}"
    chain: list[BaseException] = [err]  # err and its causes (a cycle ends the walk)
    while (cause := chain[-1].__cause__) is not None and cause not in chain:
        chain.append(cause)
    if any(isinstance(e, TrimError) for e in chain):
        what += "; the [flight] airspeed_mps or base_altitude_m is outside what the model trims"
    summary = out / "summary.json"
    try:
        steps = json.loads(summary.read_text(encoding="utf-8")).get("steps_run")
    except (OSError, ValueError, AttributeError):
        return RunFailed(f"run failed: {what} (no summary written in {out})")
    done = "no step finished" if not steps else f"the {steps} finished steps are"
    where = f"{done} in {out}" if steps else f"{done}; run folder {out}"
    return RunFailed(f'run failed: {what} ({where}, summary.json status "failed")')


@dataclass(frozen=True)
class Command:
    """A sub-command: its name, one-line help, long description (with examples) and handlers."""

    name: str
    help: str
    description: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    examples: tuple[str, ...] = ()


# ----- run ------------------------------------------------------------------------------------


def add_run(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``uavsearch run``."""
    from flight.fleet import EXECUTORS

    parser.add_argument("scenario", type=Path, help="scenario file (.toml, or a resolved .json)")
    parser.add_argument(
        "--out",
        default=None,
        help="run folder to write, new or empty (default: runs/<scenario name>-<seed>, or "
        "with -2, -3 ... when that exists)",
    )
    parser.add_argument(
        "--force", action="store_true",
        help="clear the --out folder first if it holds a previous run (a folder holding "
        "anything else is never cleared)",
    )
    parser.add_argument("--seed", type=int, default=None, help="seed overriding the scenario's")
    parser.add_argument(
        "--steps", type=int, default=None, help="number of steps overriding the scenario's"
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--workers", type=_worker_count, default=None,
        help="flown runs: processes stepping the aircraft, 1..64 (default: the scenario's "
        "flight.workers)",
    )
    parser.add_argument(
        "--executor", choices=EXECUTORS, default="local",
        help="flown runs: what the --workers besides this process are: local processes "
        "(default) or Ray actors, one CPU each (the optional ray extra; a local Ray cluster of "
        "--workers CPUs is started unless Ray is running or --address is given). This "
        "process flies its own share either way, and the flight is the same on both",
    )
    parser.add_argument(
        "--address", default=None,
        help="with --executor ray: the Ray cluster to join (default: a local one)",
    )


def _worker_count(text: str) -> int:
    """Parse ``--workers``: an integer 1..64, the range ``flight.workers`` accepts."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer 1..64") from None
    if not 1 <= n <= 64:
        raise argparse.ArgumentTypeError(f"{n}: expected a number of processes 1..64")
    return n


def cmd_run(args: argparse.Namespace) -> int:
    """Run a scenario (flown when it has ``[flight]``), write its run folder, say where."""
    from bridge.outputs.folder_lock import claim_folder
    from bridge.process import stop_signal
    from bridge.runners.grid import default_run_dir, run_grid

    if args.address is not None and args.executor != "ray":
        raise ScenarioError(f"--address {args.address}: only used with --executor ray")
    scenario = load_scenario(args.scenario, seed=args.seed, steps=args.steps)
    if args.executor == "ray" and scenario.flight is None:
        raise ScenarioError(
            f"--executor ray: {args.scenario} has no [flight] section; a grid-only run is one "
            "process (Ray actors fly the aircraft of flown runs; uavsearch experiment "
            "--executor ray spreads whole runs)"
        )
    if args.out is None:
        claim = claim_folder(default_run_dir(scenario), fresh=True)
    else:
        claim = claim_folder(args.out, force=args.force)
    with claim:  # released at the end; a folder left empty (scenario refused) is removed
        out = claim.path
        try:
            if scenario.flight is not None:  # a [flight] section: fly it (bridge.cli.flight)
                from bridge.cli.flight import run_flown

                return run_flown(args, scenario, claim)
            result = run_grid(scenario, claim, progress=not args.quiet,
                              plots=not args.no_plots)
        except KeyboardInterrupt:
            print(stopped_line(out), file=sys.stderr)
            return stopped_status(stop_signal())
        except ScenarioError:
            raise
        except Exception as err:  # the run folder says "failed"; say so in one line
            raise run_failure(err, out) from err
    s = result.summary
    print("\n".join(result_lines(out, s)))
    for line in place_lines(s):
        print(line)
    return 0


# ----- bounds ---------------------------------------------------------------------------------


def add_bounds(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``uavsearch bounds``."""
    parser.add_argument("scenario", type=Path, help="scenario file (.toml, or a resolved .json)")


def cmd_bounds(args: argparse.Namespace) -> int:
    """Print Eq. 11 (lower) and Eq. 18 (upper) search-time bounds of a scenario as JSON."""
    from planner.search_time import scans_to_full_search, search_time_bounds

    scenario = load_scenario(args.scenario)
    eta, c = scenario.sensor.eta, scenario.sensor.C
    n = scenario.team.n_vehicles
    try:
        bounds = search_time_bounds(scenario.grid, n, eta, c, scenario.prior)
        scans_per_cell = scans_to_full_search(eta, c)
    except ValueError as err:
        raise ScenarioError(f"{args.scenario}: sensor: {err}") from None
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


# ----- experiment -----------------------------------------------------------------------------


def add_experiment(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``uavsearch experiment`` (defined in ``bridge.studies.experiment``)."""
    from bridge.studies.experiment import add_experiment_arguments

    add_experiment_arguments(parser)


def cmd_experiment(args: argparse.Namespace) -> int:
    """Run ``uavsearch experiment``: every unfinished run, the tables, the report."""
    from bridge.studies.experiment import cmd_experiment as run_it

    return study_status(run_it(args))


def study_status(outcome: StudyOutcome) -> int:
    """Exit status of a study that wrote everything: 0, or 1 and one line when runs failed."""
    from bridge.studies.status import ERROR_FILE

    if not outcome.failed:
        return 0
    print(failed_runs_line(outcome.failed, outcome.out, outcome.listed_in, ERROR_FILE),
          file=sys.stderr)
    return EXIT_FAILED


# ----- benchmark ------------------------------------------------------------------------------


def add_benchmark(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``uavsearch benchmark`` (defined in ``bridge.studies.benchmark``)."""
    from bridge.studies.benchmark import add_benchmark_arguments

    add_benchmark_arguments(parser)


def cmd_benchmark(args: argparse.Namespace) -> int:
    """Run ``uavsearch benchmark``: the suite's unfinished runs, then the table."""
    from bridge.studies.benchmark import cmd_benchmark as run_it

    return study_status(run_it(args))


# ----- validate, view (flight; bridge.cli.flight) ---------------------------------------------


def add_validate(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``uavsearch validate``."""
    from bridge.cli.flight import add_validate as add

    add(parser)


def cmd_validate(args: argparse.Namespace) -> int:
    """Run ``uavsearch validate`` (bridge.cli.flight)."""
    from bridge.cli.flight import cmd_validate as run_it

    return run_it(args)


def add_view(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``uavsearch view``."""
    from bridge.cli.flight import add_view as add

    add(parser)


def cmd_view(args: argparse.Namespace) -> int:
    """Run ``uavsearch view`` (bridge.cli.flight)."""
    from bridge.cli.flight import cmd_view as run_it

    return run_it(args)


def add_export(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``uavsearch export``."""
    parser.add_argument("run_dir", metavar="RUN_FOLDER", help="the folder of a flown run")


def cmd_export(args: argparse.Namespace) -> int:
    """Write RUN_FOLDER/mission/ (QGC .plan, WPL, KML, GeoJSON, Tacview ACMI) and list it."""
    from bridge.runners.export import export_run

    files = export_run(args.run_dir)
    print(f"wrote {len(files)} files in {Path(args.run_dir) / 'mission'}: " + ", ".join(files))
    return 0


# ----- registry -------------------------------------------------------------------------------

COMMANDS: list[Command] = [
    Command(
        name="run",
        help="run a scenario (grid-only, or flown when it has [flight]) into a run folder",
        description=(
            "Run a scenario with a progress bar: on the cellular grid, or, when the scenario "
            "has a [flight] section, flown by JSBSim aircraft along CasADi trajectories (the "
            "map learns only from the cells really flown over). Writes a run folder: "
            "scenario.resolved.json, metrics.csv (step, total_uncertainty, "
            "certainty, fully_searched_cells, live_vehicles), paths.csv (step, vehicle_id, "
            "x, y, heading, alive), final_map.npy, summary.json (steps_to_certainty for 50/75/"
            "90/98 %, final_certainty, status) and the plots certainty.png and paths.png. "
            "The folder must be new or empty (--force clears a previous run's folder; the "
            "default name gets -2, -3 ... when it exists) and is locked while the run writes. "
            'Rows are flushed as steps finish; summary.json says "running" until the run ends. '
            "A run stopped by Ctrl-C or SIGTERM keeps its finished steps and every output of "
            'them, with a summary with status "interrupted"; a run whose vehicles are all lost '
            'stops there with status "all-lost". Flown runs add '
            "flown_tracks.parquet, planned_tracks.parquet, tracks3d.png, run.rrd (rerun) and "
            "a flight section in summary.json."
        ),
        add_arguments=add_run,
        run=cmd_run,
        examples=(
            "uavsearch run scenarios/paper-greedy.toml",
            "uavsearch run scenarios/paper-cooperative.toml --seed 3 --out runs/coop-3",
            "uavsearch run scenarios/losses.toml --steps 100 --no-plots",
            "uavsearch run scenarios/quickstart.toml          # flown: three c172x",
            "uavsearch run scenarios/scale-100.toml --steps 10 --workers 2 --executor ray",
        ),
    ),
    Command(
        name="bounds",
        help="print the paper's search-time bounds (Eqs. 11 and 18) as JSON",
        description=(
            "Print the strategy-independent lower bound on the search time (Eq. 11, "
            "(A - I) / N * ceil(log_eta C), whole steps; cells of no interest counted from the "
            "a priori map) and the upper bound of Prop. 4 (Eq. 18, A * 14**(L+8) / N * "
            "ceil(log_eta C), an exact integer) for a scenario, as JSON with keys "
            "lower_bound_steps and upper_bound_steps."
        ),
        add_arguments=add_bounds,
        run=cmd_bounds,
        examples=("uavsearch bounds scenarios/paper-greedy.toml   # lower 160, upper 1.9756e+34",),
    ),
    Command(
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
        add_arguments=add_experiment,
        run=cmd_experiment,
        examples=(
            "uavsearch experiment scenarios/experiments/paper.toml",
            "uavsearch experiment scenarios/experiments/smoke.toml --out /tmp/smoke --workers 1",
            "uavsearch experiment scenarios/experiments/paper.toml --executor ray",
        ),
    ),
    Command(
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
        add_arguments=add_benchmark,
        run=cmd_benchmark,
        examples=(
            "uavsearch benchmark --seeds 20",
            "uavsearch benchmark --strategies greedy claims --seeds 5 --executor ray",
        ),
    ),
    Command(
        name="validate",
        help="check before flight that every turn the planner may order is flyable",
        description=(
            "For a scenario with a [flight] section: at the nominal airspeed and the bank "
            "references are planned to (a share of the usable bank; the rest is the "
            "autopilot's room to correct), the turn radius R = V**2 / (g tan(bank)), whether "
            "one 45-degree turn per cell fits the cell size (straight steps at V, diagonal "
            "steps at sqrt(2) V), whether the waypoint box holds the lag of speeding up from "
            "straight to diagonal steps, and the smallest cell size that would fly. With "
            "--fly, one aircraft of each model flies "
            "a route of the worst turns (a full circle, reversals, diagonal runs) and the "
            "realised maximum bank, load factor, turn rate, minimum airspeed margin over "
            "stall and cross-track error are printed against the limits. Exit status 1 when "
            "not flyable."
        ),
        add_arguments=add_validate,
        run=cmd_validate,
        examples=(
            "uavsearch validate scenarios/quickstart.toml",
            "uavsearch validate scenarios/flight-mixed.toml --fly",
        ),
    ),
    Command(
        name="view",
        help="open a flown run's rerun recording (or print how to)",
        description=(
            "Open RUN_DIR/run.rrd (3D tracks over the grid, the uncertainty map over time, "
            "planned waypoints, lost-aircraft markers) in the rerun viewer when a display is "
            "available (and --no-spawn is not given); otherwise print the command that opens "
            "it: rerun RUN_DIR/run.rrd, or python -m rerun RUN_DIR/run.rrd when rerun is not "
            "on PATH. RUN_DIR may also be the .rrd file itself."
        ),
        add_arguments=add_view,
        run=cmd_view,
        examples=("uavsearch view runs/quickstart-7",),
    ),
    Command(
        name="export",
        help="write a flown run's mission/ folder: QGC .plan, WPL, KML, GeoJSON, Tacview ACMI",
        description=(
            "From a flown run folder's scenario, summary and track tables, write "
            "RUN_FOLDER/mission/: uav_<id>.plan (QGroundControl plan: one MAV_CMD_NAV_WAYPOINT "
            "per planned cell, area-plus-margin and keep-outs as geofence polygons), "
            "uav_<id>.waypoints (MAVLink WPL 110), mission.kml and mission.geojson (area, "
            "keep-outs, planned and flown 3D tracks, lost aircraft) and tracks.acmi (Tacview "
            "ACMI 2.2). Every flown run writes the same folder itself."
        ),
        add_arguments=add_export,
        run=cmd_export,
        examples=("uavsearch export runs/place-flight-3",),
    ),
]
"""Every sub-command, in the order ``--help`` lists them. Add new commands here."""


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with one sub-parser per registered command."""
    parser = argparse.ArgumentParser(
        prog="uavsearch",
        description=textwrap.fill(
            "Multi-UAV cooperative search (Yang, Minai and Polycarpou 2007): run scenarios, "
            "compute bounds. Run 'uavsearch COMMAND --help' for a command's options.",
            88,
        ),
        epilog="examples:\n  " + "\n  ".join(c.examples[0] for c in COMMANDS if c.examples)
        + "\n\n" + ERRORS_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--debug", action="store_true", help=DEBUG_HELP)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in COMMANDS:
        examples = command.examples
        epilog = "examples:\n  " + "\n  ".join(examples) if examples else None
        p = sub.add_parser(
            command.name,
            help=command.help,
            description=textwrap.fill(command.description, 88),
            epilog=epilog,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        command.add_arguments(p)
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=DEBUG_HELP)
        p.set_defaults(_run=command.run)
    return parser


DEBUG_HELP = f"show the full traceback of an error instead of one line (or set {DEBUG_ENV}=1)"
"""Help of ``--debug``, accepted before or after the command."""

ERRORS_HELP = textwrap.fill(
    "errors: one line on stderr, 'error: <what failed> (<where the finished steps are>)'; "
    "exit status 2 for bad input (scenario, arguments, or an output folder that holds another "
    "run, is locked by a running one, or cannot be written), 1 for a run that failed (its run "
    "folder keeps the finished steps and summary.json status \"failed\" with the error) or for "
    "an experiment or benchmark some of whose runs failed (the others done, the tables "
    "written), 130 for Ctrl-C and 143 for SIGTERM (the finished steps kept, status "
    "\"interrupted\"). "
    f"--debug or {DEBUG_ENV}=1 re-raises with the full traceback.",
    88,
)
"""The top-level help's paragraph on errors and exit statuses."""


def debugging(args: argparse.Namespace) -> bool:
    """Whether errors should re-raise with their traceback (``--debug`` or ``UAVSEARCH_DEBUG``)."""
    return bool(getattr(args, "debug", False)) or os.environ.get(DEBUG_ENV, "") not in ("", "0")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``uavsearch`` console script; return the exit status."""
    from bridge.process import StopHandler

    args = build_parser().parse_args(argv)
    stop = StopHandler()  # SIGTERM stops as Ctrl-C does; a second signal cannot cut it short
    try:
        with stop:
            status: int = args._run(args)
    except BrokenPipeError:  # output piped into e.g. `head`, which closed it: not an error
        sys.stdout = open(os.devnull, "w")  # the Python docs recipe for a closed pipe
        return 0
    except KeyboardInterrupt:  # Ctrl-C outside a run (a run reports its own folder)
        if debugging(args):
            raise
        print("interrupted", file=sys.stderr)
        return stopped_status(stop.signum)
    except Exception as err:
        if debugging(args):
            raise
        if isinstance(err, ScenarioError):
            print(f"error: {err}", file=sys.stderr)
            return EXIT_USAGE
        if isinstance(err, RunFailed):
            print(f"error: {err}", file=sys.stderr)
        else:
            print(f"error: {type(err).__name__}: {err} (rerun with --debug for the traceback)",
                  file=sys.stderr)
        return EXIT_FAILED
    return status


if __name__ == "__main__":
    sys.exit(main())
