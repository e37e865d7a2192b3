"""Sec. 6 analysis: the bounds of Eqs. 11 and 18, d_N, d_C, turn-straight-turn and Prop. 3."""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.distances import (
    UNREACHABLE,
    StateGraph,
    constrained_distances,
    d_c,
    d_c_any_heading,
    d_n,
)
from planner.headings import MOVE_INDEX, apply_move
from planner.prop3 import prop3_enumeration
from planner.search_time import (
    LAMBDA,
    lower_bound_steps,
    scans_to_full_search,
    search_time_bounds,
    upper_bound_steps,
)
from planner.turn_straight_turn import turn_straight_turn, turn_straight_turn_paths
from planner.viability import Area

PAPER = Area(20, 20, margin=1)
OPEN = Area(9, 9, margin=6)
"""Room enough around the centre cell (4, 4) that no path of interest meets the border."""


def _moves(names: str) -> list[int]:
    return [MOVE_INDEX[c] for c in names]


def _replay(x: int, y: int, o: int, moves: np.ndarray) -> list[tuple[int, int, int]]:
    states = []
    for u in moves:
        x1, y1, o1 = apply_move(np.array(x), np.array(y), np.array(o), np.array(u))
        x, y, o = int(x1), int(y1), int(o1)
        states.append((x, y, o))
    return states


# ---- bounds -------------------------------------------------------------------------------


def test_eq18_golden_paper_setting() -> None:
    ub = upper_bound_steps(PAPER, 15, 0.5, 0.02)
    assert LAMBDA == 14
    assert ub == 160 * 14**28  # 400 * 14**(20+8) * 6 / 15, exact
    assert float(f"{float(ub):.4e}") == 1.9756e34, f"Eq. 18 gave {float(ub):.6e}"


def test_eq11_golden_paper_setting() -> None:
    assert lower_bound_steps(PAPER, 15, 0.5, 0.02) == 160
    assert search_time_bounds(PAPER, 15, 0.5, 0.02) == {
        "lower_bound_steps": 160,
        "upper_bound_steps": 160 * 14**28,
    }


def test_eq11_no_interest_count_and_map_agree() -> None:
    prior = np.ones((20, 20))
    prior[:10, :10] = 0.02  # I = 100 cells of no interest
    by_map = lower_bound_steps(PAPER, 15, 0.5, 0.02, prior)
    assert by_map == lower_bound_steps(PAPER, 15, 0.5, 0.02, 100) == 300 * 6 // 15


def test_eq11_rounds_up_to_whole_steps() -> None:
    # 400 * 6 / 7 = 342.86 scans per vehicle: 342 steps cannot suffice.
    assert lower_bound_steps(PAPER, 7, 0.5, 0.02) == 343


def test_eq11_partial_prior_counts_fewer_scans() -> None:
    # A cell starting at 0.5 needs 5 scans (0.5 * 0.5**5 <= 0.02), not T_c = 6.
    prior = np.full((2, 3), 0.5)
    assert lower_bound_steps(Area(2, 3), 1, 0.5, 0.02, prior) == 6 * 5


def test_scans_to_full_search_exact_at_integer_logs() -> None:
    assert scans_to_full_search(0.5, 0.02) == 6 == math.ceil(math.log(0.02, 0.5))
    assert scans_to_full_search(0.5, 0.25) == 2  # z = 0.25 <= C after two scans
    assert scans_to_full_search(0.1, 0.001) == 3
    assert scans_to_full_search(0.5, 0.02, z0=0.02) == 0


def test_eq18_big_area_does_not_overflow() -> None:
    ub = upper_bound_steps(Area(300, 300), 1000, 0.5, 0.02)
    expected_log10 = math.log10(90000 * 6 / 1000) + 308 * math.log10(14)
    assert abs(math.log10(ub) - expected_log10) < 1e-9


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"eta": 1.0}, "eta"),
        ({"eta": 0.0}, "eta"),
        ({"C": 1.0}, "C must"),
        ({"n_vehicles": 0}, "n_vehicles"),
        ({"prior": 401}, "no-interest"),
        ({"prior": np.ones((3, 3))}, "shape"),
        ({"prior": np.zeros((20, 20))}, r"\[C, 1\]"),
    ],
)
def test_bounds_refuse_bad_input(kwargs: dict[str, Any], match: str) -> None:
    args: dict[str, Any] = {"n_vehicles": 15, "eta": 0.5, "C": 0.02, "prior": None}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        search_time_bounds(PAPER, **args)


# ---- d_N and d_C --------------------------------------------------------------------------


def test_d_n_is_chebyshev_and_broadcasts() -> None:
    assert int(d_n(0, 0, 3, -5)) == 5
    np.testing.assert_array_equal(
        d_n(np.array([0, 1]), 0, 4, np.array([[1], [9]])), [[4, 3], [9, 9]]
    )


@pytest.mark.parametrize(
    ("o", "goal", "steps"),
    [
        (0, (4, 7), 3),  # straight ahead: fff
        (2, (7, 4), 3),  # east, straight ahead: fff (x is east)
        (0, (5, 5), 1),  # the right target cell
        (0, (4, 3), 7),  # directly behind: rrrrrrr (or lllllll)
        (0, (5, 4), 7),  # right beside: lrrrrrr, round the back
        (0, (4, 4), 8),  # own cell: leave and re-enter, one full circle
    ],
)
def test_d_c_hand_worked_open_space(o: int, goal: tuple[int, int], steps: int) -> None:
    assert d_c(OPEN, 4, 4, o, *goal) == steps


@pytest.mark.parametrize(
    ("names", "goal"),
    [("rrrrrrr", (4, 3)), ("lrrrrrr", (5, 4)), ("rrrrrrrr", (4, 4))],
)
def test_hand_worked_paths_enter_their_goal(names: str, goal: tuple[int, int]) -> None:
    assert _replay(4, 4, 0, np.array(_moves(names)))[-1][:2] == goal


def test_d_c_margin0_four_by_four_ring() -> None:
    # With no margin a 4 x 4 area only holds the octagon loop through its 8 edge-middle cells.
    area = Area(4, 4, margin=0)
    result = prop3_enumeration(area)
    ring = {(1, 0), (2, 0), (3, 1), (3, 2), (2, 3), (1, 3), (0, 2), (0, 1)}
    every = {(x, y) for x in range(4) for y in range(4)}
    assert set(result.never_enterable) == every - ring
    # Just entered (0, 2) flying north, the clockwise loop is the only way on.
    assert d_c(area, 0, 2, 0, 3, 2) == 3  # (1,3) (2,3) (3,2)
    assert d_c(area, 0, 2, 0, 0, 1) == 7  # round the loop to the cell just behind
    assert d_c(area, 0, 2, 0, 0, 2) == 8
    assert d_c(area, 0, 2, 0, 1, 1) == UNREACHABLE


def test_d_c_refuses_non_viable_start() -> None:
    with pytest.raises(ValueError, match="not viable"):
        d_c(Area(6, 4, margin=0), 0, 0, 5, 3, 3)  # heading south-west out of a corner


def _reference_bfs(area: Area, x: int, y: int, o: int, gx: int, gy: int) -> int:
    """Plain forward BFS over states: the twin of the vectorized backward search."""
    seen = {(x, y, o)}
    queue: deque[tuple[int, int, int, int]] = deque([(x, y, o, 0)])
    while queue:
        cx, cy, co, d = queue.popleft()
        for u in range(3):
            nx, ny, no = (
                int(v) for v in apply_move(np.array(cx), np.array(cy), np.array(co), np.array(u))
            )
            if not area.is_viable(np.array(nx), np.array(ny), np.array(no)):
                continue
            if (nx, ny) == (gx, gy):
                return d + 1
            if (nx, ny, no) not in seen:
                seen.add((nx, ny, no))
                queue.append((nx, ny, no, d + 1))
    return UNREACHABLE


@pytest.mark.parametrize("area", [Area(5, 3, margin=1), Area(6, 4, margin=0)])
def test_vectorized_bfs_matches_reference(area: Area) -> None:
    graph = StateGraph.build(area)
    goals = [(0, 0), (area.lx - 1, 1), (2, area.ly - 1)]
    dist = constrained_distances(
        graph, np.array([g[0] for g in goals]), np.array([g[1] for g in goals])
    )
    m = area.margin
    for k, (gx, gy) in enumerate(goals):
        for x, y, o in np.argwhere(np.ones(area.viable.shape, dtype=bool)):
            got = int(dist[k, x, y, o])
            if not area.viable[x, y, o]:
                assert got == UNREACHABLE
                continue
            assert got == _reference_bfs(area, int(x) - m, int(y) - m, int(o), gx, gy), (k, x, y, o)


def test_d_c_at_least_d_n_and_positive() -> None:
    area = Area(7, 5, margin=1)
    graph = StateGraph.build(area)
    gx, gy = (a.ravel() for a in np.meshgrid(np.arange(7), np.arange(5), indexing="ij"))
    dist = constrained_distances(graph, gx, gy)
    m = area.margin
    cx, cy = np.meshgrid(np.arange(9) - m, np.arange(7) - m, indexing="ij")
    dn = d_n(
        cx[None, :, :, None], cy[None, :, :, None], gx[:, None, None, None], gy[:, None, None, None]
    )
    reach = dist != UNREACHABLE
    assert reach.any()
    assert np.all(dist[reach] >= np.maximum(np.broadcast_to(dn, dist.shape)[reach], 1))


def test_open_space_d_c_excess_at_most_8_equal_only_at_own_cell() -> None:
    area = Area(1, 1, margin=13)  # a 27 x 27 flyable box; start at its centre (0, 0)
    r = 8
    gx, gy = (
        a.ravel() for a in np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1), indexing="ij")
    )
    dist = constrained_distances(StateGraph.build(area), gx, gy)[:, 13, 13, :]
    excess = dist - d_n(0, 0, gx, gy)[:, None]
    assert excess.max() == 8
    at_max = np.unique(np.nonzero(excess == 8)[0])
    assert [(int(gx[k]), int(gy[k])) for k in at_max] == [(0, 0)]


def test_d_c_any_heading_worst_and_best() -> None:
    graph = StateGraph.build(OPEN)
    dist = constrained_distances(graph, np.array([4]), np.array([7]))
    m = OPEN.margin
    worst = d_c_any_heading(dist, OPEN)[0, 4 + m, 4 + m]
    best = d_c_any_heading(dist, OPEN, worst=False)[0, 4 + m, 4 + m]
    assert best == 3  # heading north: fff
    assert worst == dist[0, 4 + m, 4 + m].max() == 7  # heading south: turn round, 3 away


# ---- turn-straight-turn -------------------------------------------------------------------


def test_turn_straight_turn_open_space_within_bound_everywhere() -> None:
    r = 10
    o, dx, dy = (
        a.ravel()
        for a in np.meshgrid(
            np.arange(8), np.arange(-r, r + 1), np.arange(-r, r + 1), indexing="ij"
        )
    )
    paths = turn_straight_turn_paths(np.zeros_like(o), np.zeros_like(o), o, dx, dy)
    assert np.all(paths.length != UNREACHABLE)
    excess = paths.length - d_n(0, 0, dx, dy)
    assert excess.max() <= 8, f"worst d_E - d_N = {excess.max()}"
    for i in range(0, o.size, 97):  # replay a spread of them move by move
        states = _replay(0, 0, int(o[i]), paths.moves[i, : paths.length[i]])
        assert states[-1][:2] == (dx[i], dy[i])
        assert all(s[:2] != (dx[i], dy[i]) for s in states[:-1])


@settings(max_examples=60, deadline=None)
@given(o=st.integers(0, 7), dx=st.integers(-60, 60), dy=st.integers(-60, 60))
def test_turn_straight_turn_far_goals(o: int, dx: int, dy: int) -> None:
    moves = turn_straight_turn(0, 0, o, dx, dy)
    assert moves is not None
    assert len(moves) <= max(abs(dx), abs(dy)) + 8
    assert _replay(0, 0, o, moves)[-1][:2] == (dx, dy)


def test_turn_straight_turn_in_area_stays_viable() -> None:
    area = Area(8, 5, margin=1)
    rng = np.random.default_rng(3)
    states = np.argwhere(area.viable)
    for x, y, o in states[rng.choice(len(states), 40, replace=False)]:
        gx, gy = int(rng.integers(0, 8)), int(rng.integers(0, 5))
        moves = turn_straight_turn(int(x) - 1, int(y) - 1, int(o), gx, gy, area)
        if moves is None:
            continue
        path = _replay(int(x) - 1, int(y) - 1, int(o), moves)
        assert path[-1][:2] == (gx, gy)
        assert all(area.is_viable(np.array(a), np.array(b), np.array(c)) for a, b, c in path)


# ---- Prop. 3 by enumeration ---------------------------------------------------------------

# Measured on 20 x 20 (benchmarks/prop3_enumeration.py prints the full table).
PROP3_20X20 = {0: (10, 12564), 1: (9, 20), 2: (8, 0), 3: (8, 0)}


@pytest.mark.parametrize("margin", [0, 1, 2, 3])
def test_prop3_enumeration_20x20(margin: int) -> None:
    result = prop3_enumeration(Area(20, 20, margin), with_paths=False)
    assert (result.worst_excess, result.n_breaking) == PROP3_20X20[margin]
    assert result.holds == (margin >= 2)
    assert result.n_pairs == result.n_start_states * 400
    corners = ((0, 0), (0, 19), (19, 0), (19, 19))
    assert result.never_enterable == (corners if margin == 0 else ())
    if margin == 0:  # every unreachable pair is a corner goal
        assert result.n_unreachable_pairs == 4 * result.n_start_states


@pytest.mark.parametrize("margin", [0, 1, 2, 3])
def test_prop3_non_square_with_paths(margin: int) -> None:
    result = prop3_enumeration(Area(11, 7, margin))
    expected_never = ((0, 0), (0, 6), (10, 0), (10, 6)) if margin == 0 else ()
    assert result.never_enterable == expected_never
    assert result.holds == (margin >= 2)
    # Every turn-straight-turn path found inside the viable set also meets the bound.
    assert result.tst_n_found > 0
    assert result.tst_n_breaking == 0
    assert result.tst_worst_excess is not None and result.tst_worst_excess <= 8
    assert (result.share_breaking == 0.0) == (margin >= 2)
    assert 0.0 <= result.share_breaking < 1.0


def test_prop3_refuses_bad_starts() -> None:
    with pytest.raises(ValueError, match="starts"):
        prop3_enumeration(Area(4, 4, 1), starts="margin")
