"""What ``uavsearch validate`` runs.

Its arguments are in :mod:`bridge.cli.commands.validate`, its text in
:mod:`bridge.cli.validate_text`. Heavy modules (JSBSim, CasADi) are imported inside the
command function, so ``uavsearch --help`` stays fast.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from typing import TYPE_CHECKING

from bridge.config.scenario import Scenario, load_scenario

if TYPE_CHECKING:
    from bridge.loop.preflight import FlightProfile
    from bridge.validation.flown_routes import FlyCheck
def cmd_validate(args: argparse.Namespace) -> int:
    """Print whether every planner turn is flyable (and fly them with --fly); 1 if not."""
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
