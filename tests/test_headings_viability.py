"""Headings, moves and the viable set (docs/model/world.md, "Headings and moves", "Viability")."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.headings import DELTAS, apply_move, successors, turn
from planner.viability import Area

AREAS = st.builds(Area, st.integers(1, 12), st.integers(1, 9), st.integers(0, 3))


def test_moves_turn_then_step():
    x, y, o = apply_move(np.array(5), np.array(5), np.array(0), np.array(2))  # N, turn right
    assert (int(x), int(y), int(o)) == (6, 6, 1)
    assert int(turn(0, 0)) == 7 and int(turn(7, 2)) == 0
    sx, sy, so = successors(np.array([0]), np.array([0]), np.array([4]))  # heading S
    assert (
        sx.tolist() == [[1, 0, -1]] and sy.tolist() == [[-1, -1, -1]] and so.tolist() == [[3, 4, 5]]
    )
    # docs/model/world.md, "Headings and moves": 0 N, 1 NE, 2 E, 3 SE, 4 S, 5 SW, 6 W, 7 NW,
    # x east and y north.
    assert DELTAS.tolist() == [[0, 1], [1, 1], [1, 0], [1, -1], [0, -1], [-1, -1], [-1, 0], [-1, 1]]


@settings(max_examples=40, deadline=None)
@given(AREAS, st.integers(0, 2**31))
def test_viable_moves_never_leave_area_plus_margin(area, seed):
    """Random walks over allowed moves stay flyable and viable forever (non-square areas too)."""
    viable = np.argwhere(area.viable)
    if viable.size == 0:
        return
    rng = np.random.default_rng(seed)
    pick = viable[rng.integers(0, len(viable), 20)]
    m = area.margin
    x, y, o = pick[:, 0] - m, pick[:, 1] - m, pick[:, 2]
    for _ in range(3 * (area.lx + area.ly)):
        allowed = area.allowed_moves(x, y, o)
        assert allowed.any(axis=1).all()  # a viable state always has a way on
        keys = np.where(allowed, rng.random(allowed.shape), -1.0)
        x, y, o = apply_move(x, y, o, np.argmax(keys, axis=1))
        assert area.flyable(x, y).all()
        assert area.is_viable(x, y, o).all()


@settings(max_examples=40, deadline=None)
@given(AREAS)
def test_viable_set_is_the_largest_closed_set(area):
    """Each viable state has a viable successor; each state left out has none (fixed point)."""
    wx, wy = area.flyable_shape
    m = area.margin
    gx, gy, go = np.meshgrid(np.arange(wx) - m, np.arange(wy) - m, np.arange(8), indexing="ij")
    has_way = area.allowed_moves(gx, gy, go).any(axis=-1)
    np.testing.assert_array_equal(area.viable, area.viable & has_way)
    # A non-viable state's successors are all non-viable (else it would have been kept).
    assert not np.any(~area.viable & has_way)


def test_margin_one_makes_corners_enterable_margin_zero_does_not():
    """With no margin every way into a corner cell is a dead end; with a margin of 1 it is not."""
    for lx, ly in ((6, 4), (5, 7)):
        no_margin, margin = Area(lx, ly, 0), Area(lx, ly, 1)
        for cx, cy in ((0, 0), (lx - 1, 0), (0, ly - 1), (lx - 1, ly - 1)):
            entries = [
                o
                for o, (dx, dy) in enumerate(DELTAS.tolist())
                if no_margin.inside(cx - dx, cy - dy)
            ]
            assert entries
            assert not no_margin.is_viable(cx, cy, np.array(entries)).any()
            assert margin.is_viable(cx, cy, np.array(entries)).any()
