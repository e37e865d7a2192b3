"""What to change when ``validate --fly`` finds a margin used up, and by how much.

A margin is used up (:func:`used_up`) when the worst manoeuvre's realised bank comes within
:data:`BANK_ROOM_DEG` of the usable bank (exceeds it), its airspeed falls below the autopilot's
own stall protection (``AutopilotGains.stall_protect`` times the stall speed), its p95
cross-track exceeds :data:`BOX_SHARE` of the waypoint box, a scheduled visit is missed, or (a
team of more than one) adjacent layers flown at the worst altitude error, one up and one down,
come closer than ``flight.min_separation_m`` (:func:`bridge.validation.report.vertical_room`).
Each remedy (:func:`remedies`) names a scenario setting and a value, found by flying every route
that used a margin up again with the setting changed (the cell size by a search upwards, the
margin one cell wider) or computed from the shortfall (airspeed, tolerance share, layer
spacing).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

from bridge.config.scenario import InputError, Scenario, scenario_from_dict
from bridge.loop.preflight import FlightProfile, preflight
from bridge.validation.flown_routes import FlyCheck, RouteFlight, fly_check, manoeuvres
from bridge.validation.turn_geometry import tested_in_flight
from flight.autopilot_gains import AutopilotGains
from flight.envelope import SUPPORTED_MODELS

BANK_ROOM_DEG = 0.0
"""Realised bank closer than this to the usable bank (deg) uses the bank up. The guidance caps
its command at ``bank_share`` (0.95) of the usable bank, so a realised bank between the cap and
the limit is the cap plus the roll loop's overshoot, which the envelope holds; only beyond the
limit has the aircraft left it. (2 degrees, the value before, flagged every c172x point in
5-10 m/s wind once validate flew the harsher mined and approach routes, 450 m cells included,
where every mission flew 100 % of its visits at most 41.8 degrees.)"""

BOX_SHARE = 0.5
"""p95 cross-track above this share of the waypoint box half-width uses the box up."""

CELL_GROWTH = 1.1
"""Factor between the cell sizes the search tries."""

CELL_TRIES = 6
"""Cell sizes tried upwards from the scenario's (up to ``CELL_GROWTH ** CELL_TRIES``)."""


@dataclass(frozen=True)
class Remedy:
    """A setting to change: its dotted scenario key, value now, suggested value and why.

    ``suggested`` is None when no value tried passes (``why`` says what was tried, or, for
    ``flight.aircraft``, why no setting of this model can).
    """

    setting: str
    current: float | str
    suggested: float | None
    why: str


def used_up(check: FlyCheck, box_m: float, layers: tuple[float, float] | None = None
            ) -> list[str]:
    """Name the margins ``check`` uses up: bank, airspeed, cross_track, visits, separation, lost.

    ``layers``: ``(layer_spacing_m, min_separation_m)`` of a team in several layers (None:
    one aircraft, no separation to keep).
    """
    protect = (AutopilotGains.stall_protect - 1.0) * check.stall_mps
    out = []
    if check.max_bank_deg > check.bank_limit_deg - BANK_ROOM_DEG:
        out.append("bank")
    if check.min_airspeed_margin_mps < protect:
        out.append("airspeed")
    if check.lost:
        out.append("lost")
    if check.cross_track_p95_m > BOX_SHARE * box_m:
        out.append("cross_track")
    if check.visits_flown < 1.0:
        out.append("visits")
    if layers is not None and layers[0] - 2.0 * check.max_altitude_error_m < layers[1]:
        out.append("separation")
    return out


def _route_used_up(check: FlyCheck, route: RouteFlight, box_m: float) -> bool:
    """Whether one route of ``check`` uses up any margin of :func:`used_up`."""
    protect = (AutopilotGains.stall_protect - 1.0) * check.stall_mps
    return bool(route.max_bank_deg > check.bank_limit_deg - BANK_ROOM_DEG
                or route.min_airspeed_margin_mps < protect or route.lost
                or route.cross_track_p95_m > BOX_SHARE * box_m or route.visits < route.steps)


def with_settings(scenario: Scenario, settings: dict[str, Any]) -> Scenario:
    """Return ``scenario`` with dotted ``settings`` (``"flight.cell_size_m"``) replaced."""
    data = copy.deepcopy(scenario.dump(mode="python"))
    for dotted, value in settings.items():
        node = data
        *parts, last = dotted.split(".")
        for part in parts:
            node = node[part]
        node[last] = value
    return scenario_from_dict(data, source="remedy")


def _used_up_on(scenario: Scenario, names: set[str]) -> list[str] | None:
    """Margins used up by the routes ``names`` flown in ``scenario``; None if it is refused."""
    try:
        profile = preflight(scenario)
    except InputError:
        return None
    spec = scenario.flight
    if spec is None:
        return None
    routes = [(r, a) for r, a in manoeuvres(scenario) if r.name in names]
    box = float(spec.tolerance_share) * 0.5 * float(spec.cell_size_m)
    out: set[str] = set()
    for c in fly_check(scenario, profile, routes):
        out.update(used_up(c, box))
    return sorted(out)


def remedies(scenario: Scenario, profile: FlightProfile, flown: list[FlyCheck]) -> list[Remedy]:
    """List the settings to change for the margins ``flown`` uses up (empty when none is)."""
    spec = scenario.flight
    if spec is None:
        return []
    cell, share = float(spec.cell_size_m), float(spec.tolerance_share)
    box = share * 0.5 * cell
    layers = ((float(spec.layer_spacing_m), float(spec.min_separation_m))
              if scenario.team.n_vehicles > 1 else None)
    found = {m for c in flown for m in used_up(c, box, layers)}
    if not found:
        return []
    if (straight := _lost_flying_straight(scenario, flown)) is not None:
        return [straight]  # no cell, margin or speed helps an aircraft lost in level flight
    out = []
    if "separation" in found and layers is not None:
        out.append(_spacing_remedy(flown, *layers))
        found.discard("separation")
        if not found:
            return out
    used = [r for c in flown for r in c.routes if _route_used_up(c, r, box)]
    names = {r.name for r in used if r.family != "mission"}  # a mission is not re-flown here
    if not names:
        out.insert(0, Remedy("flight.cell_size_m", cell, None,
                             f"{', '.join(sorted(found))} used up on whole missions only, which "
                             "the remedies do not fly again: try a larger cell with --missions"))
        return out
    out.insert(0, _cell_remedy(scenario, names, cell, found))
    if {"bank", "visits", "cross_track"} & found and any(
            not n.startswith("open") for n in names):
        margin = int(scenario.area.margin)
        left = _used_up_on(with_settings(scenario, {"area.margin": margin + 1}), names)
        ok = left is not None and not ({"bank", "visits", "cross_track"} & set(left))
        out.append(Remedy(
            "area.margin", margin, margin + 1 if ok else None,
            f"the worst turns are at the edges; one more margin cell "
            f"{'leaves room' if ok else 'is not enough'} ("
            f"{'refused' if left is None else ', '.join(left) or 'nothing'} used up)"))
    if "airspeed" in found:
        c = min(flown, key=lambda f: f.min_airspeed_margin_mps)
        need = (AutopilotGains.stall_protect - 1.0) * c.stall_mps - c.min_airspeed_margin_mps
        v = profile.airspeed_mps + max(need, 0.0) + 0.5
        out.append(Remedy(
            "flight.airspeed_mps", profile.airspeed_mps, round(v, 1),
            f"the slowest manoeuvre ({c.worst['min_airspeed_margin_mps']}) flew "
            f"{c.stall_mps + c.min_airspeed_margin_mps:.1f} m/s, below "
            f"{AutopilotGains.stall_protect:g} x stall = "
            f"{AutopilotGains.stall_protect * c.stall_mps:.1f} m/s; raise the nominal speed by "
            f"{max(need, 0.0) + 0.5:.1f} m/s (the cell must then hold its wider turns)"))
    if "cross_track" in found:
        p95 = max(c.cross_track_p95_m for c in flown)
        want = p95 / (BOX_SHARE * 0.5 * cell)
        out.append(Remedy(
            "flight.tolerance_share", share, round(want, 2) if want <= 1.0 else None,
            f"p95 cross-track {p95:.1f} m is over {BOX_SHARE:g} of the {box:.0f} m box"
            + ("" if want <= 1.0 else "; no share up to 1 holds it: change the cell size")))
    return out


def _lost_flying_straight(scenario: Scenario, flown: list[FlyCheck]) -> Remedy | None:
    """Say what to change when a model is lost before any turn of a route (in level flight)."""
    for c in flown:
        straight = [r for r in c.routes if r.lost and r.lost_straight]
        if not straight:
            continue
        first = min(straight, key=lambda r: r.lost_at_s or 0.0)
        untested = scenario.flight is not None and not tested_in_flight(c.model, scenario.flight)
        lost = sum(1 for r in c.routes if r.lost)
        return Remedy(
            "flight.aircraft", c.model, None,
            f"{c.model} was lost flying straight and level ({first.name}: {first.lost}, "
            f"before its first turn; lost on {lost} of {len(c.routes)} routes): no cell size, "
            "margin or airspeed holds an aircraft the tracking autopilot cannot keep level"
            + (f"; {c.model} is not among the models tuned and tested in flight "
               f"({', '.join(SUPPORTED_MODELS)})" if untested else ""))
    return None


def _spacing_remedy(flown: list[FlyCheck], spacing: float, least: float) -> Remedy:
    """Layer spacing that keeps adjacent layers ``least`` apart at the worst altitude error."""
    c = max(flown, key=lambda f: f.max_altitude_error_m)
    err = c.max_altitude_error_m
    want = float(math.ceil(least + 2.0 * err))
    return Remedy(
        "flight.layer_spacing_m", spacing, want,
        f"{c.model} flew up to {err:.1f} m off its layer ({c.worst['max_altitude_error_m']}); "
        f"adjacent layers {spacing:g} m apart, one aircraft that far up and one that far down, "
        f"pass {spacing - 2.0 * err:.1f} m apart, under flight.min_separation_m = {least:g} m; "
        f"{want:g} m layers keep it")


def _cell_remedy(scenario: Scenario, names: set[str], cell: float, found: set[str]) -> Remedy:
    """Search cell sizes upwards for one at which the worst routes use no margin up."""
    tried = []
    for k in range(1, CELL_TRIES + 1):
        size = float(math.ceil(cell * CELL_GROWTH**k))
        left = _used_up_on(with_settings(scenario, {"flight.cell_size_m": size}), names)
        tried.append(f"{size:.0f} m: {'refused' if left is None else ', '.join(left) or 'ok'}")
        if left is not None and not left:
            return Remedy("flight.cell_size_m", cell, size,
                          f"{', '.join(sorted(found))} used up at {cell:.0f} m; flown again: "
                          + "; ".join(tried))
    return Remedy("flight.cell_size_m", cell, None,
                  f"{', '.join(sorted(found))} used up; no cell tried passes: " + "; ".join(tried))
