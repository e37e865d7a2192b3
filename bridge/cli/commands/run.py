"""``uavsearch run``: run a scenario (grid-only, or flown when it has ``[flight]``) into a folder.

A run that fails part way raises :class:`RunFailed` (:func:`run_failure` says what failed and
where the finished steps are); Ctrl-C and SIGTERM keep the finished steps
(:func:`~bridge.cli.messages.stopped_line`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from bridge.cli.commands.command import Command
from bridge.cli.exits import stopped_status
from bridge.cli.messages import place_lines, result_lines, stopped_line
from bridge.config.scenario import InputError, Scenario, load_scenario
from bridge.outputs.folder_lock import Claim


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


def add_arguments(parser: argparse.ArgumentParser) -> None:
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


def run(args: argparse.Namespace) -> int:
    """Run a scenario (flown when it has ``[flight]``), write its run folder, say where."""
    from bridge.outputs.folder_lock import claim_folder
    from bridge.process import stop_signal
    from bridge.runners.grid import default_run_dir, run_grid

    if args.address is not None and args.executor != "ray":
        raise InputError(f"--address {args.address}: only used with --executor ray")
    scenario = load_scenario(args.scenario, seed=args.seed, steps=args.steps)
    if args.executor == "ray" and scenario.flight is None:
        raise InputError(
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
            if scenario.flight is not None:  # a [flight] section: fly it
                return run_flown(args, scenario, claim)
            result = run_grid(scenario, claim, progress=not args.quiet,
                              plots=not args.no_plots)
        except KeyboardInterrupt:
            print(stopped_line(out), file=sys.stderr)
            return stopped_status(stop_signal())
        except InputError:
            raise
        except Exception as err:  # the run folder says "failed"; say so in one line
            raise run_failure(err, out) from err
    s = result.summary
    print("\n".join(result_lines(out, s)))
    for line in place_lines(s):
        print(line)
    return 0


def run_flown(args: argparse.Namespace, scenario: Scenario, claim: Claim) -> int:
    """Fly a scenario that has ``[flight]`` into the claimed run folder; print what it wrote."""
    from bridge.loop.preflight import preflight
    from bridge.outputs.flight_files import FLIGHT_FILES
    from bridge.process import stop_signal
    from bridge.runners.flown import run_flight

    out = claim.path
    profile = preflight(scenario, source=str(args.scenario))
    try:
        result = run_flight(
            scenario, claim, progress=not args.quiet, plots=not args.no_plots,
            workers=getattr(args, "workers", None), executor=getattr(args, "executor", "local"),
            address=getattr(args, "address", None), profile=profile,
        )
    except KeyboardInterrupt:
        print(stopped_line(out), file=sys.stderr)
        return stopped_status(stop_signal())
    s = result.summary
    f = s["flight"]
    print("\n".join(result_lines(out, s, who="aircraft")))
    lost = "; ".join(f"{x['vehicle_id']}: {x['reason']} at {x['time_s']:.0f} s" for x in f["lost"])
    print(
        f"scheduled cell visits flown {100 * f['visit_share_flown']:.2f} % "
        f"({f['scheduled_visits']} visits); fallbacks {f['fallbacks']['fallbacks']} of "
        f"{f['fallbacks']['solves']} solves; steps to 98 % flown {f['steps_to_98_flown']} vs "
        f"grid-only {f['steps_to_98_grid_only']}; lost: {lost or 'none'}"
    )
    for line in place_lines(s):
        print(line)
    print(f"mission exports (QGC .plan, WPL, KML, GeoJSON, ACMI): {out / 'mission'}")
    print(f"3D tracks: {out / FLIGHT_FILES['tracks_png']}; recording: uavsearch view {out}")
    return 0


COMMAND = Command(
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
    add_arguments=add_arguments,
    run=run,
    examples=(
        "uavsearch run scenarios/paper-greedy.toml",
        "uavsearch run scenarios/paper-cooperative.toml --seed 3 --out runs/coop-3",
        "uavsearch run scenarios/losses.toml --steps 100 --no-plots",
        "uavsearch run scenarios/quickstart.toml          # flown: three c172x",
        "uavsearch run scenarios/scale-100.toml --steps 10 --workers 2 --executor ray",
    ),
)
"""``uavsearch run``."""
