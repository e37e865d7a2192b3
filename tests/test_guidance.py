import copy
import math

import numpy as np
import pytest

from flight.aircraft import Aircraft
from flight.arcs import arc_reference
from flight.autopilot_laws import LawConstants
from flight.checks import track_report
from flight.envelope import SUPPORTED_MODELS, envelope_for, min_cell_size
from flight.guidance import Autopilot, GuidanceLoop, LockstepState, lockstep_commands
from flight.local_frame import LocalFrame
from flight.path_segments import StackedSegments
from flight.reference import Reference
from flight.trajectory_settings import FlightLimits, TrajectorySettings

FRAME = LocalFrame(47.0, 8.0, 400.0)


def _fly(model: str, turns: list[int], until: float | None = None, full_bank: bool = False):
    """Fly arcs at the planning bank (the generator's share of the usable bank), or the full."""
    env = envelope_for(model)
    v = env.v_cruise_mps
    planning = FlightLimits.from_envelope(env, TrajectorySettings()).bank_max_rad
    bank = env.usable_bank_rad if full_bank else planning
    cell = min_cell_size(v, bank)
    ref = arc_reference(turns, cell, v, bank, up_m=300.0)
    aircraft = Aircraft(model, FRAME)
    aircraft.trim(ref.east[0], ref.north[0], 300.0, ref.heading[0], v)
    flown = Autopilot(aircraft).fly(ref, ref.t[-1] if until is None else until)
    return env, cell, ref, flown


def test_c172x_flies_scheduled_45_degree_turns_at_the_smallest_cell() -> None:
    turns = [0, 1, 0, -1, -1, 0, 1, 1, 0, -1, 1, 0]
    env, cell, ref, flown = _fly("c172x", turns)
    assert flown.lost is None
    assert flown.t[-1] == pytest.approx(ref.t[-1], abs=0.06)
    report = track_report(flown, ref, env)
    assert report.cross_track_p95_m < 0.15 * cell, report
    assert report.timing_p95_s < 2.0, report
    assert report.within_envelope, report
    # it really turned: 45-degree turns at the planning bank, 0.85 * 45 degrees
    assert math.degrees(report.max_bank_rad) > 36.0


@pytest.mark.parametrize("model", SUPPORTED_MODELS)
def test_bank_stays_within_the_limit_when_the_reference_uses_all_of_it(model: str) -> None:
    # Arcs at the full usable bank leave the guidance nothing to correct with: the bank command
    # saturates at 0.95 of the limit and the roll loop must not overshoot past the limit.
    env, _, ref, flown = _fly(model, [0, 1, 1, -1, -1, 1, 0], full_bank=True)
    assert flown.lost is None
    report = track_report(flown, ref, env)
    assert report.within_envelope, report
    assert report.max_bank_rad <= 0.97 * env.usable_bank_rad, math.degrees(report.max_bank_rad)


@pytest.mark.parametrize("model", SUPPORTED_MODELS)
def test_every_supported_aircraft_flies_a_turn(model: str) -> None:
    env, cell, ref, flown = _fly(model, [0, 0, 1, 0])
    assert flown.lost is None
    report = track_report(flown, ref, env)
    assert report.cross_track_p95_m < 0.15 * cell, report
    assert report.within_envelope, report
    heading_change = (flown.heading[-1] - flown.heading[0] + math.pi) % (2 * math.pi) - math.pi
    assert math.degrees(heading_change) == pytest.approx(45.0, abs=5.0)
    assert np.all(np.abs(flown.up - 300.0) < 15.0)


# Golden values: a c172x, trimmed at (0, 0, 300) m heading north at 50 m/s, follows a
# reference that turns 45 degrees right at the planning bank (0.85 * 45 deg, cell sized for
# it), guidance at its default 10 Hz; position after 20 s. Deterministic (JSBSim and the
# autopilot have no randomness); the tolerance absorbs JSBSim version-level numerical drift.
GOLDEN_20S = (528.42, 796.12, 298.48)
GOLDEN_TOL_M = 2.0


def test_short_flight_matches_golden_position() -> None:
    *_, flown = _fly("c172x", [0, 1, 0], until=20.0)
    got = (flown.east[-1], flown.north[-1], flown.up[-1])
    diff = max(abs(a - b) for a, b in zip(got, GOLDEN_20S, strict=True))
    assert diff < GOLDEN_TOL_M, (
        f"position after 20 s {got}, golden {GOLDEN_20S}, off by {diff:.2f} m"
    )


def test_autopilot_rejects_a_rate_that_does_not_divide() -> None:
    aircraft = Aircraft("c172x", FRAME)
    aircraft.trim(0.0, 0.0, 300.0, 0.0, 50.0)
    with pytest.raises(ValueError, match="guidance_hz"):
        Autopilot(aircraft, guidance_hz=50.0)


def test_flying_past_the_reference_end_continues_straight() -> None:
    aircraft = Aircraft("c172x", FRAME)
    aircraft.trim(0.0, 0.0, 300.0, 0.0, 50.0)
    t = np.linspace(0.0, 5.0, 11)
    ref = Reference(t, np.zeros(11), 50.0 * t, np.full(11, 300.0), np.zeros(11), np.zeros(11),
                    np.full(11, 50.0))  # fmt: skip
    flown = Autopilot(aircraft).fly(ref, 15.0)
    assert flown.t[-1] == pytest.approx(15.0, abs=0.06)
    assert abs(flown.east[-1]) < 5.0
    assert flown.north[-1] == pytest.approx(750.0, rel=0.02)


def test_a_slow_aircraft_asked_to_climb_and_turn_trades_height_and_bank_for_speed() -> None:
    """Envelope protection keeps a slow aircraft above the stall speed of its turn.

    A c172x trimmed at its stall margin is given a reference 60 m above it in 40-degree turns
    at that speed (whose stall speed, 1.14 v_min, is close to the speed asked): the bank is held
    below the turn's stall limit and the climb is given up while the airspeed is short.
    """
    env = envelope_for("c172x")
    v = 1.2 * env.v_min_mps  # the trajectory generator's lowest speed
    bank = math.radians(40.0)  # stall speed in the turn: v_min / sqrt(cos 40) = 1.14 v_min
    ref = arc_reference([0, 1, 1, 1, 1, 1, 1, 1, 1], 250.0, v, bank, up_m=360.0)
    aircraft = Aircraft("c172x", FRAME)
    aircraft.trim(ref.east[0], ref.north[0], 300.0, ref.heading[0], v)
    flown = Autopilot(aircraft).fly(ref, ref.t[-1])
    assert flown.lost is None
    assert float(flown.airspeed.min()) > env.v_min_mps
    # never slower than the stall speed of the bank flown (without protection: 0.83 of it,
    # and 20.9 m/s, below v_min, on this reference)
    turn_stall_margin = flown.airspeed * np.sqrt(np.cos(flown.bank)) / env.v_min_mps
    assert float(turn_stall_margin.min()) > 1.0


def _recorded_ticks(model: str, turns: list[int], ticks: int):
    """Fly arcs with a GuidanceLoop; return it and every third tick's read and loop state."""
    env = envelope_for(model)
    v = env.v_cruise_mps
    bank = FlightLimits.from_envelope(env, TrajectorySettings()).bank_max_rad
    ref = arc_reference(turns, min_cell_size(v, bank), v, bank, up_m=300.0)
    aircraft = Aircraft(model, FRAME)
    aircraft.trim(ref.east[0], ref.north[0], 300.0, ref.heading[0], v)
    autopilot = Autopilot(aircraft)
    loop = GuidanceLoop(autopilot, ref, ref.t[-1])
    s, rows = aircraft.guidance_sample(), []
    for i in range(ticks):
        if i % 3 == 0:
            rows.append((s, (loop.j, loop.k, loop.m, loop.i_roll, loop.i_n, loop.i_speed)))
        s, lost = aircraft.tick(*loop.commands(s), autopilot.steps_per_tick)
        assert lost is None
    return loop, rows


def test_lockstep_laws_match_the_one_aircraft_loop() -> None:
    # n aircraft of two models on references of different lengths, at recorded states and at
    # the same states made slow (envelope protection) and low: the array laws give the
    # commands, cursors and integrators the float loop gives each one alone.
    cases = []
    for model, turns in (("c172x", [0, 1, -1, 0]), ("t6texan2", [0, -1, 1, 1, 0, 0])):
        loop, rows = _recorded_ticks(model, turns, 240)
        for s, state in rows:
            cases.append((loop, s, state))
            slow = s._replace(airspeed=0.8 * loop.c.v_protect, up=s.up - 40.0)
            cases.append((loop, slow, state))
    expected = []
    for loop, s, state in cases:
        one = copy.copy(loop)
        one.j, one.k, one.m, one.i_roll, one.i_n, one.i_speed = state
        cmd = one.commands(s)
        expected.append((*cmd, one.j, one.k, one.m, one.i_roll, one.i_n, one.i_speed))
    c = LawConstants.stack([loop.c for loop, _, _ in cases])
    segments = StackedSegments.of([loop.seg for loop, _, _ in cases])
    columns = list(zip(*(state for _, _, state in cases), strict=True))
    st = LockstepState(*(np.array(col, dtype=np.int64) for col in columns[:3]),
                       *(np.array(col, dtype=np.float64) for col in columns[3:]))  # fmt: skip
    reads = np.array([s for _, s, _ in cases], dtype=np.float64).T
    out = lockstep_commands(c, segments, reads, st, cases[0][0].window)
    got = np.array([*out, st.j, st.k, st.m, st.i_roll, st.i_n, st.i_speed]).T
    want = np.array(expected)
    assert np.ptp(want[:, 4]) > 0 and np.ptp(want[:, 3]) > 0  # the cursors and throttle move
    np.testing.assert_array_equal(got[:, 4:7], want[:, 4:7])
    np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-12)
