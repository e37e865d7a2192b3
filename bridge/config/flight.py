"""The ``[flight]`` section of a scenario: aircraft, grid placement, timing, wind, failures.

Validated once when the scenario is read (pydantic v2, unknown keys refused); problems raise
the schema's one-line error naming the field, the value and what is accepted. The section is
declared in :mod:`bridge.config.scenario` as ``Scenario.flight``; its base model is
:mod:`bridge.config.base`'s.

The schema checks types, ranges, unknown keys, model names (against folder listings, without
loading JSBSim), the aircraft list against the team, and the failures: reading a scenario stays
cheap. What needs the aircraft models (speed band, wind, airspeed, bank limit, smallest cell,
layer altitudes) is checked by :func:`bridge.loop.preflight.preflight` before a flight; the
schedule physics it uses is in :mod:`flight.schedule`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal, get_args

from pydantic import (
    Field,
    StrictBool,
    StrictInt,
    StrictStr,
    ValidationInfo,
    field_validator,
    model_validator,
)

from bridge.config.base import Number, SectionModel
from bridge.config.errors import FieldProblem, check_vehicle_events
from bridge.config.limits import MAX_FLOWN_TEAM, MAX_STEPS
from flight.catalog import available_models
from flight.envelope import SUPPORTED_MODELS, UNTRIMMED_MODELS

Turbulence = Literal["none", "light", "moderate", "severe"]
TURBULENCE: tuple[Turbulence, ...] = get_args(Turbulence)
"""Values accepted by ``flight.wind.turbulence`` (JSBSim's MIL-F-8785C/Tustin severities)."""


def _problem(path: str, value: Any, accepted: str) -> ValueError:
    """Build the scenario schema's field error."""
    return FieldProblem(path, value, accepted)


MAX_CELL_M = 10_000.0
"""Largest cell: a step lasts cell / V, about 7 minutes of flight for 10 km at 25 m/s (48 000
JSBSim steps per aircraft per planner step)."""

MAX_ALTITUDE_M = 20_000.0
"""Largest base altitude or layer top the schema takes (pre-flight checks each model's ceiling)."""

MAX_STEP_S = 3600.0
"""Longest step the schema takes (pre-flight checks it against the cell and speed band)."""

MAX_FOOTPRINT_M = 100_000.0
"""Largest footprint radius: a sensor that sees 100 km is no longer a cell sensor."""


class WindSpec(SectionModel):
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


class FailureSpec(SectionModel):
    """``[[flight.failures]]``: vehicle ``vehicle`` fails at the start of flight step ``step``."""

    vehicle: StrictInt = Field(
        ge=0, le=MAX_FLOWN_TEAM, description="a vehicle id 0..team.count-1"
    )
    step: StrictInt = Field(
        ge=1, le=MAX_STEPS, description="an integer step 1..steps at which it fails"
    )
    kind: Literal["engine", "guidance"] = Field(
        default="engine",
        description='"engine" (all engines cut: the aircraft glides down) or "guidance" (the '
        "tracking is lost: the aircraft holds its heading and ignores its waypoints)",
    )


class FlightSpec(SectionModel):
    """``[flight]``: fly the planner's cells with JSBSim aircraft (SI units, degrees)."""

    aircraft: Annotated[StrictStr, Field(max_length=200)] | Annotated[
        tuple[Annotated[StrictStr, Field(max_length=200)], ...], Field(max_length=MAX_FLOWN_TEAM)
    ] = Field(
        default="c172x",
        description="a JSBSim model name for every vehicle, or a list with one per vehicle",
    )
    aircraft_dir: StrictStr | None = Field(
        default=None, max_length=4096,
        description="a folder of JSBSim models <name>/<name>.xml (relative to the scenario file)",
    )
    cell_size_m: Number = Field(
        gt=0, le=MAX_CELL_M, description=f"the side of a cell in m, in (0, {MAX_CELL_M:.0f}]"
    )
    airspeed_mps: Number | None = Field(
        default=None, gt=0, le=400,
        description="a true airspeed in m/s in (0, 400] for straight steps (default: derived "
        "from the aircraft's speed band)",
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
        default=300.0, gt=0, le=MAX_ALTITUDE_M,
        description="altitude (m above the area) of the lowest layer, in "
        f"(0, {MAX_ALTITUDE_M:.0f}]",
    )
    layer_spacing_m: Number = Field(
        default=30.0, ge=0, le=1000,
        description="vertical spacing (m) between vehicles' layers, 0..1000",
    )
    min_separation_m: Number = Field(
        default=30.0, ge=0,
        description="the smallest 3D distance (m) kept between two aircraft, >= 0: layer "
        "spacings below it are refused, flown runs count its breaches (default 30 m, about "
        "100 ft, the vertical extent of a near mid-air collision)",
    )
    bank_limit_deg: Number | None = Field(
        default=None, gt=0, lt=90,
        description="a bank limit in degrees (0, 90), at most the aircraft's (the default)",
    )
    dt_step_s: Number | None = Field(
        default=None, gt=0, le=MAX_STEP_S,
        description=f"seconds of flight per planner step in (0, {MAX_STEP_S:.0f}], default "
        "cell/airspeed",
    )
    tolerance_share: Number = Field(
        default=0.6, gt=0, le=1,
        description="waypoint box half-width as a share of half a cell, in (0, 1]",
    )
    footprint_radius_m: Number | None = Field(
        default=None, ge=0, le=MAX_FOOTPRINT_M,
        description=f"a sensor footprint radius in m, 0..{MAX_FOOTPRINT_M:.0f} (default: the "
        "cell under the aircraft)",
    )
    workers: StrictInt = Field(
        default=1, ge=1, le=64, description="processes stepping the aircraft, 1..64"
    )
    wind: WindSpec | None = None
    failures: tuple[FailureSpec, ...] = Field(
        default=(), max_length=MAX_FLOWN_TEAM, description="a list of {vehicle, step, kind}"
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
    def _check_models(self) -> FlightSpec:
        """Every model named is one of the available models (a folder listing, no JSBSim)."""
        names = self.aircraft if isinstance(self.aircraft, tuple) else (self.aircraft,)
        if not names:
            raise _problem("aircraft", [], "a model name or a non-empty list of names")
        known = available_models(self.aircraft_dir)
        if not known:
            raise _problem(
                "aircraft_dir", self.aircraft_dir,
                "a folder of JSBSim models <name>/<name>.xml; this folder has no models",
            )
        for i, name in enumerate(names):
            where = "aircraft" if isinstance(self.aircraft, str) else f"aircraft[{i}]"
            if name not in known:
                raise _problem(where, name, "one of the models: " + _model_list(known, name))
            if self.aircraft_dir is None and name in UNTRIMMED_MODELS:
                raise _problem(
                    where, name,
                    f"a model that loads and trims in level flight ({name} does not in jsbsim "
                    f"1.3.3, measured by benchmarks/model_trims.py); these fly: "
                    + ", ".join(SUPPORTED_MODELS),
                )
        return self

    # ----- team checks and derived ---------------------------------------------------------

    def check_team(self, n: int, steps: int) -> None:
        """Check against the team and run length: one model per vehicle, failures in range."""
        if n > MAX_FLOWN_TEAM:
            raise _problem(
                "team.count", n,
                f"at most {MAX_FLOWN_TEAM} vehicles in a flown run (one JSBSim model each)",
            )
        if isinstance(self.aircraft, tuple) and len(self.aircraft) != n:
            raise _problem(
                "flight.aircraft", list(self.aircraft),
                f"one model name, or a list of {n} names (one per vehicle)",
            )
        check_vehicle_events(self.failures, "flight.failures", n, steps, "one failure per vehicle")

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

    @property
    def wind_speed(self) -> float:
        """Steady wind speed (m/s), 0 without ``[flight.wind]``."""
        return 0.0 if self.wind is None else float(self.wind.speed_mps)


def _model_list(known: list[str], given: str) -> str:
    """Supported (tested) models, then the closest other loadable names and how many there are."""
    import difflib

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
