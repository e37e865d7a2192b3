"""The ``[flight]`` section of a scenario: aircraft, grid placement, timing, wind, failures.

Validated once when the scenario is read (pydantic v2, unknown keys refused); problems raise
the schema's one-line error naming the field, the value and what is accepted. The section is
declared in :mod:`bridge.config.scenario` as ``Scenario.flight``.

Flight time (decision, SPEC "Time"): one planner step lasts ``dt_step_s`` seconds, by default
``cell_size_m / airspeed_mps``, so a straight step is flown at the nominal airspeed ``V``. A
diagonal step is ``sqrt(2)`` longer and is kept on schedule by the trajectory generator, which
schedules airspeed up towards ``sqrt(2) V`` and may place the aircraft anywhere inside each
cell's tolerance box at the scan instant (corners are cut). Hence ``V`` must leave room on both
sides: ``V >= v_min (1 + stall margin)`` and ``sqrt(2) V <= v_max`` for every aircraft. By
default ``V`` sits symmetrically in the band, ``V = (v_low + v_max) / (1 + sqrt(2))``, so the
straight speed is as far above the low limit as the diagonal one is below the high limit, but
no faster than lets the schedule survive a switch from straight to diagonal steps: speeding up
from ``V`` to ``sqrt(2) V`` at the generator's acceleration limit ``a`` leaves the aircraft
``((sqrt(2) - 1) V)**2 / (2 a)`` behind schedule, which must fit in the waypoint box (measured:
above that, sustained diagonal runs after straight ones are where scheduled visits are missed).

Wind (decision): steps are timed over the ground, so ``V`` is a ground speed. The trajectory
generator plans in the scenario's steady wind (the forecast; turbulence is left to the
autopilot), so a step flown downwind takes ``W`` less airspeed and one flown upwind ``W`` more:
the band ``V`` must fit in narrows by the wind speed at both ends (``schedule_band``). The turn
geometry needs no wind term: at a given ground speed and bank a turn's ground radius is
``Vg**2 / (g tan(bank))`` flying up- or downwind, and only about ``(W / V)**2 / 2`` wider across.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import cached_property
from pathlib import Path
from typing import Any, Literal, get_args

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    StrictFloat,
    StrictInt,
    StrictStr,
    ValidationInfo,
    field_validator,
    model_validator,
)

from bridge.config.errors import FieldProblem, check_vehicle_events
from flight.envelope import Envelope

STALL_MARGIN = 0.2
"""Airspeed is kept at or above ``v_min * (1 + STALL_MARGIN)`` (the trajectory generator's)."""

ACCEL_MPS2 = 1.0
"""Longitudinal acceleration the trajectory generator may schedule, m/s^2 (about 0.1 g)."""

TRAJECTORY_SETTINGS: dict[str, Any] = {
    "time_budget_s": 2.0,
    "accel_max_mps2": ACCEL_MPS2,
    "max_iter": 400,
    "max_box_miss_m": 25.0,
}
"""Trajectory-generator settings of flown runs (:class:`flight.trajectory.TrajectorySettings`).

A generous time budget: a mission is simulated, not flown in real time, and a wall-clock
fallback would make runs depend on machine load (a run must be a function of its seed).
``accel_max_mps2`` 1 m/s^2 (about 0.1 g, a light aircraft's excess thrust at cruise) lets the
speed schedule follow straight/diagonal steps; ``max_box_miss_m`` accepts a solution up to 25 m
outside its box, which with the default box (``tolerance_share`` 0.6 of half a cell: 90 m of
150 m in a 300 m cell) still leaves 35 m of tracking error before the aircraft would be in
another cell; missing by more falls back to the generator's safe pursuit reference.
"""

DIAGONAL = math.sqrt(2.0)
"""Length of a diagonal step in cells."""

Turbulence = Literal["none", "light", "moderate", "severe"]
TURBULENCE: tuple[Turbulence, ...] = get_args(Turbulence)
"""Values accepted by ``flight.wind.turbulence`` (JSBSim's MIL-F-8785C/Tustin severities)."""

Number = StrictFloat | StrictInt


def _problem(path: str, value: Any, accepted: str) -> ValueError:
    """Build the scenario schema's field error."""
    return FieldProblem(path, value, accepted)


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class WindSpec(_Section):
    """``[flight.wind]``: a steady wind and optional turbulence, set in JSBSim's atmosphere."""

    speed_mps: Number = Field(ge=0, le=40, description="a wind speed in m/s, 0..40")
    from_deg: Number = Field(
        default=270.0, ge=0, lt=360,
        description="the direction the wind blows from, degrees clockwise from north, 0..<360",
    )
    turbulence: Turbulence = Field(
        default="none", description="one of: " + ", ".join(f'"{t}"' for t in TURBULENCE)
    )
    planned: StrictBool = Field(
        default=True,
        description="true (the trajectory generator plans in this wind, the forecast) or false "
        "(it plans in still air and the autopilot alone absorbs the drift)",
    )


class FailureSpec(_Section):
    """``[[flight.failures]]``: vehicle ``vehicle`` fails at the start of flight step ``step``."""

    vehicle: StrictInt = Field(ge=0, description="a vehicle id 0..team.count-1")
    step: StrictInt = Field(ge=1, description="an integer step 1..steps at which it fails")
    kind: Literal["engine", "guidance"] = Field(
        default="engine",
        description='"engine" (all engines cut: the aircraft glides down) or "guidance" (the '
        "tracking is lost: the aircraft holds its heading and ignores its waypoints)",
    )


class FlightSpec(_Section):
    """``[flight]``: fly the planner's cells with JSBSim aircraft (SI units, degrees)."""

    aircraft: StrictStr | tuple[StrictStr, ...] = Field(
        default="c172x",
        description="a JSBSim model name for every vehicle, or a list with one per vehicle",
    )
    aircraft_dir: StrictStr | None = Field(
        default=None,
        description="a folder of JSBSim models <name>/<name>.xml (relative to the scenario file)",
    )
    cell_size_m: Number = Field(gt=0, description="the side of a cell in m (> 0)")
    airspeed_mps: Number | None = Field(
        default=None, gt=0,
        description="a true airspeed in m/s > 0 for straight steps (default: derived from the "
        "aircraft's speed band)",
    )
    origin_lat: Number = Field(
        default=47.3977, gt=-90, lt=90,
        description="latitude (deg) of the area's south-west corner, in (-90, 90)",
    )
    origin_lon: Number = Field(
        default=8.5456, ge=-180, le=180,
        description="longitude (deg) of the area's south-west corner, in [-180, 180]",
    )
    base_altitude_m: Number = Field(
        default=300.0, gt=0, description="altitude (m above the area) of the lowest layer, > 0"
    )
    layer_spacing_m: Number = Field(
        default=30.0, ge=0, description="vertical spacing (m) between vehicles' layers, >= 0"
    )
    bank_limit_deg: Number | None = Field(
        default=None, gt=0, lt=90,
        description="a bank limit in degrees (0, 90), at most the aircraft's (the default)",
    )
    dt_step_s: Number | None = Field(
        default=None, gt=0, description="seconds of flight per planner step, default cell/airspeed"
    )
    tolerance_share: Number = Field(
        default=0.6, gt=0, le=1,
        description="waypoint box half-width as a share of half a cell, in (0, 1]",
    )
    footprint_radius_m: Number | None = Field(
        default=None, ge=0,
        description="a sensor footprint radius in m (default: the cell under the aircraft)",
    )
    workers: StrictInt = Field(
        default=1, ge=1, le=64, description="processes stepping the aircraft, 1..64"
    )
    wind: WindSpec | None = None
    failures: tuple[FailureSpec, ...] = Field(
        default=(), description="a list of {vehicle, step, kind}"
    )

    @field_validator("aircraft_dir")
    @classmethod
    def _resolve_dir(cls, value: str | None, info: ValidationInfo) -> str | None:
        """Resolve the models folder against the scenario file's folder; it must exist."""
        if value is None:
            return None
        path = (Path((info.context or {}).get("base_dir", ".")) / value).resolve()
        if not path.is_dir():
            raise _problem("", value, f"an existing folder (looked for {path})")
        return str(path)

    @model_validator(mode="after")
    def _check_flyable(self) -> FlightSpec:
        """Known models; airspeed inside every envelope; a cell big enough for 45-degree turns."""
        from flight.models import available_models

        names = self.aircraft if isinstance(self.aircraft, tuple) else (self.aircraft,)
        if not names:
            raise _problem("aircraft", [], "a model name or a non-empty list of names")
        known = available_models(self.aircraft_dir)
        for i, name in enumerate(names):
            if name not in known:
                where = "aircraft" if isinstance(self.aircraft, str) else f"aircraft[{i}]"
                raise _problem(where, name, "one of the models: " + _model_list(known, name))
        lo, hi = self.speed_band
        g_lo, g_hi = self.schedule_band
        w = self.wind_speed
        in_wind = f", in {w:g} m/s wind" if w > 0 else ""
        v = self.nominal_airspeed
        if g_lo > g_hi / DIAGONAL and w > 0 and lo <= hi / DIAGONAL:
            raise _problem(
                "wind.speed_mps", w,
                f"at most {(hi - DIAGONAL * lo) / (1 + DIAGONAL):.1f} m/s for "
                f"{', '.join(sorted(set(names)))}: straight steps flown downwind need "
                f">= {lo:.1f} m/s through the air (stall margin) and diagonal steps flown upwind "
                f"<= {hi:.1f} m/s",
            )
        if self.airspeed_mps is not None and not (g_lo <= v and DIAGONAL * v <= g_hi):
            raise _problem(
                "airspeed_mps", self.airspeed_mps,
                f"a speed in [{g_lo:.1f}, {g_hi / DIAGONAL:.1f}] m/s for "
                f"{', '.join(sorted(set(names)))}{in_wind}"
                f" (straight steps >= {lo:.1f} m/s through the air, above stall; diagonal steps "
                f"sqrt(2) faster <= {hi:.1f} m/s)",
            )
        if lo > hi / DIAGONAL:
            raise _problem(
                "aircraft", list(names),
                f"models whose speed bands overlap enough for one step duration: straight "
                f"steps need >= {lo:.1f} m/s, diagonal steps sqrt(2) faster <= {hi:.1f} m/s",
            )
        for name in sorted(set(names)):
            env = self.envelope(name)
            most = _base_envelope(name, self.aircraft_dir).usable_bank_rad
            if self.bank_limit_deg is not None and math.radians(self.bank_limit_deg) > most + 1e-9:
                raise _problem(
                    "bank_limit_deg", self.bank_limit_deg,
                    f"at most {math.degrees(most):.1f} deg for {name}",
                )
            bank = planning_bank_rad(env)
            turn = smallest_cell(v, bank)
            keep = schedule_cell(v, float(self.tolerance_share))
            if self.cell_size_m < max(turn, keep) - 1e-6:
                why = (
                    f"one 45-degree turn per cell at {v:.1f} m/s (diagonals {DIAGONAL * v:.1f} "
                    f"m/s) with the {math.degrees(bank):.1f} deg bank references are planned to "
                    f"({math.degrees(env.usable_bank_rad):.1f} deg usable)"
                    if turn >= keep else
                    f"straight and diagonal steps on schedule at {v:.1f} m/s (speeding up to "
                    f"{DIAGONAL * v:.1f} m/s at {ACCEL_MPS2} m/s^2 lags "
                    f"{schedule_lag(v):.0f} m, more than the waypoint box)"
                )
                raise _problem(
                    "cell_size_m", self.cell_size_m,
                    f"at least {math.ceil(max(turn, keep) - 1e-6)} m: the smallest cell in which "
                    f"{name} can fly {why}{in_wind}",
                )
        return self

    # ----- derived -------------------------------------------------------------------------

    def check_team(self, n: int, steps: int) -> None:
        """Check against the team and run length: one model per vehicle, failures in range."""
        if isinstance(self.aircraft, tuple) and len(self.aircraft) != n:
            raise _problem(
                "flight.aircraft", list(self.aircraft),
                f"one model name, or a list of {n} names (one per vehicle)",
            )
        check_vehicle_events(self.failures, "flight.failures", n, steps, "one failure per vehicle")
        self._check_layers(n)

    def _check_layers(self, n: int) -> None:
        """Every model trims level at the step airspeeds in the lowest and highest layer.

        The speed band is measured at one altitude; the layers of ``n`` vehicles reach
        ``base + (n - 1) * spacing``, where a model may no longer fly the slowest (straight,
        downwind) or fastest (diagonal, upwind) step.
        """
        from flight.envelope import highest_level_altitude, trims_level_at

        v = self.nominal_airspeed
        speeds = (v - self.wind_speed, DIAGONAL * v + self.wind_speed)
        base = float(self.base_altitude_m)
        top = base + (n - 1) * float(self.layer_spacing_m)
        for model in self.model_names:
            if all(trims_level_at(model, self.aircraft_dir, alt, s)
                   for alt in (base, top) for s in speeds):  # fmt: skip
                continue
            ceiling = highest_level_altitude(model, self.aircraft_dir, speeds, max(top, 1.0))
            base_max = ceiling - (top - base)
            raise _problem(
                "flight.base_altitude_m", self.base_altitude_m,
                f"a base altitude at which {model} flies level at the step airspeeds "
                f"{speeds[0]:.1f}-{speeds[1]:.1f} m/s in every layer (up to {top:.0f} m for "
                f"{n} vehicles); {model} trims at both only up to about {ceiling:.0f} m"
                + (f", so at most about {base_max:.0f} m" if base_max > 0 else "")
            )

    def models_for(self, n: int) -> tuple[str, ...]:
        """Return the model of each of ``n`` vehicles (the list was checked against the team)."""
        if isinstance(self.aircraft, str):
            return (self.aircraft,) * n
        return self.aircraft

    @property
    def model_names(self) -> tuple[str, ...]:
        """The distinct models named, in first-use order."""
        names = self.aircraft if isinstance(self.aircraft, tuple) else (self.aircraft,)
        return tuple(dict.fromkeys(names))

    def envelope(self, model: str) -> Envelope:
        """``model``'s envelope with the scenario's bank limit and nominal speed applied."""
        import dataclasses

        base = _base_envelope(model, self.aircraft_dir)
        bank = base.bank_max_rad
        if self.bank_limit_deg is not None:
            bank = min(bank, math.radians(self.bank_limit_deg))
        v = min(max(self.nominal_airspeed, base.v_min_mps * 1.0001), base.v_max_mps)
        return dataclasses.replace(base, bank_max_rad=bank, v_cruise_mps=v)

    @cached_property
    def speed_band(self) -> tuple[float, float]:
        """``(lowest, highest)`` airspeed (m/s) every model can hold (stall margin kept)."""
        envs = [_base_envelope(m, self.aircraft_dir) for m in self.model_names]
        lo = max(e.v_min_mps * (1.0 + STALL_MARGIN) for e in envs)
        hi = min(e.v_max_mps for e in envs)
        return lo, hi

    @property
    def wind_speed(self) -> float:
        """Steady wind speed (m/s), 0 without ``[flight.wind]``."""
        return 0.0 if self.wind is None else float(self.wind.speed_mps)

    @property
    def schedule_band(self) -> tuple[float, float]:
        """``(lowest, highest)`` ground speed (m/s) the step schedule may ask of every model.

        A step is timed over the ground, so in a steady wind ``W`` a step flown downwind needs
        ``W`` less airspeed and one flown upwind ``W`` more: the speed band narrows by ``W`` at
        both ends (``speed_band`` in still air).
        """
        lo, hi = self.speed_band
        return lo + self.wind_speed, hi - self.wind_speed

    @property
    def nominal_airspeed(self) -> float:
        """Straight-step ground speed ``V`` (m/s; the airspeed in still air): given, or derived.

        Derived (module doc), in the :attr:`schedule_band`: the band-centred
        ``(v_low + v_max) / (1 + sqrt(2))``, capped so that a switch
        from straight to diagonal steps, accelerating at ``ACCEL_MPS2`` from ``V`` to
        ``sqrt(2) V``, lags the schedule by at most one box half-width:
        ``((sqrt(2) - 1) V)**2 / (2 a) <= tolerance``; never below ``v_low``.
        """
        if self.airspeed_mps is not None:
            return float(self.airspeed_mps)
        lo, hi = self.schedule_band
        return derived_airspeed(lo, hi, float(self.tolerance_share), float(self.cell_size_m))

    def smallest_cell_for(self, model: str) -> float:
        """Smallest cell size (m) at which ``model`` flies this section's turns and schedule.

        Turns are sized for the bank the references are planned to (:func:`planning_bank_rad`).
        With a derived airspeed the speed itself depends on the cell, so this is found by
        bisection on ``cell >= max(turn geometry, schedule lag)`` at ``V(cell)``.
        """
        bank = planning_bank_rad(self.envelope(model))
        lo, hi = self.schedule_band
        share = float(self.tolerance_share)

        def fits(cell: float) -> bool:
            v = (float(self.airspeed_mps) if self.airspeed_mps is not None
                 else derived_airspeed(lo, hi, share, cell))
            return cell >= max(smallest_cell(v, bank), schedule_cell(v, share)) * (1 - 1e-9)

        a, b = 1.0, 1.0e5
        for _ in range(60):
            mid = 0.5 * (a + b)
            a, b = (a, mid) if fits(mid) else (mid, b)
        return b

    @property
    def dt_step(self) -> float:
        """Seconds of flight per planner step: given, or ``cell_size_m / V``."""
        if self.dt_step_s is not None:
            return float(self.dt_step_s)
        return float(self.cell_size_m) / self.nominal_airspeed


def planning_bank_rad(
    envelope: Envelope, trajectory_settings: Mapping[str, Any] | None = None
) -> float:
    """Bank (rad) the trajectory generator plans references to for ``envelope``.

    ``TrajectorySettings.bank_share`` of the usable bank (the rest is the autopilot's room to
    correct), i.e. :meth:`flight.trajectory.FlightLimits.from_envelope`'s ``bank_max_rad``
    under ``trajectory_settings`` (keyword arguments of
    :class:`flight.trajectory.TrajectorySettings`; default: the flown loop's
    :data:`TRAJECTORY_SETTINGS`). Cells are sized for this bank; realised
    banks are still checked against the envelope's usable bank.
    """
    from flight.trajectory import FlightLimits, TrajectorySettings

    if trajectory_settings is None:
        trajectory_settings = TRAJECTORY_SETTINGS
    settings = TrajectorySettings(**dict(trajectory_settings))
    return FlightLimits.from_envelope(envelope, settings).bank_max_rad


def smallest_cell(v_mps: float, bank_rad: float) -> float:
    """Smallest cell (m) for a 45-degree turn per cell, straights at ``V``, diagonals ``sqrt(2) V``.

    The larger of :func:`flight.envelope.min_cell_size` for a straight edge flown at ``V`` and
    for a diagonal edge flown at ``sqrt(2) V`` (the speed the schedule asks for there).
    """
    from flight.envelope import min_cell_size

    return max(min_cell_size(v_mps, bank_rad), min_cell_size(DIAGONAL * v_mps, bank_rad, True))


def derived_airspeed(lo: float, hi: float, tolerance_share: float, cell_m: float) -> float:
    """Default nominal airspeed (m/s) in the band ``[lo, hi]`` for a cell of ``cell_m`` m.

    The band-centred ``(lo + hi) / (1 + sqrt(2))``, capped where :func:`schedule_lag` equals
    the box half-width ``tolerance_share * cell_m / 2``, and never below ``lo``.
    """
    centred = (lo + hi) / (1.0 + DIAGONAL)
    box = tolerance_share * 0.5 * cell_m
    lag_cap = math.sqrt(2.0 * ACCEL_MPS2 * box) / (DIAGONAL - 1.0)
    return max(lo, min(centred, lag_cap))


def schedule_lag(v_mps: float) -> float:
    """Distance (m) behind schedule after a switch from straight to diagonal steps.

    Speeding up from ``V`` to ``sqrt(2) V`` at :data:`ACCEL_MPS2`: ``((sqrt(2) - 1) V)**2 / (2 a)``.
    """
    return ((DIAGONAL - 1.0) * v_mps) ** 2 / (2.0 * ACCEL_MPS2)


def schedule_cell(v_mps: float, tolerance_share: float) -> float:
    """Smallest cell (m) whose waypoint box (``tolerance_share`` of half a cell) holds that lag."""
    return 2.0 * schedule_lag(v_mps) / tolerance_share


def _base_envelope(model: str, aircraft_dir: str | None) -> Envelope:
    from flight.envelope import envelope_for

    return envelope_for(model, aircraft_dir)


def _model_list(known: list[str], given: str) -> str:
    """Supported (tested) models, then the closest other loadable names and how many there are."""
    import difflib

    from flight.envelope import SUPPORTED_MODELS

    tested = [m for m in SUPPORTED_MODELS if m in known]
    others = [m for m in known if m not in tested]
    text = ", ".join(tested) + " (tested)"
    if others:
        close = difflib.get_close_matches(given, others, n=4, cutoff=0.5)
        shown = close or others[:8]
        rest = "closest: " if close else "e.g. "
        text += (f", or another of the {len(others)} loadable models ({rest}{', '.join(shown)}"
                 f"{'' if close or len(others) <= 8 else ', ...'})")
    return text
