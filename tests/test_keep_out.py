"""Keep-outs in the planner: blocked cells are never entered by any strategy, nor by d_C paths."""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from planner.distances import StateGraph, constrained_distances, reachable_cells
from planner.estimators import UniformCompetitorEstimator
from planner.lawnmower import SweepTour
from planner.prop3 import prop3_enumeration
from planner.simulation import run_search
from planner.strategies import (
    CooperativeStrategy,
    GreedyStrategy,
    LawnMowerStrategy,
    PocWeightedStrategy,
    RandomStrategy,
)
from planner.team import make_team
from planner.team_step import SearchParams
from planner.uncertainty import initial_map
from planner.viability import Area


def blocked_area(lx: int, ly: int, margin: int, seeds: list[tuple[int, int, int, int]]) -> Area:
    """Build an area with keep-out rectangles ``(x, y, w, h)`` (clipped to area-plus-margin)."""
    cells = {
        (x + i, y + j)
        for x, y, w, h in seeds for i in range(w) for j in range(h)
        if -margin <= x + i < lx + margin and -margin <= y + j < ly + margin
    }
    return Area(lx, ly, margin, tuple(cells))


def strategies(area: Area) -> list[object]:
    w = np.random.default_rng(0).random((area.lx, area.ly))
    out: list[object] = [
        GreedyStrategy(0.5), CooperativeStrategy(0.5, UniformCompetitorEstimator()),
        RandomStrategy(), PocWeightedStrategy(GreedyStrategy(0.5), area, w),
    ]
    try:
        SweepTour(area).moves  # noqa: B018 - builds the tour, may be impossible
        out.append(LawnMowerStrategy(area))
    except ValueError:
        pass
    return out


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    lx=st.integers(3, 9), ly=st.integers(3, 9), margin=st.integers(1, 2),
    rects=st.lists(st.tuples(st.integers(-2, 9), st.integers(-2, 9), st.integers(1, 3),
                             st.integers(1, 3)), max_size=3),
    seed=st.integers(0, 2**16),
)
def test_no_strategy_ever_enters_a_blocked_cell(lx, ly, margin, rects, seed) -> None:
    area = blocked_area(lx, ly, margin, rects)
    viable = np.argwhere(area.viable)
    assume(len(viable) > 0)
    rng = np.random.default_rng(seed)
    m = area.margin
    pick = viable[rng.integers(0, len(viable), 3)]
    x, y, o = pick[:, 0] - m, pick[:, 1] - m, pick[:, 2]
    first = np.argmax(area.allowed_moves(x, y, o), axis=1)
    params = SearchParams(area, 0.5, 0.02)
    for strategy in strategies(area):
        team = make_team(area, x, y, o, first_moves=first)
        for rec in run_search(team, initial_map(area, 0.02), strategy, params, rng, 25):
            s = rec.state
            assert not area.blocked_mask[s.x + m, s.y + m].any(), type(strategy).__name__
            assert area.is_viable(s.x, s.y, s.o).all()


def test_blocked_cells_leave_the_viable_set_and_d_c_goes_around() -> None:
    area = blocked_area(8, 8, 1, [(3, 0, 2, 5)])
    assert not area.viable[3 + 1 : 5 + 1, 1 : 5 + 1].any()
    graph = StateGraph.build(area)
    free = constrained_distances(graph, np.array([6]), np.array([2]))[0]
    wall_free = constrained_distances(StateGraph.build(Area(8, 8, 1)), np.array([6]),
                                      np.array([2]))[0]
    start = (1 + 1, 2 + 1, 2)  # (1, 2) heading east, straight at the wall
    assert free[start] > wall_free[start] > 0
    prop3 = prop3_enumeration(area, with_paths=False)
    assert all(c not in area.blocked for c in prop3.never_enterable)


def test_cells_cut_off_by_a_keep_out_are_reported_unreachable() -> None:
    area = blocked_area(9, 6, 1, [(4, -1, 1, 8)])  # a wall across the area and its margin
    reach = reachable_cells(area, np.array([1]), np.array([1]), np.array([0]))
    assert reach[:4].all() and not reach[5:].any()


def test_no_blocked_cells_leaves_every_result_unchanged() -> None:
    plain, empty = Area(7, 5, 1), Area(7, 5, 1, ())
    assert np.array_equal(plain.viable, empty.viable)
    assert np.array_equal(SweepTour(plain).x, SweepTour(empty).x)


def test_a_blocked_cell_outside_the_flyable_region_is_refused() -> None:
    with pytest.raises(ValueError, match="outside area-plus-margin"):
        Area(4, 4, 1, ((9, 9),))
