"""Evidential maps (Appendix): Dempster's rule, and the simplified BPA equal to the eta rule."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from planner.evidential import SensorBPA, dempster, initial_evidence, readings_bpa, update
from planner.uncertainty import initial_map, scan
from planner.viability import Area


@settings(max_examples=80, deadline=None)
@given(
    st.integers(1, 8),
    st.integers(1, 6),
    st.floats(0.01, 0.99),
    st.integers(0, 2**31),
    st.booleans(),
)
def test_simplified_bpa_equals_eta_rule_exactly(lx, ly, eta, seed, with_prior):
    area = Area(lx, ly)
    rng = np.random.default_rng(seed)
    prior = rng.uniform(0.02, 1.0, (lx, ly)) if with_prior else None
    z = initial_map(area, 0.02, prior)
    ev = initial_evidence(area, z)
    bpa = SensorBPA.simplified(eta)
    for _ in range(6):
        counts = rng.integers(0, 4, (lx, ly))
        z = scan(z, counts, eta)
        ev = update(ev, np.zeros_like(counts), counts, bpa)
        np.testing.assert_array_equal(ev.U, z)  # bit for bit, not approximately
        np.testing.assert_array_equal(ev.F, 0.0)
        np.testing.assert_allclose(ev.E + ev.F + ev.U, 1.0, atol=1e-12)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6))
def test_dempster_masses_stay_a_bpa(raw):
    a = np.array(raw[:3]) + 1e-9
    b = np.array(raw[3:]) + 1e-9
    a, b = a / a.sum(), b / b.sum()
    # Total conflict (all on E against all on F) leaves Dempster's rule undefined (A7 divides
    # by 1 - conflict); near it the sum loses digits to cancellation, so stay clear of it.
    assume(1.0 - a[0] * b[1] - a[1] * b[0] > 1e-3)
    e, f, u = dempster(tuple(a), tuple(b))
    assert e + f + u == pytest.approx(1.0, abs=1e-9)
    assert min(e, f, u) >= 0.0
    # Combining with the vacuous BPA (all on U) changes nothing.
    np.testing.assert_allclose(dempster(tuple(a), (0.0, 0.0, 1.0)), a, atol=1e-12)


def test_detections_raise_target_belief_and_misses_lower_it():
    area = Area(2, 1)
    ev = initial_evidence(area)
    bpa = SensorBPA.of(m_f=0.6, m_e=0.3)
    ev = update(ev, np.array([[2], [0]]), np.array([[0], [2]]), bpa)
    assert ev.F[0, 0] == pytest.approx(1 - 0.4**2)  # A19 twice from total ignorance
    assert ev.E[1, 0] == pytest.approx(1 - 0.7**2)
    assert ev.F[1, 0] == 0 and ev.U[1, 0] == pytest.approx(0.7**2)
    # A miss after detections moves belief away from F, with the conflict normalised (A18-A20).
    e0, f0, u0 = ev.E[0, 0], ev.F[0, 0], ev.U[0, 0]
    ev2 = update(ev, np.zeros((2, 1), np.int64), np.array([[1], [0]]), bpa)
    norm = 1 - f0 * 0.3
    assert ev2.F[0, 0] == pytest.approx(f0 * 0.7 / norm)
    assert ev2.E[0, 0] == pytest.approx((e0 + u0 * 0.3) / norm)
    e, f, u = readings_bpa(np.array([1]), np.array([1]), bpa)
    assert e + f + u == pytest.approx(1.0)


def test_bpa_checked():
    with pytest.raises(ValueError, match="m_f"):
        SensorBPA.of(1.0, 0.5)
    with pytest.raises(ValueError, match="eta"):
        SensorBPA.simplified(1.0)
