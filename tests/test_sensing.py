"""Scans from flown positions (bridge/sensing.py)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from bridge.frames import GridFrame
from bridge.loop.sensing import scan_counts
from planner.viability import Area

AREA = Area(6, 4, margin=1)
FRAME = GridFrame(AREA, 100.0)


def test_one_look_at_the_cell_under_each_aircraft() -> None:
    east = np.array([50.0, 50.0, 590.0, -50.0, 250.0])   # two in (0,0); one in (5,3); margin
    north = np.array([50.0, 99.0, 399.0, 50.0, 150.0])
    alive = np.array([True, True, True, True, False])     # the last is lost
    c = scan_counts(FRAME, east, north, alive)
    expect = np.zeros((6, 4), dtype=np.int64)
    expect[0, 0] = 2
    expect[5, 3] = 1
    np.testing.assert_array_equal(c, expect)


def test_nan_and_far_positions_scan_nothing() -> None:
    c = scan_counts(FRAME, np.array([np.nan, 1e9, 50.0]), np.array([50.0, 50.0, np.inf]),
                    np.ones(3, bool))
    assert c.sum() == 0


def test_footprint_covers_cells_whose_centre_is_within_radius() -> None:
    c = scan_counts(FRAME, np.array([250.0]), np.array([250.0]), np.ones(1, bool),
                    footprint_radius_m=100.0)
    expect = np.zeros((6, 4), dtype=np.int64)
    expect[2, 2] = expect[1, 2] = expect[3, 2] = expect[2, 1] = expect[2, 3] = 1
    np.testing.assert_array_equal(c, expect)
    # a small footprint is the cell under the aircraft
    c0 = scan_counts(FRAME, np.array([210.0]), np.array([210.0]), np.ones(1, bool),
                     footprint_radius_m=1.0)
    assert c0[2, 2] == 1 and c0.sum() == 1


def test_swept_samples_count_once_per_vehicle() -> None:
    east = np.array([[50.0, 60.0, 150.0], [50.0, 50.0, 50.0]])
    north = np.full((2, 3), 50.0)
    c = scan_counts(FRAME, east, north, np.ones(2, bool))
    assert c[0, 0] == 2 and c[1, 0] == 1 and c.sum() == 3


@settings(max_examples=50, deadline=None)
@given(
    pos=st.lists(st.tuples(st.floats(-150.0, 750.0), st.floats(-150.0, 550.0)),
                 min_size=1, max_size=8),
    r=st.one_of(st.none(), st.floats(0.0, 260.0)),
)
def test_counts_bounded_and_margin_never_scanned(
    pos: list[tuple[float, float]], r: float | None
) -> None:
    e = np.array([p[0] for p in pos])
    n = np.array([p[1] for p in pos])
    c = scan_counts(FRAME, e, n, np.ones(len(pos), bool), footprint_radius_m=r)
    assert c.shape == (6, 4) and c.min() >= 0 and c.max() <= len(pos)
    x, y = FRAME.cell_of(e, n)
    if r is None:
        assert c.sum() == int(AREA.inside(x, y).sum())
    else:
        assert c.sum() >= int(AREA.inside(x, y).sum())


@settings(max_examples=40, deadline=None)
@given(cells=st.lists(st.tuples(st.integers(-1, 6), st.integers(-1, 4), st.booleans()),
                      min_size=1, max_size=10))
def test_default_sensor_is_the_planners_visit_count(cells: list[tuple[int, int, bool]]) -> None:
    from planner.uncertainty import visit_counts

    x = np.array([c[0] for c in cells])
    y = np.array([c[1] for c in cells])
    alive = np.array([c[2] for c in cells])
    e, n = FRAME.cell_centre(x, y)
    np.testing.assert_array_equal(scan_counts(FRAME, e, n, alive), visit_counts(AREA, x, y, alive))
