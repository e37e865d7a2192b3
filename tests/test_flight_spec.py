"""The ``[flight]`` section: cells sized for the planning bank, team checks, one-line errors."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import pytest

from bridge.closed_loop import TRAJECTORY_SETTINGS
from bridge.flight_spec import (
    FlightSpec,
    planning_bank_rad,
    schedule_cell,
    smallest_cell,
)
from bridge.scenario import ScenarioError, scenario_from_dict
from bridge.validate import check_scenario
from flight.envelope import envelope_for
from flight.trajectory import FlightLimits, TrajectorySettings

QUICKSTART = Path(__file__).resolve().parent.parent / "scenarios" / "quickstart.toml"


def _data(**flight: Any) -> dict[str, Any]:
    """Return the quickstart scenario as a dict, ``[flight]`` keys overridden (None drops one)."""
    with QUICKSTART.open("rb") as f:
        data = tomllib.load(f)
    section = dict(data["flight"])
    for key, value in flight.items():
        if value is None:
            section.pop(key, None)
        else:
            section[key] = value
    data["flight"] = section
    return data


def _spec(**flight: Any) -> FlightSpec:
    spec = scenario_from_dict(_data(**flight)).flight
    assert spec is not None
    return spec


def test_planning_bank_is_the_generators_share_of_the_usable_bank() -> None:
    env = envelope_for("c172x")
    limits = FlightLimits.from_envelope(env, TrajectorySettings(**TRAJECTORY_SETTINGS))
    assert planning_bank_rad(env) == pytest.approx(limits.bank_max_rad, rel=1e-12)
    assert planning_bank_rad(env) < env.usable_bank_rad
    assert planning_bank_rad(env, {"bank_share": 1.0}) == pytest.approx(env.usable_bank_rad)


def test_cells_are_sized_for_the_planning_bank_not_the_usable_one() -> None:
    # At 30 m/s and a 20-degree limit the turn (not the schedule lag) sets the cell size.
    v, bank = 30.0, math.radians(20.0)
    spec = _spec(airspeed_mps=v, bank_limit_deg=20.0, cell_size_m=400.0)
    env = spec.envelope("c172x")
    plan = planning_bank_rad(env)
    assert plan == pytest.approx(TrajectorySettings().bank_share * bank)
    need = max(smallest_cell(v, plan), schedule_cell(v, float(spec.tolerance_share)))
    assert need > smallest_cell(v, bank) + 20.0  # the planning bank matters here
    assert spec.smallest_cell_for("c172x") == pytest.approx(need, rel=1e-6)
    (check,) = check_scenario(scenario_from_dict(_data(
        airspeed_mps=v, bank_limit_deg=20.0, cell_size_m=400.0)))
    assert check.bank_deg == pytest.approx(math.degrees(plan))
    assert check.usable_bank_deg == pytest.approx(20.0)
    assert check.turn_cell_m == pytest.approx(smallest_cell(v, plan))
    assert check.min_cell_m == pytest.approx(need, rel=1e-6) and check.flyable
    # A cell the full usable bank would fly but the planned bank would not is refused.
    between = math.ceil(smallest_cell(v, bank)) + 10
    with pytest.raises(ScenarioError, match=rf"flight.cell_size_m = {between}: expected at least "
                       rf"{math.ceil(need - 1e-6)} m") as err:
        scenario_from_dict(_data(airspeed_mps=v, bank_limit_deg=20.0, cell_size_m=between))
    assert f"{math.degrees(plan):.1f} deg bank references are planned to" in str(err.value)
