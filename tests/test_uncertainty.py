"""The uncertainty map (Eqs. 2-3): visits, scans, certainty, the a priori map."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.uncertainty import (
    certainty,
    fully_searched,
    initial_map,
    scan,
    scan_cells,
    total_uncertainty,
    visit_counts,
)
from planner.viability import Area

AREAS = st.builds(Area, st.integers(1, 9), st.integers(1, 7), st.integers(0, 2))


@settings(max_examples=60, deadline=None)
@given(AREAS, st.floats(0.05, 1.0), st.integers(0, 2**31), st.integers(1, 6))
def test_map_values_never_rise_and_stay_in_unit_interval(area, eta, seed, n_steps):
    rng = np.random.default_rng(seed)
    z = rng.uniform(0.02, 1.0, size=(area.lx, area.ly))
    m = area.margin
    for _ in range(n_steps):
        n = int(rng.integers(0, 12))
        x = rng.integers(-m, area.lx + m, n)
        y = rng.integers(-m, area.ly + m, n)
        alive = rng.random(n) < 0.8
        z_new = scan(z, visit_counts(area, x, y, alive), eta)
        assert np.all(z_new <= z)
        assert np.all((z_new >= 0.0) & (z_new <= 1.0))
        z = z_new


@settings(max_examples=40, deadline=None)
@given(AREAS, st.integers(0, 2**31))
def test_visit_counts_match_a_per_vehicle_count(area, seed):
    rng = np.random.default_rng(seed)
    n = 15
    m = area.margin
    x = rng.integers(-m, area.lx + m, n)
    y = rng.integers(-m, area.ly + m, n)
    alive = rng.random(n) < 0.7
    expected = np.zeros((area.lx, area.ly), dtype=np.int64)
    for xi, yi, ai in zip(x, y, alive, strict=True):
        if ai and 0 <= xi < area.lx and 0 <= yi < area.ly:
            expected[xi, yi] += 1
    np.testing.assert_array_equal(visit_counts(area, x, y, alive), expected)


def test_scan_applies_eta_per_visit_and_scan_cells_agrees():
    area = Area(4, 3)
    z = np.ones((4, 3))
    counts = visit_counts(area, np.array([1, 1, 3, -1]), np.array([2, 2, 0, 0]))
    out = scan(z, counts, 0.5)
    assert out[1, 2] == 0.25 and out[3, 0] == 0.5 and out.sum() == 12 - 0.75 - 0.5
    flat = np.array([1 * 3 + 2, 1 * 3 + 2, 3 * 3 + 0])
    np.testing.assert_array_equal(scan_cells(z, flat, 0.5), out)


def test_certainty_and_fully_searched():
    z = np.array([[1.0, 0.02], [0.5, 0.01]])
    assert total_uncertainty(z) == pytest.approx(1.53)
    assert certainty(z, 4.0) == pytest.approx(1 - 1.53 / 4)
    np.testing.assert_array_equal(fully_searched(z, 0.02), [[False, True], [False, True]])
    with pytest.raises(ValueError, match="initial total"):
        certainty(z, 0.0)


def test_initial_map_prior_checked():
    area = Area(3, 2)
    assert initial_map(area, 0.02).shape == (3, 2)
    prior = np.full((3, 2), 0.02)
    prior[0, 0] = 1.0
    np.testing.assert_array_equal(initial_map(area, 0.02, prior), prior)
    with pytest.raises(ValueError, match="shape"):
        initial_map(area, 0.02, np.ones((2, 3)))
    with pytest.raises(ValueError, match=r"\[C, 1\]"):
        initial_map(area, 0.1, prior)
    with pytest.raises(ValueError, match="C must"):
        initial_map(area, 1.0)
    with pytest.raises(ValueError, match="eta must"):
        scan(prior, np.zeros((3, 2), dtype=np.int64), 0.0)
