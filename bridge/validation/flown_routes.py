"""Fly the worst manoeuvres the planner can order, one aircraft of each model: ``validate --fly``.

:func:`fly_check` flies the routes of :func:`manoeuvres` (the geometric families of
:mod:`bridge.validation.manoeuvres` -- start, edge, reversal, approach, open routes and random
walks -- and the windows mined from the planner's own grid searches of the scenario at other
seeds, :mod:`bridge.validation.mined_routes`) through the same generator and autopilot as a
mission (docs/model/flight.md, "Validation"), and reports the realised maximum bank, load
factor, turn rate, minimum airspeed margin over stall, cross-track error against the
reference, and the share of cell visits flown, against the limits (the realised bank against
the full usable bank).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from bridge.config.scenario import Scenario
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
from bridge.validation.turn_geometry import flight_to_validate
from flight.envelope import G0, Envelope
from flight.reference import TimedWaypoints
from flight.vehicle import StepOrder, VehicleSetup, VehicleStack
from planner.viability import Area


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
        flights = []
        for route, area in routes:
            flights.append(fly_route(setup, m, route, dataclasses.replace(setup.frame, area=area),
                                     horizon))
            done += 1
            if progress is not None:
                progress(done, total)
        flights += (extra or {}).get(model, [])
        out.append(model_check(model, m.envelope, flights))
    return out


FIGURES: dict[str, Any] = {
    "max_bank_deg": max, "max_load_factor": max, "max_turn_rate_deg_s": max,
    "min_airspeed_margin_mps": min, "cross_track_p95_m": max, "cross_track_max_m": max,
    "max_altitude_error_m": max,
}
"""The figures a :class:`FlyCheck` takes the worst of over its routes, with max or min."""


def model_check(model: str, env: Envelope, flights: list[RouteFlight]) -> FlyCheck:
    """Gather one model's ``flights`` into its :class:`FlyCheck`: the worst figures, the limits."""
    steps = sum(f.steps for f in flights)
    worst = {k: _worst_route(flights, k, fn) for k, fn in FIGURES.items()}
    value = {k: float(getattr(next(f for f in flights if f.name == name), k))
             if name else math.nan for k, name in worst.items()}
    lost = [f"{f.name}: {f.lost}" for f in flights if f.lost]
    return FlyCheck(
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
    )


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
    stack = _route_stack(setup, model, frame, (float(ce[0]), float(cn[0]), up),
                         float(frame.course_of_heading(route.o[0])))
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


def _route_stack(
    setup: FlightSetup, model: ModelProfile, frame: GridFrame,
    start: tuple[float, float, float], heading_rad: float,
) -> VehicleStack:
    """Set up one aircraft of ``model`` at ``start`` (east, north, up) as a mission in ``frame``."""
    return VehicleStack(VehicleSetup(
        vehicle_id=0, model=model.model, aircraft_dir=setup.aircraft_dir,
        envelope=model.envelope, origin=(frame.origin_lat_deg, frame.origin_lon_deg,
                                         frame.origin_alt_m),
        start=start, heading_rad=heading_rad,
        airspeed_mps=setup.airspeed_mps, trim_range=model.trim_range,
        authority=model.authority, trajectory=setup.trajectory, wind=setup.wind,
        keep_in=keep_in_box(frame),
    ))


def _worst(reports: list[dict[str, float]], key: str, fn: Any) -> float:
    """Return the worst finite ``key`` of ``reports`` (``fn``: max or min), NaN if none has one."""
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
