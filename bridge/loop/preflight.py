"""The pre-flight step: every check that needs the aircraft models, and what it measured.

Reading a scenario checks only its schema (:mod:`bridge.config.flight`); before a flight,
:func:`preflight` measures each model (envelope by trim sweeps, control authority) and checks
the ``[flight]`` section against them: the speed band the team shares, the wind against that
band, the airspeed in it, the bank limit against each model's, the cell against the smallest
flyable one (:mod:`flight.schedule`), and level trim at the step airspeeds in the lowest and
highest layer. A refusal raises :class:`InputError` with one line naming the field, the value
and what is accepted. The answer is a :class:`FlightProfile`, the one object the loop's set-up
and the fleet read the measured quantities from (workers get it, they do not re-measure).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from bridge.config.errors import FieldProblem, InputError, one_line
from bridge.config.flight import FlightSpec
from bridge.config.scenario import Scenario
from flight.autopilot_gains import Authority, measure_authority
from flight.envelope import (
    LEVEL_CEILING_M,
    LEVEL_FLOOR_M,
    LOSS_FLOOR_M,
    MIN_BASE_M,
    SUPPORTED_MODELS,
    Envelope,
    TrimRange,
    envelope_for,
    flies_level_at,
    level_band,
    measure_trim_range,
)
from flight.schedule import (
    ACCEL_MPS2,
    DIAGONAL,
    FLOWN_TRAJECTORY,
    derived_airspeed,
    planning_bank_rad,
    schedule_band,
    schedule_cell,
    schedule_lag,
    smallest_cell,
    smallest_cell_for,
    speed_band,
)
from flight.trajectory_settings import TrajectorySettings

EARTH_RADIUS_M = 6_371_000.0
"""Mean Earth radius (m), for the frame's validity checks (a sphere is close enough here)."""

MAX_EXTENT_M = 100_000.0
"""Farthest a point of area-plus-margin may lie from the origin: the flat local frame rises
``d**2 / (2 R)`` above the ground there, 0.8 km at 100 km (added to the top layer's altitude)."""

MAX_CONVERGENCE_DEG = 1.0
"""Largest angle between the grid's north and true north across the area (meridians converge
by ``width tan(lat) / R``); at 88 deg the quickstart's 0.77 deg flew all its visits, at 89.999
its area crosses the pole and a third of the visits were missed."""


@dataclass(frozen=True)
class ModelProfile:
    """One model as measured for a scenario's flight (SI units, rad).

    ``envelope``: the measured envelope with the scenario's bank limit and nominal speed
    applied; ``planning_bank_rad``: the bank references are planned to; ``smallest_cell_m``:
    the smallest cell this model flies the scenario's turns and schedule in.
    """

    model: str
    envelope: Envelope
    trim_range: TrimRange
    authority: Authority
    planning_bank_rad: float
    smallest_cell_m: float


@dataclass(frozen=True)
class FlightProfile:
    """A scenario's flight as checked before it flies: the measured models and the timing.

    ``speed_band``: ``(lowest, highest)`` airspeed (m/s) every model holds, stall margin kept;
    ``schedule_band``: the ground speeds the schedule may ask in the steady ``wind_mps``;
    ``airspeed_mps``: the nominal straight-step ground speed; ``dt_step_s``: s per step.
    """

    models: tuple[ModelProfile, ...]
    speed_band: tuple[float, float]
    schedule_band: tuple[float, float]
    wind_mps: float
    airspeed_mps: float
    dt_step_s: float
    trajectory: TrajectorySettings

    def of(self, model: str) -> ModelProfile:
        """Return ``model``'s profile (one of the scenario's models)."""
        return next(m for m in self.models if m.model == model)


def preflight(scenario: Scenario, *, source: str = "scenario") -> FlightProfile:
    """Measure ``scenario``'s models and check its ``[flight]`` against them.

    Raises InputError ``"<source>: flight.<field> = <value>: expected ..."`` for the first
    problem (or when the scenario has no ``[flight]``).
    """
    spec = scenario.flight
    if spec is None:
        raise InputError(f"{source}: no [flight] section, nothing to fly")
    try:
        a = scenario.area
        return _profile(spec, scenario.team.n_vehicles, a.lx, a.ly, a.margin)
    except FieldProblem as err:
        raise InputError(f"{source}: {err}") from None


def _profile(spec: FlightSpec, n: int, lx: int, ly: int, margin: int) -> FlightProfile:
    """Measure and check (raises FieldProblem with the field path under ``flight``)."""
    _check_separation(spec, n)
    names = spec.model_names
    base = {m: _measured(m, spec.aircraft_dir) for m in names}
    band = speed_band(list(base.values()))
    w = spec.wind_speed
    sched = schedule_band(band, w)
    share, cell = float(spec.tolerance_share), float(spec.cell_size_m)
    given = None if spec.airspeed_mps is None else float(spec.airspeed_mps)
    v = given if given is not None else derived_airspeed(*sched, share, cell)
    _check_speeds(spec, band, sched, v)
    flown_v = v if spec.dt_step_s is None else _check_step(spec, sched)
    models = []
    for name in names:
        env = _scenario_envelope(base[name], spec, v)
        most = base[name].usable_bank_rad
        if spec.bank_limit_deg is not None and math.radians(spec.bank_limit_deg) > most + 1e-9:
            raise FieldProblem(
                "flight.bank_limit_deg", spec.bank_limit_deg,
                f"at most {math.degrees(most):.1f} deg for {name}",
            )
        bank = planning_bank_rad(env, FLOWN_TRAJECTORY)
        _check_cell(spec, name, env, bank, max(v, flown_v))
        models.append(ModelProfile(
            model=name, envelope=env,
            trim_range=measure_trim_range(name, spec.aircraft_dir),
            authority=_authority(name, spec.aircraft_dir), planning_bank_rad=bank,
            smallest_cell_m=smallest_cell_for(bank, sched, share, given),
        ))
    rise = _check_frame(spec, lx, ly, margin)
    _check_layers(spec, n, v, rise)
    dt = float(spec.dt_step_s) if spec.dt_step_s is not None else cell / v
    return FlightProfile(
        models=tuple(models), speed_band=band, schedule_band=sched, wind_mps=w,
        airspeed_mps=v, dt_step_s=dt, trajectory=FLOWN_TRAJECTORY,
    )


def _flying(folder: str | None) -> str:
    """List the models measured to fly (``SUPPORTED_MODELS``), for refusals."""
    where = "" if folder is None else " (bundled with jsbsim, no aircraft_dir)"
    return ", ".join(SUPPORTED_MODELS) + where


def _unflyable(name: str, folder: str | None, err: Exception) -> FieldProblem:
    """Refuse a model JSBSim cannot load or trim, naming it and the models that fly."""
    why = one_line(err, 300)  # room for JSBSim's file path
    return FieldProblem(
        "flight.aircraft", name,
        f"a model that loads and trims in level flight ({name}: {why}); these fly: "
        + _flying(folder),
    )


def _measured(name: str, folder: str | None) -> Envelope:
    """``name``'s envelope by trim sweeps; a model that fails to load or trim is bad input."""
    try:
        return envelope_for(name, folder)
    except (RuntimeError, ValueError) as err:  # jsbsim's errors are RuntimeErrors
        raise _unflyable(name, folder, err) from None


def _authority(name: str, folder: str | None) -> Authority:
    """``name``'s control authority, measured; a model that cannot be measured is bad input."""
    try:
        return measure_authority(name, folder)
    except (RuntimeError, ValueError) as err:
        raise _unflyable(name, folder, err) from None


def _down(x: float) -> str:
    """``x`` rounded down to 2 decimals, so a value shown as accepted is accepted."""
    return f"{math.floor(x * 100.0) / 100.0:.2f}"


def _up(x: float) -> str:
    """``x`` rounded up to 2 decimals, so a value shown as accepted is accepted."""
    return f"{math.ceil(x * 100.0) / 100.0:.2f}"


def _check_step(spec: FlightSpec, sched: tuple[float, float]) -> float:
    """Check ``dt_step_s`` against the cell and speed band; return the ground speed it asks.

    A step of ``dt`` flies a straight cell at ``cell / dt`` and a diagonal one at ``sqrt(2)``
    that, so ``cell / dt`` must lie in the straight-step band ``[lo, hi / sqrt(2)]``.
    """
    cell, dt = float(spec.cell_size_m), float(spec.dt_step_s or 0.0)
    g_lo, g_hi = sched
    v = cell / dt
    if not (g_lo <= v and DIAGONAL * v <= g_hi):
        w = spec.wind_speed
        raise FieldProblem(
            "flight.dt_step_s", spec.dt_step_s,
            f"a step of {_up(DIAGONAL * cell / g_hi)}..{_down(cell / g_lo)} s in {cell:g} m cells "
            f"for {_team(spec)}" + (f", in {w:g} m/s wind" if w > 0 else "")
            + f" (straight steps at cell / step in [{_up(g_lo)}, {_down(g_hi / DIAGONAL)}] m/s "
            f"over the ground, diagonal steps sqrt(2) faster); {v:.3g} m/s asked",
        )
    return v


def _check_frame(spec: FlightSpec, lx: int, ly: int, margin: int) -> float:
    """Check area-plus-margin lies where the flat local frame holds; return its rise (m).

    The frame is the tangent plane at the south-west corner: its farthest point must be within
    :data:`MAX_EXTENT_M`, and across the area the meridians may turn by at most
    :data:`MAX_CONVERGENCE_DEG` (the grid's north is the corner's). The rise is the plane's
    height above the ground at its farthest point, ``d**2 / (2 R)``.
    """
    s = float(spec.cell_size_m)
    east = max(margin, lx + margin) * s
    north = max(margin, ly + margin) * s
    far = math.hypot(east, north)
    if far > MAX_EXTENT_M:
        most = MAX_EXTENT_M / math.hypot(max(margin, lx + margin), max(margin, ly + margin))
        raise FieldProblem(
            "flight.cell_size_m", spec.cell_size_m,
            f"at most {math.floor(most)} m for {lx} x {ly} cells with a margin of {margin}: "
            f"area-plus-margin must lie within {MAX_EXTENT_M / 1000:.0f} km of its south-west "
            f"corner, where the flat local frame holds ({far / 1000:.0f} km asked)",
        )
    lat = float(spec.origin_lat)
    south = math.degrees(-margin * s / EARTH_RADIUS_M) + lat
    north_lat = math.degrees((ly + margin) * s / EARTH_RADIUS_M) + lat
    pole = max(abs(south), abs(north_lat))
    width = (lx + 2 * margin) * s
    turn = (math.degrees(width * math.tan(math.radians(pole)) / EARTH_RADIUS_M)
            if pole < 90.0 else math.inf)
    if turn > MAX_CONVERGENCE_DEG:
        # the latitude at which the area's meridians turn by the limit, its poleward edge there
        reach = math.degrees(math.atan(math.radians(MAX_CONVERGENCE_DEG) * EARTH_RADIUS_M / width))
        edge = max(pole - abs(lat), 0.0)
        raise FieldProblem(
            "flight.origin_lat", spec.origin_lat,
            f"a latitude within +-{_down(reach - edge)} deg for this area ({width / 1000:.3g} km "
            f"wide): the meridians across it turn by {turn:.3g} deg there, at most "
            f"{MAX_CONVERGENCE_DEG:g} deg keeps the grid's north true north",
        )
    return far**2 / (2.0 * EARTH_RADIUS_M)


def _scenario_envelope(base: Envelope, spec: FlightSpec, v: float) -> Envelope:
    """Apply the scenario's bank limit and nominal speed ``v`` (m/s, as cruise) to ``base``."""
    bank = base.bank_max_rad
    if spec.bank_limit_deg is not None:
        bank = min(bank, math.radians(spec.bank_limit_deg))
    cruise = min(max(v, base.v_min_mps * 1.0001), base.v_max_mps)
    return dataclasses.replace(base, bank_max_rad=bank, v_cruise_mps=cruise)


def _team(spec: FlightSpec) -> str:
    return ", ".join(sorted(set(spec.model_names)))


def _check_speeds(
    spec: FlightSpec, band: tuple[float, float], sched: tuple[float, float], v: float
) -> None:
    """Check the wind leaves a schedule band, the airspeed is in it, the models' bands overlap."""
    lo, hi = band
    g_lo, g_hi = sched
    w = spec.wind_speed
    in_wind = f", in {w:g} m/s wind" if w > 0 else ""
    if g_lo > g_hi / DIAGONAL and w > 0 and lo <= hi / DIAGONAL:
        raise FieldProblem(
            "flight.wind.speed_mps", w,
            f"at most {_down((hi - DIAGONAL * lo) / (1 + DIAGONAL))} m/s for {_team(spec)}: "
            f"straight steps flown downwind need >= {lo:.1f} m/s through the air (stall "
            f"margin) and diagonal steps flown upwind <= {hi:.1f} m/s",
        )
    if spec.airspeed_mps is not None and not (g_lo <= v and DIAGONAL * v <= g_hi):
        raise FieldProblem(
            "flight.airspeed_mps", spec.airspeed_mps,
            f"a speed in [{_up(g_lo)}, {_down(g_hi / DIAGONAL)}] m/s for {_team(spec)}{in_wind}"
            f" (straight steps >= {lo:.1f} m/s through the air, above stall; diagonal steps "
            f"sqrt(2) faster <= {hi:.1f} m/s)",
        )
    if lo > hi / DIAGONAL:
        raise FieldProblem(
            "flight.aircraft", list(spec.model_names),
            f"models whose speed bands overlap enough for one step duration: straight "
            f"steps need >= {lo:.1f} m/s, diagonal steps sqrt(2) faster <= {hi:.1f} m/s",
        )


def _check_cell(spec: FlightSpec, name: str, env: Envelope, bank: float, v: float) -> None:
    """Check the cell holds a 45-degree turn per cell at ``bank`` and the schedule lag at ``v``."""
    turn = smallest_cell(v, bank)
    keep = schedule_cell(v, float(spec.tolerance_share))
    if spec.cell_size_m >= max(turn, keep) - 1e-6:
        return
    w = spec.wind_speed
    why = (
        f"one 45-degree turn per cell at {v:.1f} m/s (diagonals {DIAGONAL * v:.1f} m/s) with "
        f"the {math.degrees(bank):.1f} deg bank references are planned to "
        f"({math.degrees(env.usable_bank_rad):.1f} deg usable)"
        if turn >= keep else
        f"straight and diagonal steps on schedule at {v:.1f} m/s (speeding up to "
        f"{DIAGONAL * v:.1f} m/s at {ACCEL_MPS2} m/s^2 lags {schedule_lag(v):.0f} m, more than "
        "the waypoint box)"
    )
    raise FieldProblem(
        "flight.cell_size_m", spec.cell_size_m,
        f"at least {math.ceil(max(turn, keep) - 1e-6)} m: the smallest cell in which {name} "
        f"can fly {why}" + (f", in {w:g} m/s wind" if w > 0 else ""),
    )


def _check_separation(spec: FlightSpec, n: int) -> None:
    """Check adjacent layers are at least ``min_separation_m`` apart (they pass overhead)."""
    spacing, least = float(spec.layer_spacing_m), float(spec.min_separation_m)
    if n > 1 and spacing < least - 1e-9:
        raise FieldProblem(
            "flight.layer_spacing_m", spec.layer_spacing_m,
            f"at least {least:g} m (flight.min_separation_m): aircraft in adjacent layers fly "
            f"over one another, {spacing:g} m apart vertically",
        )


def _check_layers(spec: FlightSpec, n: int, v: float, rise: float = 0.0) -> None:
    """Check the layers clear the loss floor and every model trims level in the lowest and highest.

    The lowest layer must be at least :data:`flight.envelope.MIN_BASE_M` up; the highest,
    ``base + (n - 1) * spacing`` plus the frame's ``rise`` (m) at its far corner, at most
    :data:`flight.envelope.LEVEL_CEILING_M`. The speed band is measured at one altitude; in the
    layers a model may no longer fly the slowest (straight, downwind) or fastest (diagonal,
    upwind) step. A refusal names the nearest base at which the whole team does (checked),
    when the search finds one.
    """
    speeds = (v - spec.wind_speed, DIAGONAL * v + spec.wind_speed)
    base = float(spec.base_altitude_m)
    span = (n - 1) * float(spec.layer_spacing_m) + rise
    top = base + span
    if base < MIN_BASE_M:
        raise FieldProblem(
            "flight.base_altitude_m", spec.base_altitude_m,
            f"at least {MIN_BASE_M:g} m: aircraft are lost below {LOSS_FLOOR_M:g} m above the "
            "ground, and the altitude hold needs room above that",
        )
    if top > LEVEL_CEILING_M:
        layers = (f"{n} layers {spec.layer_spacing_m:g} m apart" if n > 1 else "one layer")
        field, value = ("flight.layer_spacing_m", spec.layer_spacing_m) if (
            n > 1 and base + rise < LEVEL_CEILING_M) else ("flight.base_altitude_m", base)
        raise FieldProblem(
            field, value,
            f"a top layer at most {LEVEL_CEILING_M:.0f} m up (the highest level flight searched); "
            f"{layers} from {base:g} m reach {top:.0f} m"
            + (f" (with the flat frame's {rise:.0f} m rise at its far corner)"
               if rise >= 1 else ""),
        )
    names, folder = spec.model_names, spec.aircraft_dir
    failing = [m for m in names
               if not all(flies_level_at((m,), folder, alt, speeds) for alt in (base, top))]
    if not failing:
        return
    raise FieldProblem(
        "flight.base_altitude_m", spec.base_altitude_m,
        f"a base altitude at which {failing[0]} flies level at the step airspeeds "
        f"{speeds[0]:.1f}-{speeds[1]:.1f} m/s in every layer (up to {top:.0f} m for "
        f"{n} vehicles); " + _flying_base(names, folder, speeds, failing[0], base, span),
    )


def _flying_base(
    names: tuple[str, ...], folder: str | None, speeds: tuple[float, float], model: str,
    base: float, span: float,
) -> str:
    """Say where the team flies level and which base (m, whole metres) flies, when one does."""
    band = level_band(names, folder, speeds, base + 0.5 * span)
    if band is None:
        return (f"{model} trims level at these airspeeds at no altitude from "
                f"{LEVEL_FLOOR_M:.0f} to {LEVEL_CEILING_M:.0f} m")
    low, high = band
    if base + span > high:
        where = f"up to about {high} m" if low <= LEVEL_FLOOR_M else (
            f"from about {low} m up to about {high} m")
        named = math.floor(high - span)
        say = f", so at most about {named} m"
    else:
        where, named = f"from about {low} m up to about {high} m", low
        say = f", so at least about {named} m"
    if not (named >= max(low, 1) and _flies(names, folder, speeds, named, span)):
        say = ""
    return f"{model} trims at both only {where}" + say


def _flies(
    names: tuple[str, ...], folder: str | None, speeds: tuple[float, float], base: float,
    span: float,
) -> bool:
    """Whether every model trims level at ``speeds`` at ``base`` and ``base + span``."""
    return all(flies_level_at(names, folder, float(alt), speeds) for alt in (base, base + span))

