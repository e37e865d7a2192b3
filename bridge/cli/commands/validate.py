"""``uavsearch validate``: check before flight that every turn the planner may order is flyable.

This module holds the command's arguments; the checks and their report are
:func:`bridge.cli.flight.cmd_validate`'s.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from bridge.cli.commands.command import Command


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
    """Run ``uavsearch validate`` (:func:`bridge.cli.flight.cmd_validate`)."""
    from bridge.cli.flight import cmd_validate

    return cmd_validate(args)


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
