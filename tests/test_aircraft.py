import math

import pytest

from flight.aircraft import Aircraft, AircraftLost
from flight.envelope import SUPPORTED_MODELS, envelope_for
from flight.frame import LocalFrame
from flight.models import UnknownModelError

FRAME = LocalFrame(47.0, 8.0, 400.0)


@pytest.mark.parametrize("model", SUPPORTED_MODELS)
def test_every_supported_aircraft_trims_and_holds_level_flight(model: str) -> None:
    env = envelope_for(model)
    assert env.v_min_mps < env.v_cruise_mps <= env.v_max_mps
    aircraft = Aircraft(model, FRAME)
    start = aircraft.trim(100.0, -50.0, 300.0, math.radians(60.0), env.v_cruise_mps)
    assert start.east == pytest.approx(100.0, abs=0.01)
    assert start.up == pytest.approx(300.0, abs=0.01)
    assert start.airspeed == pytest.approx(env.v_cruise_mps, rel=1e-3)
    aircraft.step(round(10.0 / aircraft.dt))  # 10 s hands off
    s = aircraft.state
    assert aircraft.lost is None
    assert s.time == pytest.approx(10.0, abs=0.02)
    assert abs(s.up - 300.0) < 10.0
    assert abs(math.degrees(s.roll)) < 5.0
    assert abs(math.degrees(s.heading) - 60.0) < 5.0
    assert s.airspeed == pytest.approx(env.v_cruise_mps, rel=0.03)
    assert s.load_factor == pytest.approx(1.0, abs=0.1)
    travelled = math.hypot(s.east - 100.0, s.north + 50.0)
    assert travelled == pytest.approx(10.0 * env.v_cruise_mps, rel=0.05)
    fast = aircraft.sample()
    assert fast[1] == pytest.approx(s.east, abs=0.05)
    assert fast[2] == pytest.approx(s.north, abs=0.05)


def test_unknown_model_names_the_available_ones() -> None:
    with pytest.raises(UnknownModelError, match=r"'no-such-plane'.*available: .*c172x"):
        Aircraft("no-such-plane", FRAME)


def test_stalled_aircraft_is_lost_and_refuses_to_step() -> None:
    aircraft = Aircraft("c172x", FRAME)
    aircraft.trim(0.0, 0.0, 1000.0, 0.0, 40.0)
    c = aircraft.trim_controls
    aircraft.set_controls(c.aileron, -0.6, c.rudder, 0.0)  # power off, stick back
    for _ in range(60 * 20):
        if aircraft.step(6) is not None:
            break
    lost = aircraft.lost
    assert lost is not None and lost.reason == "stall"
    assert 0.0 < lost.time_s < 60.0
    with pytest.raises(AircraftLost, match="stall") as info:
        aircraft.step()
    assert info.value.status == lost


def test_diving_aircraft_hits_the_floor() -> None:
    aircraft = Aircraft("c172x", FRAME, floor_m=20.0)
    aircraft.trim(0.0, 0.0, 200.0, 0.0, 50.0)
    c = aircraft.trim_controls
    aircraft.set_controls(c.aileron, 0.5, c.rudder, c.throttle)  # nose down
    for _ in range(60 * 20):
        if aircraft.step(6) is not None:
            break
    lost = aircraft.lost
    assert lost is not None and lost.reason == "ground"
    assert aircraft.state.up < 25.0
    with pytest.raises(AircraftLost, match="ground"):
        aircraft.step(1)


def test_leaving_the_altitude_band_is_a_loss() -> None:
    aircraft = Aircraft("c172x", FRAME, altitude_band_m=(250.0, 350.0))
    aircraft.trim(0.0, 0.0, 300.0, 0.0, 50.0)
    c = aircraft.trim_controls
    aircraft.set_controls(c.aileron, 0.3, c.rudder, c.throttle)
    for _ in range(60 * 20):
        if aircraft.step(6) is not None:
            break
    assert aircraft.lost is not None and aircraft.lost.reason == "altitude band"


def test_bad_altitude_band_is_rejected() -> None:
    with pytest.raises(ValueError, match="altitude_band_m"):
        Aircraft("c172x", FRAME, altitude_band_m=(300.0, 100.0))


def test_guidance_read_agrees_with_the_full_sample() -> None:
    aircraft = Aircraft("c172x", FRAME)
    aircraft.trim(0.0, 0.0, 300.0, 0.3, 50.0)
    c = aircraft.trim_controls
    aircraft.set_controls(c.aileron + 0.1, c.elevator - 0.05, c.rudder, c.throttle)
    aircraft.step(round(1.5 / aircraft.dt))  # rolling and pitching: rates are not zero
    full = aircraft.sample()
    fast = aircraft.guidance_sample()
    # t, east, north, up, v_east, v_north | roll, heading, airspeed, beta, load factor | geodetic
    pairs = [(0, 0), (1, 1), (2, 2), (3, 3), (4, 4), (5, 5), (7, 7), (9, 9), (10, 13), (11, 15),
             (12, 16), (13, 18), (14, 19), (15, 20)]  # fmt: skip
    for i_fast, i_full in pairs:
        assert fast[i_fast] == pytest.approx(full[i_full], rel=1e-12, abs=1e-12), (i_fast, i_full)
    phi, theta, p, q, r = full[7], full[8], full[10], full[11], full[12]
    euler_rate = p + math.tan(theta) * (q * math.sin(phi) + r * math.cos(phi))
    assert abs(euler_rate) > 0.01
    assert fast[8] == pytest.approx(euler_rate, rel=1e-9)
    assert fast[6] == pytest.approx(math.asin(full[6] / full[13]), abs=1e-9)
