import math
import pickle
from pathlib import Path

import numpy as np
import pytest

from flight.aircraft import Aircraft
from flight.aircraft_state import (
    GUIDANCE_COLUMN,
    SAMPLE_COLUMN,
    AircraftLost,
    GuidanceSample,
    LostStatus,
    Sample,
)
from flight.envelope import SUPPORTED_MODELS, envelope_for
from flight.local_frame import LocalFrame
from flight.models import FT, UnknownModelError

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
    assert fast.east == pytest.approx(s.east, abs=0.05)
    assert fast.north == pytest.approx(s.north, abs=0.05)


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


def test_aircraft_lost_crosses_a_process_boundary_with_its_status() -> None:
    """A worker's AircraftLost pickles to the same type, status and message."""
    err = AircraftLost(LostStatus("stall", 12.5, "alpha 20.0 deg"))
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is AircraftLost
    assert back.status == err.status and str(back) == str(err)


def test_named_sample_fields_are_what_the_aircraft_reports() -> None:
    """Each named field of ``sample`` equals the same quantity of ``state`` and of JSBSim."""
    aircraft = Aircraft("c172x", FRAME)
    aircraft.trim(0.0, 0.0, 300.0, 0.3, 50.0)
    c = aircraft.trim_controls
    aircraft.set_controls(c.aileron + 0.1, c.elevator - 0.05, c.rudder, c.throttle)
    aircraft.step(round(1.5 / aircraft.dt))  # rolling and pitching: rates are not zero
    s = aircraft.sample()
    st = aircraft.state
    assert isinstance(s, Sample)
    for name in ("time", "lat", "lon", "alt", "v_east", "v_north", "v_up", "roll", "pitch",
                 "airspeed", "load_factor", "alpha"):  # fmt: skip
        assert getattr(s, "t" if name == "time" else name) == getattr(st, name), name
    assert s.heading % (2 * math.pi) == st.heading
    for name in ("east", "north", "up"):  # fast linearised ENU against the exact one
        assert getattr(s, name) == pytest.approx(getattr(st, name), abs=0.05), name
    fdm = aircraft.fdm
    assert s.p == fdm["velocities/p-rad_sec"] and s.r == fdm["velocities/r-rad_sec"]
    assert s.beta == fdm["aero/beta-rad"]
    assert s.h_agl == pytest.approx(st.up, abs=0.05)  # flat terrain at the frame origin
    assert s.v_up == -fdm["velocities/v-down-fps"] * FT  # up is minus JSBSim's down
    assert abs(s.p) > 0.01 and abs(s.v_up) > 0.01
    stacked = np.array([s, aircraft.sample()])  # columns by name
    assert stacked.shape[1] == len(SAMPLE_COLUMN)
    assert np.all(stacked[:, SAMPLE_COLUMN["airspeed"]] == s.airspeed)


def test_guidance_read_agrees_with_the_full_sample() -> None:
    aircraft = Aircraft("c172x", FRAME)
    aircraft.trim(0.0, 0.0, 300.0, 0.3, 50.0)
    c = aircraft.trim_controls
    aircraft.set_controls(c.aileron + 0.1, c.elevator - 0.05, c.rudder, c.throttle)
    aircraft.step(round(1.5 / aircraft.dt))  # rolling and pitching: rates are not zero
    full = aircraft.sample()
    fast = aircraft.guidance_sample()
    assert isinstance(fast, GuidanceSample)
    shared = [name for name in GuidanceSample._fields if name in Sample._fields]
    assert len(shared) == len(GuidanceSample._fields) - 2  # all but gamma and roll_rate
    for name in shared:
        assert getattr(fast, name) == pytest.approx(getattr(full, name), rel=1e-12, abs=1e-12), name
    phi, theta, p, q, r = full.roll, full.pitch, full.p, full.q, full.r
    euler_rate = p + math.tan(theta) * (q * math.sin(phi) + r * math.cos(phi))
    assert abs(euler_rate) > 0.01
    assert fast.roll_rate == pytest.approx(euler_rate, rel=1e-9)
    assert fast.gamma == pytest.approx(math.asin(full.v_up / full.airspeed), abs=1e-9)
    assert list(GUIDANCE_COLUMN) == list(GuidanceSample._fields)


def test_tick_is_command_step_and_read_in_one_call() -> None:
    """``tick`` gives exactly what ``set_controls``, ``step`` and ``guidance_sample`` give."""
    one, two = Aircraft("c172x", FRAME), Aircraft("c172x", FRAME)
    for aircraft in (one, two):
        aircraft.trim(0.0, 0.0, 300.0, 0.3, 50.0)
    c = one.trim_controls
    for k in range(30):  # rolling, pitching, then throttle and aileron past their ranges
        cmd = (c.aileron + 0.02 * k, c.elevator - 0.01 * k, c.rudder, c.throttle + 0.05 * k)
        sample, lost = one.tick(*cmd, 12)
        two.set_controls(*cmd)
        assert two.step(12) == lost
        assert sample == two.guidance_sample()
        assert isinstance(sample, GuidanceSample)
    assert one.fdm["fcs/throttle-cmd-norm"] == 1.0
    lost = None
    for _ in range(600):  # power off, stick back: the loss check sees the same loss
        sample, lost = one.tick(c.aileron, -0.6, c.rudder, 0.0, 12)
        two.set_controls(c.aileron, -0.6, c.rudder, 0.0)
        assert two.step(12) == lost
        assert sample == two.guidance_sample()
        if lost is not None:
            break
    assert lost is not None
    with pytest.raises(AircraftLost):
        one.tick(c.aileron, -0.6, c.rudder, 0.0, 12)


def test_has_model_agrees_with_the_listing(tmp_path: Path) -> None:
    """One file check says what the folder listing says, bundled models and a folder of ours."""
    from flight.catalog import available_models, has_model

    names = available_models()
    assert "c172x" in names and all(has_model(m) for m in names)
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "mine.xml").write_text("<fdm_config/>")
    (tmp_path / "empty").mkdir()
    (tmp_path / "loose.xml").write_text("<fdm_config/>")
    assert available_models(tmp_path) == ["mine"]
    for name in ("mine", "empty", "loose", "", ".", "..", "mine/../mine", "c172x"):
        assert has_model(name, tmp_path) == (name in available_models(tmp_path)), name
    assert not has_model("c172x", tmp_path / "missing")
