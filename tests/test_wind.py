"""Flying in wind: references planned in the steady wind, and flown searches that lose nothing.

Real CasADi, JSBSim and planner; also the schedule band a wind narrows and the winds refused.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bridge.config.scenario import InputError, Scenario, load_scenario, scenario_from_dict
from bridge.loop.closed_loop import fly_search
from bridge.loop.preflight import preflight
from flight.envelope import Envelope
from flight.pursuit import pursuit_rollout
from flight.reference import TimedWaypoints
from flight.routes import turn_route
from flight.trajectory import TrajectoryGenerator
from flight.trajectory_settings import TrajectorySettings
from flight.vehicle import Wind, wind_vector

ENV = Envelope("c172x-like", math.radians(30), math.radians(15), 25.0, 60.0, 35.0, 3.8)
SETTINGS = TrajectorySettings(time_budget_s=2.0, bank_share=1.0)
WIND = (3.2, -2.4)  # m/s: the air mass moving east-south-east at 4 m/s
SPEED = 37.0  # m/s over the ground on straight steps: 300 m cells, 33-41 m/s through the air


def test_wind_vector_is_the_velocity_the_air_moves_to() -> None:
    e, n = wind_vector(Wind(10.0, math.radians(270.0)))  # from the west: blows east
    assert e == pytest.approx(10.0) and n == pytest.approx(0.0, abs=1e-12)
    e, n = wind_vector(Wind(4.0, math.radians(0.0)))  # from the north: blows south
    assert e == pytest.approx(0.0, abs=1e-12) and n == pytest.approx(-4.0)


def _plan_route(wind: tuple[float, float]) -> tuple[TrajectoryGenerator, list[Any], TimedWaypoints]:
    """Plan a turning 300 m cell route step by step from the planned states; return the refs."""
    route = turn_route(np.array([0, 1, 1, 0, -1, -1, -1, 0, 1]), 300.0, 300.0 / SPEED)
    gen = TrajectoryGenerator(ENV, SETTINGS, wind_en=wind)
    # start moving north over the ground: crabbed into the wind
    psi0 = -math.asin(wind[0] / SPEED)
    state = np.array([0.0, 0.0, psi0, 0.0, SPEED - wind[1]])
    refs, t0 = [], 0.0
    for i in range(len(route.time) - 1):
        ref = gen.plan(t0, *state, route)
        refs.append(ref)
        t0 = float(route.time[i])
        s = ref.sample(t0)
        state = np.array([s["east"], s["north"], s["heading"], s["bank"], s["airspeed"]])
    return gen, refs, route


def test_references_in_wind_reach_every_box_over_the_ground_within_the_envelope() -> None:
    gen, refs, route = _plan_route(WIND)
    assert gen.stats.fallbacks == 0, gen.stats.fallback_reasons
    for ref in refs:
        assert ref.course is not None
        # kinematics: ground velocity = air velocity + wind (finite differences of RK4 samples)
        dt = np.diff(ref.t)
        mid = 0.5 * (ref.airspeed[1:] + ref.airspeed[:-1])
        psi = np.unwrap(ref.heading)
        psi_mid = 0.5 * (psi[1:] + psi[:-1])
        ve = np.diff(ref.east) / dt
        vn = np.diff(ref.north) / dt
        assert np.allclose(ve, mid * np.sin(psi_mid) + WIND[0], atol=0.3)
        assert np.allclose(vn, mid * np.cos(psi_mid) + WIND[1], atol=0.3)
        # the course is the ground velocity's direction, and differs from the heading (crab)
        ground = np.arctan2(ve, vn)
        course_mid = np.angle(np.exp(1j * ref.course[1:]) + np.exp(1j * ref.course[:-1]))
        assert np.allclose(np.angle(np.exp(1j * (ground - course_mid))), 0.0, atol=0.02)
        crab = np.angle(np.exp(1j * (ref.course - ref.heading)))
        assert np.abs(crab).max() > math.radians(3.0)
        assert np.all(np.abs(ref.bank) <= gen.limits.bank_max_rad * (1 + 1e-6))
        for p, t, tol in zip(route.position, route.time, route.tolerance, strict=True):
            if ref.t[0] + 1e-9 < t <= ref.t[-1] + 1e-9:
                s = ref.sample(float(t))
                assert max(abs(s["east"] - p[0]), abs(s["north"] - p[1])) <= tol + 0.05


def test_still_air_references_carry_no_course_and_are_unchanged_by_a_zero_wind() -> None:
    _, calm, _ = _plan_route((0.0, 0.0))
    route = turn_route(np.array([0, 1, 1, 0, -1]), 250.0, 250.0 / 35.0)
    default = TrajectoryGenerator(ENV, SETTINGS).plan(
        0.0, 0.0, 0.0, 0.0, 0.0, 35.0, route
    )
    zero = TrajectoryGenerator(ENV, SETTINGS, wind_en=(0.0, 0.0)).plan(
        0.0, 0.0, 0.0, 0.0, 0.0, 35.0, route
    )
    assert all(ref.course is None for ref in calm)
    assert np.array_equal(default.east, zero.east) and np.array_equal(default.track, zero.heading)


def test_pursuit_fallback_crabs_into_a_crosswind_and_makes_the_waypoint() -> None:
    gen = TrajectoryGenerator(ENV, SETTINGS)
    x0 = np.array([0.0, 0.0, 0.0, 0.0, 35.0])
    times = np.linspace(0.0, 40.0, 401)
    wp = np.array([[0.0, 1400.0]])
    xs = pursuit_rollout(x0, times, wp, np.array([40.0]), gen.limits, wind=(10.0, 0.0))
    # arrives near the waypoint on time although the wind pushes east at 10 m/s
    assert math.hypot(xs[0, -1] - wp[0, 0], xs[1, -1] - wp[0, 1]) < 60.0
    # holding the course means heading into the wind: about -asin(10 / V) from north
    psi_end = (xs[2, -1] + math.pi) % (2 * math.pi) - math.pi
    assert psi_end == pytest.approx(-math.asin(10.0 / xs[4, -1]), abs=math.radians(4.0))
    assert np.all(np.abs(xs[3]) <= gen.limits.bank_max_rad + 1e-12)


@pytest.fixture
def windy(tmp_path: Path, tiny_flight_toml: Callable[..., str]) -> Callable[..., Scenario]:
    """Read the tiny two-c172x flown search (conftest) with ``wind`` appended to ``[flight]``."""

    def make(wind: str, cell: float = 300.0) -> Scenario:
        path = tmp_path / "wind.toml"
        path.write_text(tiny_flight_toml("wind", 40, flight=wind, cell=cell), encoding="utf-8")
        return load_scenario(path)

    return make


def test_wind_narrows_the_schedule_band_the_airspeed_is_derived_in(
    windy: Callable[..., Scenario],
) -> None:
    calm = preflight(windy("", cell=420.0))
    spec = preflight(windy("[flight.wind]\nspeed_mps = 10.0\n", cell=420.0))
    lo, hi = spec.speed_band
    assert calm.speed_band == spec.speed_band
    assert spec.schedule_band == pytest.approx((lo + 10.0, hi - 10.0))
    v = spec.airspeed_mps
    # straight downwind steps keep the stall margin, diagonal upwind ones stay below v_max
    assert v - 10.0 >= lo - 1e-9 and math.sqrt(2.0) * v + 10.0 <= hi + 1e-9


def test_flown_search_in_strong_wind_flies_every_visit_and_loses_nothing(
    windy: Callable[..., Scenario],
) -> None:
    """10 m/s from the north, light turbulence, 4 x 3 cells of 420 m: every visit is flown.

    Before the generator planned in the wind (still air, the autopilot absorbing the drift),
    this flight missed 5 % of its visits with 3 generator fallbacks, and the shipped 6 m/s wind
    scenario lost an aircraft over the area's edge.
    """
    scenario = windy(
        '[flight.wind]\nspeed_mps = 10.0\nfrom_deg = 0.0\nturbulence = "light"\n', cell=420.0
    )
    record = fly_search(scenario)
    assert record.losses == []
    assert record.visit_flown.mean() >= 0.995
    assert int(record.fallback_steps.sum()) <= 1
    # the realised bank stays inside the envelope with the wind's extra demand
    assert record.envelope["realised"]["max_bank_deg"] <= record.envelope["limits"]["bank_deg"]


@pytest.mark.parametrize(
    ("flight", "expected"),
    [
        ({"wind": {"speed_mps": 12.0}},
         "flight.wind.speed_mps = 12.0: expected at most 11.89 m/s for c172x"),
        ({"airspeed_mps": 28.0, "wind": {"speed_mps": 6.0}},
         "flight.airspeed_mps = 28.0: expected a speed in [31.84, 41.90] m/s for c172x, in 6 m/s "
         "wind"),
        ({"cell_size_m": 300.0, "wind": {"speed_mps": 8.0}},
         "flight.cell_size_m = 300.0: expected at least 328 m"),
    ],
)
def test_winds_the_aircraft_cannot_keep_the_schedule_in_are_refused(
    flight: dict[str, Any], expected: str
) -> None:
    data: dict[str, Any] = {
        "name": "w", "seed": 1, "steps": 5, "area": {"lx": 4, "ly": 3},
        "sensor": {"eta": 0.5, "C": 0.02}, "team": {"count": 2, "layout": "south-edge"},
        "strategy": {"kind": "greedy"}, "flight": {"cell_size_m": 420.0} | flight,
    }
    with pytest.raises(InputError) as err:
        preflight(scenario_from_dict(data))
    assert expected in str(err.value), str(err.value)
    assert "\n" not in str(err.value).strip()


@pytest.mark.parametrize("planned", [True, False])
def test_wind_planned_false_leaves_the_generator_in_still_air(
    windy: Callable[..., Scenario], planned: bool
) -> None:
    from bridge.build import build_team
    from bridge.loop.setup import flight_setup, vehicle_setups
    from flight.vehicle import VehicleStack

    wind = f"[flight.wind]\nspeed_mps = 6.0\nfrom_deg = 90.0\nplanned = {str(planned).lower()}\n"
    scenario = windy(wind)
    setup = flight_setup(scenario)
    assert setup.wind is not None and setup.wind.planned is planned
    stack = VehicleStack(vehicle_setups(setup, build_team(scenario))[0])
    expected = (-6.0, 0.0) if planned else (0.0, 0.0)
    assert stack.generator.wind == pytest.approx(expected, abs=1e-9)
    # the aircraft flies in the wind either way (JSBSim's atmosphere)
    assert stack.aircraft.fdm["atmosphere/wind-east-fps"] == pytest.approx(-6.0 / 0.3048)
    # references are kept KEEP_IN_M inside area-plus-margin, where aircraft are lost
    from bridge.loop.closed_loop import KEEP_IN_M

    e0, e1, n0, n1 = setup.frame.flyable_bounds()
    assert stack.generator.keep_in == pytest.approx(
        (e0 + KEEP_IN_M, e1 - KEEP_IN_M, n0 + KEEP_IN_M, n1 - KEEP_IN_M)
    )
