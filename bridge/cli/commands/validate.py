"""``uavsearch validate``: check before flight that every turn the planner may order is flyable.

The command's arguments and what it runs; its text is :mod:`bridge.cli.validate_text`'s, the
checks are :mod:`bridge.validation`'s. Heavy modules (JSBSim, CasADi) are imported inside the
command, so ``uavsearch --help`` stays fast.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from bridge.cli.commands.command import Command
from bridge.config.scenario import Scenario, load_scenario

if TYPE_CHECKING:
    from bridge.loop.preflight import FlightProfile
    from bridge.validation.flown_routes import FlyCheck


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``uavsearch validate``."""
    parser.add_argument("scenario", type=Path, help="scenario file with a [flight] section")
    parser.add_argument(
        "--fly", action="store_true",
        help="also fly a route of the worst turns and report the realised figures",
    )
    parser.add_argument(
        "--missions", type=_missions, default=0, metavar="N",
        help=f"with --fly (implied), also fly N whole missions of the scenario at other seeds "
        f"(0..{MAX_MISSIONS}, default 0): a sample of what the full closed loop does, each "
        "costing a run's flight; their figures count with the routes'",
    )
    parser.add_argument(
        "--json", action="store_true",
        help="print the report as JSON (flown figures under the keys of a flown summary's "
        "flight.envelope and flight.cross_track_m)",
    )


MAX_MISSIONS = 64
"""Most whole missions ``validate --missions`` flies."""


def _missions(text: str) -> int:
    """Parse ``--missions``: an integer 0..:data:`MAX_MISSIONS`."""
    try:
        n = int(text)
    except ValueError:
        n = -1
    if not 0 <= n <= MAX_MISSIONS:
        raise argparse.ArgumentTypeError(f"expected an integer 0..{MAX_MISSIONS}, got {text!r}")
    return n


def run(args: argparse.Namespace) -> int:
    """Run ``uavsearch validate``: print whether every planner turn is flyable; 1 if not."""
    from bridge.cli.validate_text import report_lines
    from bridge.loop.preflight import preflight
    from bridge.validation.remedies import remedies
    from bridge.validation.report import flyable_as_configured, validate_report
    from bridge.validation.turn_geometry import check_scenario, flight_to_validate

    scenario = load_scenario(args.scenario)
    spec = flight_to_validate(scenario)
    profile = preflight(scenario, source=str(args.scenario))
    checks = check_scenario(scenario, profile)
    flown = _fly_validation(args, scenario, profile) if args.fly or args.missions else None
    fixes = [] if flown is None else remedies(scenario, profile, flown)
    ok = flyable_as_configured(checks, flown)
    if args.json:
        print(json.dumps(validate_report(spec, profile, checks, flown,
                                         [dataclasses.asdict(f) for f in fixes]), indent=2))
    else:
        print("\n".join(report_lines(scenario, profile, checks, flown, fixes, args.missions, ok)))
    return 0 if ok else 1


def _fly_validation(
    args: argparse.Namespace, scenario: Scenario, profile: FlightProfile
) -> list[FlyCheck]:
    """Fly ``validate --fly``'s routes and ``--missions`` whole missions, with progress bars."""
    from tqdm import tqdm

    from bridge.validation.flown_routes import fly_check
    from bridge.validation.whole_missions import mission_flights

    quiet = not sys.stderr.isatty()  # bars for a person watching, not for logs or pipes
    extra = None
    if args.missions:
        with tqdm(total=args.missions, unit="mission", desc="missions", disable=quiet) as bar:
            extra = mission_flights(scenario, profile, args.missions,
                                    progress=lambda k: bar.update(1))
    with tqdm(unit="route", desc="routes", disable=quiet) as bar:

        def step(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        return fly_check(scenario, profile, extra=extra, progress=step)


COMMAND = Command(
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
    add_arguments=add_arguments,
    run=run,
    examples=(
        "uavsearch validate scenarios/quickstart.toml",
        "uavsearch validate scenarios/flight-mixed.toml --fly",
    ),
)
"""``uavsearch validate``."""
