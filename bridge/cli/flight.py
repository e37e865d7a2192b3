"""What ``uavsearch validate`` runs and prints (its arguments: :mod:`bridge.cli.commands.validate`).

Heavy modules (JSBSim, CasADi) are imported inside the command function, so ``uavsearch --help``
stays fast.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from bridge.config.scenario import Scenario, load_scenario


def area_line(scenario: Scenario) -> str | None:
    """One line on what a place leaves out (blocked, outside, unreachable cells), or None."""
    from bridge.build import area_report

    report = area_report(scenario)
    if report is None:
        return None
    lost = report["unreachable_cells"]
    return (f"area: {report['cells_of_interest']} of {report['cells']} cells of interest, "
            f"{report.get('blocked_cells', 0)} blocked by keep-outs, "
            f"{report.get('cells_outside_polygon', 0)} mostly outside the polygon; "
            f"{len(lost)} cells of interest unreachable from the starts"
            + (f" (Prop. 1 cannot hold for them): {lost}" if lost else ""))


def cmd_validate(args: argparse.Namespace) -> int:
    """Print whether every planner turn is flyable (and fly them with --fly); 1 if not."""
    from bridge.loop.preflight import preflight
    from bridge.loop.remedies import remedies
    from bridge.loop.validate import (
        check_scenario,
        flight_to_validate,
        fly_check,
        format_checks,
        format_fly_checks,
        validate_report,
    )

    scenario = load_scenario(args.scenario)
    spec = flight_to_validate(scenario)
    profile = preflight(scenario, source=str(args.scenario))
    checks = check_scenario(scenario, profile)
    flown = None
    if args.fly or args.missions:
        from tqdm import tqdm

        from bridge.loop.missions import mission_flights

        quiet = not sys.stderr.isatty()  # bars for a person watching, not for logs or pipes
        extra = None
        if args.missions:
            with tqdm(total=args.missions, unit="mission", desc="missions",
                      disable=quiet) as bar:
                extra = mission_flights(scenario, profile, args.missions,
                                        progress=lambda k: bar.update(1))
        with tqdm(unit="route", desc="routes", disable=quiet) as bar:

            def step(done: int, total: int) -> None:
                bar.total = total
                bar.update(done - bar.n)

            flown = fly_check(scenario, profile, extra=extra, progress=step)
    fixes = [] if flown is None else remedies(scenario, profile, flown)
    ok = all(c.flyable for c in checks) and all(c.within_limits for c in flown or [])
    if args.json:
        print(json.dumps(validate_report(spec, profile, checks, flown,
                                         [dataclasses.asdict(f) for f in fixes]), indent=2))
        return 0 if ok else 1
    print(f"{scenario.name}: cell {spec.cell_size_m:g} m, step {profile.dt_step_s:.2f} s, "
          f"box +-{spec.tolerance_share * spec.cell_size_m / 2:.0f} m")
    print(format_checks(checks))
    if (line := area_line(scenario)) is not None:
        print(line)
    if flown is not None:
        print()
        print("flown: the worst manoeuvres the planner may order (start, edge, reversal, "
              "approach, open and random-walk routes, and windows of the planner's own searches "
              "at other seeds)" + (f", and {args.missions} whole missions at other seeds"
                                   if args.missions else ""))
        print(format_fly_checks(flown))
    for f in fixes:
        to = ("fly another model" if f.setting == "flight.aircraft" else
              "no value tried passes" if f.suggested is None else f"set {f.suggested:g}")
        now = f"{f.current:g}" if isinstance(f.current, float) else f.current
        print(f"margin used up: {f.setting} = {now}: {to} ({f.why})")
    print("verdict:", "flyable" if ok else "NOT flyable as configured")
    return 0 if ok else 1
