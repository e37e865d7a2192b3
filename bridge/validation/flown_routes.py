"""Before a flight: can every turn the planner may order be flown at this cell, speed and bank.

:func:`check_scenario` answers from geometry (docs/model/flight.md, "Validation"): at the
nominal airspeed ``V`` and the bank the trajectory generator plans references to
(:func:`flight.schedule.planning_bank_rad`: ``bank_share`` of the usable bank, the rest
left to the autopilot), a coordinated turn has radius ``R = V**2 / (g tan(bank))``; one
45-degree turn per cell is flyable when each cell edge holds the two tangent lengths
``R tan(22.5 deg)`` (straight edges flown at ``V``, diagonal edges at ``sqrt(2) V``), and the
smallest such cell is reported (:func:`flight.schedule.smallest_cell`). Both read the models as
:func:`bridge.loop.preflight.preflight` measured them.

:func:`fly_check` then flies it: one aircraft of each model flies the worst manoeuvre
sequences the planner can order (:func:`manoeuvres`: the geometric families of
:mod:`bridge.validation.manoeuvres` -- start, edge, reversal, approach, open routes and random
walks -- and the windows mined from the planner's own grid searches of the scenario at other
seeds, :mod:`bridge.validation.mined_routes`) through the same generator and autopilot as a
mission, and reports the realised maximum bank, load factor, turn rate, minimum airspeed margin
over stall, cross-track error against the reference, and the share of cell visits flown, against
the limits (the realised bank against the full usable bank).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from bridge.config.flight import FlightSpec
from bridge.config.scenario import Scenario, ScenarioError
from bridge.frames import GridFrame
from bridge.loop.preflight import FlightProfile, ModelProfile, preflight
from bridge.loop.setup import FlightSetup, flight_setup, keep_in_box
from bridge.loop.waypoints import waypoint_centres
from bridge.validation.manoeuvres import (
    Manoeuvre,
    approach_routes,
    edge_area,
    edge_routes,
    open_area,
    open_routes,
    start_routes,
)
from bridge.validation.mined_routes import mined_routes
from flight.envelope import G0, SUPPORTED_MODELS, turn_radius
from flight.fleet import StepOrder, VehicleSetup, VehicleStack
from flight.reference import TimedWaypoints
from flight.schedule import DIAGONAL, STALL_MARGIN, schedule_lag, smallest_cell
from planner.viability import Area


@dataclass(frozen=True)
class ModelCheck:
    """Geometric flyability of one model (SI units; degrees where named).

    ``bank_deg``: the planning bank the turn radii and cells are sized for;
    ``usable_bank_deg``: the envelope's usable bank (the realised-bank limit).
    ``airspeed_mps`` and ``diagonal_airspeed_mps`` are the step ground speeds (the airspeeds in
    still air); in a steady ``wind_mps`` a step flown downwind takes that much less airspeed and
    one flown upwind that much more, and both must stay in ``[v_low_mps, v_max_mps]``.
    """

    model: str
    airspeed_mps: float
    diagonal_airspeed_mps: float
    v_low_mps: float
    v_max_mps: float
    bank_deg: float
    usable_bank_deg: float
    turn_radius_m: float
    turn_radius_diagonal_m: float
    turn_cell_m: float
    schedule_lag_m: float
    box_m: float
    min_cell_m: float
    cell_m: float
    wind_mps: float = 0.0
    tested: bool = True

    @property
    def flyable(self) -> bool:
        """Whether the cell holds the turns and both step speeds lie in the envelope."""
        return (
            self.cell_m >= max(self.turn_cell_m, 2.0 * self.schedule_lag_m * self.cell_m
                               / (2.0 * self.box_m)) - 1e-6
            and self.airspeed_mps - self.wind_mps >= self.v_low_mps - 1e-9
            and self.diagonal_airspeed_mps + self.wind_mps <= self.v_max_mps + 1e-9
        )


def flight_to_validate(scenario: Scenario) -> FlightSpec:
    """Return ``scenario.flight``; a scenario without one is refused (ScenarioError)."""
    if scenario.flight is None:
        raise ScenarioError(
            f"{scenario.name}: no [flight] section to validate; expected a scenario with one "
            "(validate checks that the aircraft can fly the planner's turns; grid-only runs "
            "need no check)"
        )
    return scenario.flight


def check_scenario(scenario: Scenario, profile: FlightProfile | None = None) -> list[ModelCheck]:
    """Geometric check of every model in ``scenario.flight`` with its pre-flight ``profile``.

    Without a ``profile`` :func:`preflight` runs here (ScenarioError without ``[flight]``).
    """
    spec = flight_to_validate(scenario)
    profile = preflight(scenario) if profile is None else profile
    v = profile.airspeed_mps
    out = []
    for model in spec.model_names:
        m = profile.of(model)
        env, bank = m.envelope, m.planning_bank_rad
        out.append(ModelCheck(
            model=model, airspeed_mps=v, diagonal_airspeed_mps=DIAGONAL * v,
            v_low_mps=env.v_min_mps * (1.0 + STALL_MARGIN), v_max_mps=env.v_max_mps,
            bank_deg=math.degrees(bank), usable_bank_deg=math.degrees(env.usable_bank_rad),
            turn_radius_m=turn_radius(v, bank),
            turn_radius_diagonal_m=turn_radius(DIAGONAL * v, bank),
            turn_cell_m=smallest_cell(v, bank), schedule_lag_m=schedule_lag(v),
            box_m=float(spec.tolerance_share) * 0.5 * float(spec.cell_size_m),
            min_cell_m=m.smallest_cell_m, cell_m=float(spec.cell_size_m),
            wind_mps=profile.wind_mps,
            tested=tested_in_flight(model, spec),
        ))
    return out


@dataclass(frozen=True)
class RouteFlight:
    """Realised figures of one manoeuvre flown (SI units; degrees where named).

    ``visits``/``in_box``: scheduled cells flown (the cell under the aircraft at the step's
    end) and inside their waypoint box, of ``steps``; ``lost``: why and when, or None;
    ``lost_reasons``: each loss's reason (``LOST_REASONS``); ``lost_at_s``: when the first was
    (None if not lost); ``lost_straight``: lost before the route's first
    turn; ``max_altitude_error_m``: the largest distance from the layer's altitude flown.
    """

    name: str
    family: str
    steps: int
    max_bank_deg: float
    max_load_factor: float
    max_turn_rate_deg_s: float
    min_airspeed_margin_mps: float
    cross_track_p95_m: float
    cross_track_max_m: float
    visits: int
    in_box: int
    fallbacks: int
    lost: str | None
    max_altitude_error_m: float = 0.0
    lost_reasons: tuple[str, ...] = ()
    lost_at_s: float | None = None
    lost_straight: bool = False


@dataclass(frozen=True)
class FlyCheck:
    """Worst realised figures of one model over its manoeuvres (SI units; degrees where named).

    ``visits_flown``/``in_box``: shares over every scheduled visit of every route (as a
    mission's); ``worst``: for each figure, the route that gave it; ``routes``: every route;
    ``max_altitude_error_m``: the largest distance from a layer's altitude on any route.
    """

    model: str
    steps: int
    max_bank_deg: float
    bank_limit_deg: float
    max_load_factor: float
    load_factor_limit: float
    max_turn_rate_deg_s: float
    turn_rate_limit_deg_s: float
    min_airspeed_margin_mps: float
    stall_mps: float
    cross_track_p95_m: float
    cross_track_max_m: float
    visits_flown: float
    in_box: float
    fallbacks: int
    lost: str | None
    worst: dict[str, str]
    routes: tuple[RouteFlight, ...]
    max_altitude_error_m: float = 0.0

    @property
    def within_limits(self) -> bool:
        """Whether the aircraft stayed up, every visit was flown, and the figures held.

        Held: load factor within its limit, airspeed above stall, bank at most 5 % over the
        usable bank. The turn rate is reported beside its limit but not judged here.
        """
        return (
            self.lost is None
            and self.max_bank_deg <= self.bank_limit_deg * 1.05
            and self.max_load_factor <= self.load_factor_limit
            and self.min_airspeed_margin_mps > 0.0
            and self.visits_flown >= 1.0
        )


def manoeuvres(scenario: Scenario) -> list[tuple[Manoeuvre, Area]]:
    """Return the routes ``fly_check`` flies, each with its area (walks seeded by the scenario)."""
    area = scenario.grid
    rng = np.random.default_rng(scenario.seed)
    edge, free = edge_area(area), open_area(area.margin)
    return ([(r, area) for r in start_routes(area, scenario.start_states)]
            + [(r, edge) for r in edge_routes(edge, WALKS, rng)]
            + [(r, edge) for r in approach_routes(edge)]
            + [(r, area) for r in mined_routes(scenario)]
            + [(r, free) for r in open_routes(free)])


WALKS = 4
"""Random walks among the routes (the planner's mix of moves)."""


def fly_check(
    scenario: Scenario, profile: FlightProfile | None = None,
    routes: list[tuple[Manoeuvre, Area]] | None = None,
    extra: dict[str, list[RouteFlight]] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[FlyCheck]:
    """Fly the worst manoeuvres (:func:`manoeuvres`) once per model of ``scenario.flight``.

    Each route flies as a mission step does: its cells' waypoints pulled in margin cells
    (:func:`bridge.loop.waypoints.waypoint_centres`), the mission's box, plan-ahead, keep-in
    box, generator settings, nominal speed, wind and turbulence. ``profile``: the scenario's
    pre-flight profile (run here if not given); ``routes``: a subset of :func:`manoeuvres`;
    ``extra``: flights flown elsewhere, per model, counted with the routes (the whole missions
    of :mod:`bridge.validation.whole_missions`); ``progress``: called with (routes flown, routes
    in all) after each route.
    """
    spec = flight_to_validate(scenario)
    profile = preflight(scenario) if profile is None else profile
    setup = flight_setup(scenario, profile, workers=1)
    routes = manoeuvres(scenario) if routes is None else routes
    horizon = scenario.strategy.plan_ahead + 1
    out = []
    total, done = len(routes) * len(spec.model_names), 0
    for model in spec.model_names:
        m = profile.of(model)
        env = m.envelope
        flights = []
        for route, area in routes:
            flights.append(fly_route(setup, m, route, dataclasses.replace(setup.frame, area=area),
                                     horizon))
            done += 1
            if progress is not None:
                progress(done, total)
        flights += (extra or {}).get(model, [])
        steps = sum(f.steps for f in flights)
        figures = {
            "max_bank_deg": max, "max_load_factor": max, "max_turn_rate_deg_s": max,
            "min_airspeed_margin_mps": min, "cross_track_p95_m": max, "cross_track_max_m": max,
            "max_altitude_error_m": max,
        }
        worst = {k: _worst_route(flights, k, fn) for k, fn in figures.items()}
        value = {k: float(getattr(next(f for f in flights if f.name == name), k))
                 if name else math.nan for k, name in worst.items()}
        lost = [f"{f.name}: {f.lost}" for f in flights if f.lost]
        out.append(FlyCheck(
            model=model, steps=steps,
            max_bank_deg=value["max_bank_deg"],
            bank_limit_deg=math.degrees(env.usable_bank_rad),
            max_load_factor=value["max_load_factor"], load_factor_limit=env.load_factor_max,
            max_turn_rate_deg_s=value["max_turn_rate_deg_s"],
            turn_rate_limit_deg_s=math.degrees(G0 * math.tan(env.usable_bank_rad) / env.v_min_mps),
            min_airspeed_margin_mps=value["min_airspeed_margin_mps"], stall_mps=env.v_min_mps,
            cross_track_p95_m=value["cross_track_p95_m"],
            cross_track_max_m=value["cross_track_max_m"],
            visits_flown=sum(f.visits for f in flights) / max(steps, 1),
            in_box=sum(f.in_box for f in flights) / max(steps, 1),
            fallbacks=sum(f.fallbacks for f in flights), lost="; ".join(lost) or None,
            worst=worst, routes=tuple(flights),
            max_altitude_error_m=value["max_altitude_error_m"],
        ))
    return out


def _worst_route(flights: list[RouteFlight], key: str, fn: Any) -> str:
    """Name of the route with the worst finite ``key`` (``fn``: max or min), "" if none."""
    finite = [f for f in flights if math.isfinite(getattr(f, key))]
    return fn(finite, key=lambda f: getattr(f, key)).name if finite else ""


def fly_route(
    setup: FlightSetup, model: ModelProfile, route: Manoeuvre, frame: GridFrame, horizon: int
) -> RouteFlight:
    """Fly ``route`` in ``frame`` as a mission's vehicle in its layer flies its scheduled cells.

    Step ``k`` orders the waypoints of states ``k+1 .. k+horizon`` (the mission's plan-ahead
    plus one), so only the steps with a full horizon are flown.
    """
    dt, tol = setup.dt_step_s, setup.tolerance_m
    e, n = waypoint_centres(frame, route.x, route.y)
    ce, cn = frame.cell_centre(route.x, route.y)
    wps = np.stack([e, n], 1)
    times = dt * np.arange(route.x.size, dtype=np.float64)
    up = float(frame.layer_altitude(route.layer))
    stack = VehicleStack(VehicleSetup(
        vehicle_id=0, model=model.model, aircraft_dir=setup.aircraft_dir,
        envelope=model.envelope, origin=(frame.origin_lat_deg, frame.origin_lon_deg,
                                         frame.origin_alt_m),
        start=(float(ce[0]), float(cn[0]), up),
        heading_rad=float(frame.course_of_heading(route.o[0])),
        airspeed_mps=setup.airspeed_mps, trim_range=model.trim_range,
        authority=model.authority, trajectory=setup.trajectory, wind=setup.wind,
        keep_in=keep_in_box(frame),
    ))
    reports: list[dict[str, float]] = []
    visits = boxes = fallbacks = steps = 0
    lost = None
    lost_at: float | None = None
    lost_straight = False
    reasons: tuple[str, ...] = ()
    altitude_error = 0.0
    for k in range(route.steps - horizon + 1):
        sel = slice(k + 1, k + 1 + horizon)
        r = stack.step(StepOrder(0, TimedWaypoints(wps[sel], times[sel], np.full(horizon, tol)),
                                 times[k + 1], up))
        steps += 1
        fallbacks += int(r.fallback)
        if r.report:
            reports.append(r.report)
        if r.lost is not None:
            lost = f"{r.lost[0]} at {r.lost[1]:.1f} s"
            lost_at, lost_straight = float(r.lost[1]), bool(np.all(route.o[: k + 2] == route.o[0]))
            reasons = (r.lost[0],)
            break
        if r.flown["up"].size:
            altitude_error = max(altitude_error, float(np.max(np.abs(r.flown["up"] - up))))
        fe, fn = float(r.flown["east"][-1]), float(r.flown["north"][-1])
        cx, cy = frame.cell_of(fe, fn)
        visits += int(cx == route.x[k + 1] and cy == route.y[k + 1])
        boxes += int(max(abs(fe - ce[k + 1]), abs(fn - cn[k + 1])) <= tol)
    return RouteFlight(
        name=route.name, family=route.family, steps=steps, **report_figures(reports),
        visits=visits, in_box=boxes, fallbacks=fallbacks, lost=lost,
        max_altitude_error_m=altitude_error, lost_at_s=lost_at, lost_straight=lost_straight,
        lost_reasons=reasons,
    )


def validate_report(
    spec: FlightSpec, profile: FlightProfile, checks: list[ModelCheck],
    flown: list[FlyCheck] | None, remedies: list[dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """Build the validate report as JSON-ready data, flown figures under a flown summary's keys.

    ``flight.envelope.realised`` / ``flight.envelope.limits``, ``flight.cross_track_m``
    (``worst_p95``, ``worst_max``) and ``flight.visit_share_flown`` hold the worst over the
    models and manoeuvres flown, as in a flown run's ``summary.json``, so the two compare key
    by key; ``models`` holds each model's figures and routes; ``remedies``: what to change.
    """
    out: dict[str, Any] = {
        "cell_size_m": float(spec.cell_size_m), "dt_step_s": profile.dt_step_s,
        "airspeed_mps": profile.airspeed_mps, "wind_mps": profile.wind_mps,
        "layer_spacing_m": float(spec.layer_spacing_m),
        "min_separation_m": float(spec.min_separation_m),
        "smallest_cell_m": max(c.min_cell_m for c in checks),
        "flyable": all(c.flyable for c in checks),
        "models": {c.model: {"min_cell_m": c.min_cell_m, "flyable": c.flyable,
                             "planning_bank_deg": c.bank_deg} for c in checks},
    }
    if flown is None:
        return out
    for c in flown:
        out["models"][c.model]["flown"] = dataclasses.asdict(c)
    out["flight"] = {
        "envelope": {
            "realised": {
                "max_bank_deg": max(c.max_bank_deg for c in flown),
                "max_load_factor": max(c.max_load_factor for c in flown),
                "max_turn_rate_deg_s": max(c.max_turn_rate_deg_s for c in flown),
                "min_airspeed_margin_mps": min(c.min_airspeed_margin_mps for c in flown),
            },
            "limits": {
                "bank_deg": min(c.bank_limit_deg for c in flown),
                "load_factor": min(c.load_factor_limit for c in flown),
                "stall_mps": min(profile.of(c.model).envelope.v_min_mps for c in flown),
            },
        },
        "cross_track_m": {"worst_p95": max(c.cross_track_p95_m for c in flown),
                          "worst_max": max(c.cross_track_max_m for c in flown)},
        "altitude_error_m": {"worst_max": max(c.max_altitude_error_m for c in flown)},
        "vertical_room_m": vertical_room(spec, flown),
        "visit_share_flown": min(c.visits_flown for c in flown),
        "visit_share_in_box": min(c.in_box for c in flown),
        "fallbacks": {"fallbacks": sum(c.fallbacks for c in flown)},
        "lost": [{"model": c.model, "reason": c.lost} for c in flown if c.lost],
        "within_limits": all(c.within_limits for c in flown),
        "worst_routes": {c.model: c.worst for c in flown},
    }
    out["remedies"] = remedies or []
    return out


def vertical_room(spec: FlightSpec, flown: list[FlyCheck]) -> float:
    """Least vertical distance between adjacent layers if both fly their worst altitude error.

    Aircraft in adjacent layers can pass right over one another (the layers are the paper's
    only separation), so this is what is left of ``layer_spacing_m`` when one flies its worst
    error up and the other down; below ``min_separation_m`` their passes may breach it.
    """
    return float(spec.layer_spacing_m) - 2.0 * max(c.max_altitude_error_m for c in flown)


def _worst(reports: list[dict[str, float]], key: str, fn: Any) -> float:
    vals = [r[key] for r in reports if key in r and math.isfinite(r[key])]
    return float(fn(vals)) if vals else float("nan")


def report_figures(reports: list[dict[str, float]]) -> dict[str, float]:
    """Take the worst of step reports: a :class:`RouteFlight`'s envelope and cross-track figures."""
    return {
        "max_bank_deg": math.degrees(_worst(reports, "max_bank_rad", max)),
        "max_load_factor": _worst(reports, "max_load_factor", max),
        "max_turn_rate_deg_s": math.degrees(_worst(reports, "max_turn_rate_rad_s", max)),
        "min_airspeed_margin_mps": _worst(reports, "min_airspeed_margin_mps", min),
        "cross_track_p95_m": _worst(reports, "cross_track_p95_m", max),
        "cross_track_max_m": _worst(reports, "cross_track_max_m", max),
    }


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


def tested_in_flight(model: str, spec: FlightSpec) -> bool:
    """Whether ``model`` flies on tuned limits and gains (a bundled one of ``SUPPORTED_MODELS``)."""
    return model in SUPPORTED_MODELS and spec.aircraft_dir is None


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
