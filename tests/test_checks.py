import math

import numpy as np
import pytest

from flight.checks import cross_track, track_report
from flight.envelope import Envelope
from flight.guidance import FlownTrack
from flight.reference import Reference

ENV = Envelope("test", math.radians(45.0), math.radians(30.0), 20.0, 60.0, 50.0, 3.8)


def _straight_reference(n: int = 101) -> Reference:
    t = np.linspace(0.0, 10.0, n)
    return Reference(t, np.zeros(n), 50.0 * t, np.full(n, 300.0), np.zeros(n), np.zeros(n),
                     np.full(n, 50.0))  # fmt: skip


def _track(t, east, north, heading, bank, airspeed, load) -> FlownTrack:
    n = len(t)
    return FlownTrack(t=t, east=east, north=north, up=np.full(n, 300.0), heading=heading,
                      bank=bank, airspeed=airspeed, load_factor=load, lat=np.zeros(n),
                      lon=np.zeros(n), alt=np.zeros(n))  # fmt: skip


def test_offset_and_late_track_gives_known_errors() -> None:
    ref = _straight_reference()
    t = np.linspace(0.0, 10.0, 51)
    # 7 m east of the path and 1 s late (50 m behind the schedule)
    flown = _track(t, np.full(51, 7.0), 50.0 * (t - 1.0), np.zeros(51), np.zeros(51),
                   np.full(51, 50.0), np.ones(51))  # fmt: skip
    dist, timing = cross_track(flown, ref)
    inside = 50.0 * (t - 1.0) >= 0.0
    assert np.allclose(dist[inside], 7.0)
    assert np.allclose(timing[inside], -1.0)
    report = track_report(flown, ref, ENV)
    assert report.cross_track_p50_m == pytest.approx(7.0)
    assert report.cross_track_max_m >= 7.0
    assert report.timing_p95_s == pytest.approx(1.0, abs=0.05)


def test_envelope_figures_from_a_constant_turn() -> None:
    t = np.linspace(0.0, 10.0, 201)
    rate = 9.80665 * math.tan(math.radians(30.0)) / 50.0
    flown = _track(t, np.zeros(201), np.zeros(201), np.mod(rate * t, 2 * np.pi),
                   np.full(201, math.radians(30.0)), np.linspace(50.0, 45.0, 201),
                   np.full(201, 1.0 / math.cos(math.radians(30.0))))  # fmt: skip
    report = track_report(flown, None, ENV)
    assert report.max_turn_rate_rad_s == pytest.approx(rate, rel=1e-6)
    assert report.max_bank_rad == pytest.approx(math.radians(30.0))
    assert report.min_airspeed_margin_mps == pytest.approx(25.0)
    assert report.within_envelope
    assert math.isnan(report.cross_track_p95_m)


def test_exceeded_bank_is_reported_outside_the_envelope() -> None:
    t = np.linspace(0.0, 1.0, 11)
    flown = _track(t, np.zeros(11), np.zeros(11), np.zeros(11), np.full(11, math.radians(50.0)),
                   np.full(11, 50.0), np.ones(11))  # fmt: skip
    assert not track_report(flown, None, ENV).within_envelope


def test_too_short_track_is_rejected() -> None:
    one = np.zeros(1)
    with pytest.raises(ValueError, match="at least 2"):
        track_report(_track(one, one, one, one, one, one, one), None, ENV)


@pytest.mark.parametrize("seed", range(5))
def test_report_percentiles_are_those_of_each_error_alone(seed: int) -> None:
    """The report's cross-track and timing figures equal numpy's on each error series alone."""
    rng = np.random.default_rng(seed)
    ref = _straight_reference()
    n = int(rng.integers(2, 300))
    t = np.sort(rng.uniform(-1.0, 11.0, n))
    flown = _track(t, rng.normal(0.0, 5.0, n), 50.0 * t + rng.normal(0.0, 30.0, n),
                   np.zeros(n), np.zeros(n), np.full(n, 50.0), np.ones(n))  # fmt: skip
    dist, timing = cross_track(flown, ref)
    report = track_report(flown, ref, ENV)
    if not dist.size:
        assert math.isnan(report.cross_track_p50_m)
        return
    p50, p95 = np.percentile(dist, [50, 95])
    assert (report.cross_track_p50_m, report.cross_track_p95_m) == (p50, p95)
    assert report.cross_track_max_m == dist.max()
    assert report.timing_p95_s == np.percentile(np.abs(timing), 95)
    assert report.timing_max_s == np.abs(timing).max()
