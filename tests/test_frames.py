"""Cell <-> ENU <-> geodetic conventions (bridge/frames.py): round trips on non-square grids."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bridge.frames import (
    GridFrame,
    heading_to_radians,
    radians_to_heading,
    track_heading,
)
from planner.headings import DELTAS
from planner.viability import Area


def _frame(lx: int = 7, ly: int = 4, s: float = 250.0) -> GridFrame:
    return GridFrame(Area(lx, ly, margin=2), s, origin_lat_deg=47.4, origin_lon_deg=8.5,
                     origin_alt_m=410.0, base_altitude_m=300.0, layer_spacing_m=25.0)


def test_cell_centre_convention_non_square() -> None:
    f = _frame()
    e, n = f.cell_centre(np.array([0, 6, -2]), np.array([0, 3, 5]))
    np.testing.assert_allclose(e, [125.0, 1625.0, -375.0])
    np.testing.assert_allclose(n, [125.0, 875.0, 1375.0])
    assert f.flyable_bounds() == (-500.0, 2250.0, -500.0, 1500.0)


@settings(max_examples=60, deadline=None)
@given(
    x=st.integers(-2, 8), y=st.integers(-2, 5),
    fx=st.floats(0.001, 0.999), fy=st.floats(0.001, 0.999),
    s=st.floats(20.0, 2000.0),
)
def test_cell_of_inverts_cell_centre_anywhere_in_the_cell(
    x: int, y: int, fx: float, fy: float, s: float
) -> None:
    f = GridFrame(Area(7, 4, margin=2), s)
    cx, cy = f.cell_centre(x, y)
    px, py = f.cell_of(cx + (fx - 0.5) * s, cy + (fy - 0.5) * s)
    assert (int(px), int(py)) == (x, y)


@settings(max_examples=40, deadline=None)
@given(
    e=st.floats(-3000.0, 3000.0), n=st.floats(-3000.0, 3000.0), u=st.floats(0.0, 3000.0),
    lat=st.floats(-80.0, 80.0), lon=st.floats(-179.0, 179.0),
)
def test_enu_geodetic_round_trip(e: float, n: float, u: float, lat: float, lon: float) -> None:
    f = GridFrame(Area(5, 3), 100.0, origin_lat_deg=lat, origin_lon_deg=lon, origin_alt_m=50.0)
    la, lo, al = f.to_geodetic(e, n, u)
    e2, n2, u2 = f.to_enu(la, lo, al)
    np.testing.assert_allclose([e2, n2, u2], [e, n, u], atol=1e-5)


def test_cell_geodetic_round_trip_and_directions() -> None:
    f = _frame()
    x, y = np.meshgrid(np.arange(-2, 9), np.arange(-2, 6), indexing="ij")
    lat, lon, alt = f.cell_to_geodetic(x, y, layer=3)
    np.testing.assert_allclose(alt, 410.0 + 300.0 + 3 * 25.0, atol=1.0)  # Earth curvature over 3 km
    gx, gy = f.geodetic_to_cell(lat, lon, alt)
    np.testing.assert_array_equal(gx, x)
    np.testing.assert_array_equal(gy, y)
    # north is +lat, east is +lon (northern, eastern hemisphere)
    assert np.all(np.diff(lat, axis=1) > 0) and np.all(np.diff(lon, axis=0) > 0)
    # the south-west corner is the origin
    la, lo, _ = f.to_geodetic(0.0, 0.0, 0.0)
    assert math.isclose(float(la), 47.4) and math.isclose(float(lo), 8.5)


def test_layers_and_flyable() -> None:
    f = _frame()
    np.testing.assert_allclose(f.layer_altitude(np.arange(3)), [300.0, 325.0, 350.0])
    inside = f.in_flyable(np.array([-499.0, -501.0, 2249.0, np.nan]),
                          np.array([0.0, 0.0, 1499.0, 0.0]))
    np.testing.assert_array_equal(inside, [True, False, True, False])


def test_headings_agree_with_planner_deltas() -> None:
    o = np.arange(8)
    np.testing.assert_allclose(heading_to_radians(np.array([0, 2, 4, 6])), [0, np.pi / 2, np.pi,
                                                                            3 * np.pi / 2])
    psi = track_heading(DELTAS[:, 0], DELTAS[:, 1])
    np.testing.assert_array_equal(radians_to_heading(psi), o)
    np.testing.assert_allclose(psi, heading_to_radians(o), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(o=st.integers(-20, 20), err=st.floats(-0.39, 0.39), turns=st.integers(-3, 3))
def test_snap_to_nearest_heading(o: int, err: float, turns: int) -> None:
    psi = float(heading_to_radians(o)) + err + turns * 2 * math.pi
    assert int(radians_to_heading(psi)) == o % 8


@pytest.mark.parametrize("bad", [
    {"cell_size_m": 0.0}, {"cell_size_m": float("nan")}, {"origin_lat_deg": 91.0},
    {"layer_spacing_m": -1.0},
])
def test_bad_frame_refused_naming_field(bad: dict[str, float]) -> None:
    kw: dict[str, float] = {"cell_size_m": 100.0} | bad
    cell = kw.pop("cell_size_m")
    with pytest.raises(ValueError, match=next(iter(bad))):
        GridFrame(Area(3, 3), cell, **kw)
