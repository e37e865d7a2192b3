"""Before a flight: can every turn the planner may order be flown at this cell, speed and bank.

:func:`check_scenario` answers from geometry (docs/model/flight.md, "Validation"): at the
nominal airspeed ``V`` and the bank the trajectory generator plans references to
(:func:`flight.schedule.planning_bank_rad`: ``bank_share`` of the usable bank, the rest
left to the autopilot), a coordinated turn has radius ``R = V**2 / (g tan(bank))``; one
45-degree turn per cell is flyable when each cell edge holds the two tangent lengths
``R tan(22.5 deg)`` (straight edges flown at ``V``, diagonal edges at ``sqrt(2) V``), and the
smallest such cell is reported (:func:`flight.schedule.smallest_cell`). Both read the models as
:func:`bridge.loop.preflight.preflight` measured them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bridge.config.flight import FlightSpec
from bridge.config.scenario import InputError, Scenario
from bridge.loop.preflight import FlightProfile, preflight
from flight.envelope import SUPPORTED_MODELS, turn_radius
from flight.schedule import DIAGONAL, STALL_MARGIN, schedule_lag, smallest_cell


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
    """Return ``scenario.flight``; a scenario without one is refused (InputError)."""
    if scenario.flight is None:
        raise InputError(
            f"{scenario.name}: no [flight] section to validate; expected a scenario with one "
            "(validate checks that the aircraft can fly the planner's turns; grid-only runs "
            "need no check)"
        )
    return scenario.flight


def check_scenario(scenario: Scenario, profile: FlightProfile | None = None) -> list[ModelCheck]:
    """Geometric check of every model in ``scenario.flight`` with its pre-flight ``profile``.

    Without a ``profile`` :func:`preflight` runs here (InputError without ``[flight]``).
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


def tested_in_flight(model: str, spec: FlightSpec) -> bool:
    """Whether ``model`` flies on tuned limits and gains (a bundled one of ``SUPPORTED_MODELS``)."""
    return model in SUPPORTED_MODELS and spec.aircraft_dir is None
