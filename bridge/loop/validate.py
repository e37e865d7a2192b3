"""Before a flight: can every turn the planner may order be flown at this cell, speed and bank.

:func:`check_scenario` answers from geometry (SPEC "Validation"): at the nominal airspeed
``V`` and the bank the trajectory generator plans references to
(:func:`flight.schedule.planning_bank_rad`: ``bank_share`` of the usable bank, the rest
left to the autopilot), a coordinated turn has radius ``R = V**2 / (g tan(bank))``; one
45-degree turn per cell is flyable when each cell edge holds the two tangent lengths
``R tan(22.5 deg)`` (straight edges flown at ``V``, diagonal edges at ``sqrt(2) V``), and the
smallest such cell is reported (:func:`flight.schedule.smallest_cell`). Both read the models as
:func:`bridge.loop.preflight.preflight` measured them.

:func:`fly_check` then flies it: one aircraft of each model flies a route of the worst turns the
planner can order (a full circle of 45-degree turns, left-right reversals every cell, a long
diagonal run, the switch between straight and diagonal steps) through the same generator and
autopilot as a mission, and reports the realised maximum bank, load factor, turn rate,
minimum airspeed margin over stall, cross-track error against the reference, and the share of
cell visits flown, against the limits (the realised bank against the full usable bank).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bridge.config.flight import FlightSpec
from bridge.config.scenario import Scenario, ScenarioError
from bridge.loop.preflight import FlightProfile, preflight
from flight.envelope import G0, turn_radius
from flight.schedule import DIAGONAL, STALL_MARGIN, schedule_lag, smallest_cell

WORST_TURNS = np.array(
    [0, 1, 0, 0, 0]            # straight, then a long diagonal run (speed up to sqrt(2) V)
    + [1] * 8                  # a full circle of 45-degree turns, one per cell
    + [-1, 1] * 4              # reversals: the bank swings from one limit to the other
    + [-1, -1, 0, 1, 0, -1]    # straight/diagonal switches
    + [0, 0],
    dtype=np.int64,
)
"""Turns (-1 left, 0 straight, +1 right, 45 degrees each) of the flyability route."""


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
        ))
    return out


@dataclass(frozen=True)
class FlyCheck:
    """Realised figures of one model flying :data:`WORST_TURNS` (SI units; degrees where named)."""

    model: str
    steps: int
    max_bank_deg: float
    bank_limit_deg: float
    max_load_factor: float
    load_factor_limit: float
    max_turn_rate_deg_s: float
    turn_rate_limit_deg_s: float
    min_airspeed_margin_mps: float
    cross_track_p95_m: float
    cross_track_max_m: float
    visits_flown: float
    in_box: float
    fallbacks: int
    lost: str | None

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


def fly_check(
    scenario: Scenario, profile: FlightProfile | None = None,
    turns: NDArray[np.int64] | None = None,
) -> list[FlyCheck]:
    """Fly the worst-case route once per model of ``scenario.flight`` and report the figures.

    ``profile``: the scenario's pre-flight profile (run here if not given).
    """
    from bridge.loop.setup import flight_setup
    from flight.fleet import StepOrder, VehicleSetup, VehicleStack
    from flight.reference import TimedWaypoints
    from flight.routes import turn_route

    spec = flight_to_validate(scenario)
    profile = preflight(scenario) if profile is None else profile
    setup = flight_setup(scenario, profile, workers=1)
    route = WORST_TURNS if turns is None else np.asarray(turns, dtype=np.int64)
    s, dt, v = setup.frame.cell_size_m, setup.dt_step_s, setup.airspeed_mps
    start = (0.5 * s, 0.5 * s)
    wps = turn_route(route, s, dt, start=start, heading_index=0, tolerance_m=setup.tolerance_m)
    horizon = scenario.strategy.plan_ahead + 1
    up = setup.frame.base_altitude_m
    out = []
    for model in spec.model_names:
        m = profile.of(model)
        env = m.envelope
        stack = VehicleStack(VehicleSetup(
            vehicle_id=0, model=model, aircraft_dir=setup.aircraft_dir, envelope=env,
            origin=(setup.frame.origin_lat_deg, setup.frame.origin_lon_deg, 0.0),
            start=(start[0], start[1], up), heading_rad=0.0, airspeed_mps=v,
            trim_range=m.trim_range, authority=m.authority, trajectory=setup.trajectory,
            wind=setup.wind,
        ))
        reports: list[dict[str, float]] = []
        visits = boxes = fallbacks = 0
        lost = None
        k_done = 0
        for k in range(route.size):
            sel = slice(k, min(k + horizon, route.size))
            order = StepOrder(0, TimedWaypoints(wps.position[sel], wps.time[sel],
                                                wps.tolerance[sel]), (k + 1) * dt, up)
            r = stack.step(order)
            k_done = k + 1
            fallbacks += int(r.fallback)
            if r.report:
                reports.append(r.report)
            if r.lost is not None:
                lost = f"{r.lost[0]} at {r.lost[1]:.1f} s"
                break
            e, n = float(r.flown["east"][-1]), float(r.flown["north"][-1])
            cx, cy = setup.frame.cell_of(e, n)
            tx, ty = setup.frame.cell_of(*wps.position[k])
            visits += int(cx == tx and cy == ty)
            boxes += int(max(abs(e - wps.position[k, 0]), abs(n - wps.position[k, 1]))
                         <= setup.tolerance_m)
        out.append(FlyCheck(
            model=model, steps=k_done,
            max_bank_deg=math.degrees(_worst(reports, "max_bank_rad", max)),
            bank_limit_deg=math.degrees(env.usable_bank_rad),
            max_load_factor=_worst(reports, "max_load_factor", max),
            load_factor_limit=env.load_factor_max,
            max_turn_rate_deg_s=math.degrees(_worst(reports, "max_turn_rate_rad_s", max)),
            turn_rate_limit_deg_s=math.degrees(G0 * math.tan(env.usable_bank_rad) / env.v_min_mps),
            min_airspeed_margin_mps=_worst(reports, "min_airspeed_margin_mps", min),
            cross_track_p95_m=_worst(reports, "cross_track_p95_m", max),
            cross_track_max_m=_worst(reports, "cross_track_max_m", max),
            visits_flown=visits / route.size, in_box=boxes / route.size,
            fallbacks=fallbacks, lost=lost,
        ))
    return out


def validate_report(
    spec: FlightSpec, profile: FlightProfile, checks: list[ModelCheck],
    flown: list[FlyCheck] | None,
) -> dict[str, Any]:
    """Build the validate report as JSON-ready data, flown figures under a flown summary's keys.

    ``flight.envelope.realised`` / ``flight.envelope.limits`` and ``flight.cross_track_m``
    (``worst_p95``, ``worst_max``) hold the worst over the models flown, as in a flown run's
    ``summary.json``, so the two compare key by key; ``models`` holds each model's figures.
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
        "visit_share_flown": min(c.visits_flown for c in flown),
        "visit_share_in_box": min(c.in_box for c in flown),
        "fallbacks": {"fallbacks": sum(c.fallbacks for c in flown)},
        "lost": [{"model": c.model, "reason": c.lost} for c in flown if c.lost],
        "within_limits": all(c.within_limits for c in flown),
    }
    return out


def _worst(reports: list[dict[str, float]], key: str, fn: Any) -> float:
    vals = [r[key] for r in reports if key in r and math.isfinite(r[key])]
    return float(fn(vals)) if vals else float("nan")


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
    return "\n".join(lines)


def format_fly_checks(checks: list[FlyCheck]) -> str:
    """Format the flown figures against the limits as a table, one row per model."""
    lines = [
        f"{'model':<10} {'bank deg':>13} {'load factor':>13} {'turn deg/s':>13} "
        f"{'v margin':>8} {'xtrack p95/max m':>17} {'visits':>7} {'in box':>7} {'fb':>3}  result",
    ]
    for c in checks:
        lines.append(
            f"{c.model:<10} {c.max_bank_deg:5.1f} / {c.bank_limit_deg:5.1f} "
            f"{c.max_load_factor:5.2f} / {c.load_factor_limit:5.2f} "
            f"{c.max_turn_rate_deg_s:5.1f} / {c.turn_rate_limit_deg_s:5.1f} "
            f"{c.min_airspeed_margin_mps:8.1f} "
            f"{c.cross_track_p95_m:8.1f}/{c.cross_track_max_m:<8.1f} "
            f"{100 * c.visits_flown:6.1f}% {100 * c.in_box:6.1f}% {c.fallbacks:3d}  "
            f"{'within limits' if c.within_limits else 'OUTSIDE LIMITS'}"
            + (f" (lost: {c.lost})" if c.lost else "")
        )
    return "\n".join(lines)
