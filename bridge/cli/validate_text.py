"""The text ``uavsearch validate`` prints: the geometric and flown tables, remedies, verdict.

:mod:`bridge.validation` returns the checks as data; this module turns them into lines.
"""

from __future__ import annotations

import math

from bridge.build import area_report
from bridge.config.scenario import Scenario
from bridge.loop.preflight import FlightProfile
from bridge.validation.flown_routes import FlyCheck
from bridge.validation.remedies import Remedy
from bridge.validation.turn_geometry import ModelCheck, flight_to_validate
from flight.envelope import SUPPORTED_MODELS


def report_lines(
    scenario: Scenario, profile: FlightProfile, checks: list[ModelCheck],
    flown: list[FlyCheck] | None, fixes: list[Remedy], missions: int, ok: bool,
) -> list[str]:
    """List the text report's lines: the cell, the geometric table, the flown one, the remedies.

    ``missions``: whole missions flown besides the routes; ``ok``: the verdict.
    """
    spec = flight_to_validate(scenario)
    lines = [f"{scenario.name}: cell {spec.cell_size_m:g} m, step {profile.dt_step_s:.2f} s, "
             f"box +-{spec.tolerance_share * spec.cell_size_m / 2:.0f} m",
             format_checks(checks)]
    if (line := area_line(scenario)) is not None:
        lines.append(line)
    if flown is not None:
        lines.append("")
        lines.append("flown: the worst manoeuvres the planner may order (start, edge, reversal, "
                     "approach, open and random-walk routes, and windows of the planner's own "
                     "searches at other seeds)" + (f", and {missions} whole missions at other "
                                                   "seeds" if missions else ""))
        lines.append(format_fly_checks(flown))
    lines.extend(remedy_line(f) for f in fixes)
    lines.append("verdict: " + ("flyable" if ok else "NOT flyable as configured"))
    return lines


def remedy_line(fix: Remedy) -> str:
    """One line on a margin used up: the setting, its value, what to set it to, and why."""
    to = ("fly another model" if fix.setting == "flight.aircraft" else
          "no value tried passes" if fix.suggested is None else f"set {fix.suggested:g}")
    now = f"{fix.current:g}" if isinstance(fix.current, float) else fix.current
    return f"margin used up: {fix.setting} = {now}: {to} ({fix.why})"


def area_line(scenario: Scenario) -> str | None:
    """One line on what a place leaves out (blocked, outside, unreachable cells), or None."""
    report = area_report(scenario)
    if report is None:
        return None
    lost = report["unreachable_cells"]
    return (f"area: {report['cells_of_interest']} of {report['cells']} cells of interest, "
            f"{report.get('blocked_cells', 0)} blocked by keep-outs, "
            f"{report.get('cells_outside_polygon', 0)} mostly outside the polygon; "
            f"{len(lost)} cells of interest unreachable from the starts"
            + (f" (Prop. 1 cannot hold for them): {lost}" if lost else ""))


def format_checks(checks: list[ModelCheck]) -> str:
    """Format the geometric checks as a table, one row per model, and a verdict line."""
    lines = [
        f"{'model':<10} {'V m/s':>6} {'V_diag':>6} {'band m/s':>13} {'bank plan/max':>13} "
        f"{'R m':>5} {'R_diag':>6} {'turn cell':>9} {'lag/box m':>10} {'min cell':>8} "
        f"{'cell':>6}  verdict",
    ]
    for c in checks:
        lines.append(
            f"{c.model:<10} {c.airspeed_mps:6.1f} {c.diagonal_airspeed_mps:6.1f} "
            f"{c.v_low_mps:6.1f}-{c.v_max_mps:<6.1f} {c.bank_deg:6.1f}/{c.usable_bank_deg:<6.1f} "
            f"{c.turn_radius_m:5.0f} "
            f"{c.turn_radius_diagonal_m:6.0f} {c.turn_cell_m:9.0f} "
            f"{c.schedule_lag_m:4.0f}/{c.box_m:<5.0f} {c.min_cell_m:8.0f} {c.cell_m:6.0f}  "
            f"{'flyable' if c.flyable else 'NOT flyable'}"
        )
    wind = max(c.wind_mps for c in checks)
    if wind > 0.0:
        slow = min(c.airspeed_mps for c in checks) - wind
        fast = max(c.diagonal_airspeed_mps for c in checks) + wind
        lines.append(
            f"in the {wind:g} m/s steady wind steps are flown at {slow:.1f} (straight, downwind) "
            f"to {fast:.1f} m/s (diagonal, upwind) through the air"
        )
    worst = max(c.min_cell_m for c in checks)
    lines.append(
        f"smallest flyable cell size for this team: {math.ceil(worst - 1e-6)} m (a 45-degree "
        "turn per cell at the planning bank, and the straight-to-diagonal speed-up lag inside "
        "the waypoint box)"
    )
    if note := untested_note(checks):
        lines.append(note)
    return "\n".join(lines)


def untested_note(checks: list[ModelCheck]) -> str | None:
    """Say which models fly on generic limits and untested autopilot gains, if any."""
    untested = [c.model for c in checks if not c.tested]
    if not untested:
        return None
    return (f"note: {', '.join(untested)} {'is' if len(untested) == 1 else 'are'} not among the "
            f"models tuned and tested in flight ({', '.join(SUPPORTED_MODELS)}): generic limits "
            "(30 deg, 15 deg/s, 2.5 g) and autopilot gains untried on it; these checks are "
            "geometric, `uavsearch validate --fly` flies it")


def lost_summary(check: FlyCheck) -> str | None:
    """One line on the routes ``check`` lost its aircraft on: how many, why, the earliest."""
    lost = [r for r in check.routes if r.lost]
    if not lost:
        return None
    reasons = sorted({why for r in lost for why in r.lost_reasons})
    first = min(lost, key=lambda r: r.lost_at_s or 0.0)
    return (f"lost on {len(lost)} of {len(check.routes)} routes ({', '.join(reasons)}); "
            f"the earliest: {first.name}, {first.lost}"
            + (", before its first turn" if first.lost_straight else ""))


def format_fly_checks(checks: list[FlyCheck]) -> str:
    """Format the flown figures against the limits as a table, one row per model."""
    lines = [
        f"{'model':<10} {'bank deg':>13} {'load factor':>13} {'turn deg/s':>13} "
        f"{'v margin':>8} {'xtrack p95/max m':>17} {'alt err m':>9} {'visits':>7} "
        f"{'in box':>7} {'fb':>3}  result",
    ]
    for c in checks:
        lines.append(
            f"{c.model:<10} {c.max_bank_deg:5.1f} / {c.bank_limit_deg:5.1f} "
            f"{c.max_load_factor:5.2f} / {c.load_factor_limit:5.2f} "
            f"{c.max_turn_rate_deg_s:5.1f} / {c.turn_rate_limit_deg_s:5.1f} "
            f"{c.min_airspeed_margin_mps:8.1f} "
            f"{c.cross_track_p95_m:8.1f}/{c.cross_track_max_m:<8.1f} "
            f"{c.max_altitude_error_m:9.1f} "
            f"{100 * c.visits_flown:6.1f}% {100 * c.in_box:6.1f}% {c.fallbacks:3d}  "
            f"{'within limits' if c.within_limits else 'OUTSIDE LIMITS'}"
            + (f" ({note})" if (note := lost_summary(c)) else "")
        )
        lines.append(
            f"{'':<10} worst: bank {c.worst['max_bank_deg']}, airspeed "
            f"{c.worst['min_airspeed_margin_mps']}, cross-track {c.worst['cross_track_p95_m']} "
            f"({len(c.routes)} routes, {c.steps} steps)"
        )
    return "\n".join(lines)
