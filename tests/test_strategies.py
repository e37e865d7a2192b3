"""Strategies (Sec. 5.3 and baselines): allowed moves only, tie-breaking, lawn-mower, lookahead."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.decision import build_context
from planner.estimators import AloneEstimator, UniformCompetitorEstimator
from planner.headings import apply_move
from planner.lawnmower import SweepTour
from planner.layouts import south_edge_layout
from planner.lookahead import LookaheadStrategy
from planner.simulation import run_search
from planner.strategies import (
    CooperativeStrategy,
    GreedyStrategy,
    LawnMowerStrategy,
    RandomStrategy,
    choose_best,
)
from planner.team import make_team
from planner.team_step import SearchParams
from planner.uncertainty import initial_map
from planner.viability import Area


def random_team(area, n, rng):
    viable = np.argwhere(area.viable)
    m = area.margin
    pick = viable[rng.integers(0, len(viable), n)]
    x, y, o = pick[:, 0] - m, pick[:, 1] - m, pick[:, 2]
    allowed = area.allowed_moves(x, y, o)
    first = np.argmax(np.where(allowed, rng.random(allowed.shape), -1.0), axis=1)
    team = make_team(area, x, y, o, first_moves=first)
    team.alive = rng.random(n) >= 0.25
    return team


def all_strategies(area):
    est = UniformCompetitorEstimator()
    return [
        GreedyStrategy(0.5),
        GreedyStrategy(0.5, "first"),
        CooperativeStrategy(0.5, est),
        RandomStrategy(),
        LawnMowerStrategy(area),
        LookaheadStrategy(0.5, 3),
        LookaheadStrategy(0.5, 2, est, "first"),
    ]


@settings(max_examples=25, deadline=None)
@given(
    st.integers(4, 9),
    st.integers(4, 8),
    st.integers(1, 2),
    st.integers(1, 20),
    st.integers(0, 2**31),
)
def test_strategies_choose_only_allowed_moves_and_f_for_the_lost(lx, ly, margin, n, seed):
    area = Area(lx, ly, margin)
    rng = np.random.default_rng(seed)
    team = random_team(area, n, rng)
    ctx = build_context(team, rng.uniform(0.02, 1, (lx, ly)), area)
    for strategy in all_strategies(area):
        moves = strategy.decide(ctx, team, rng)
        assert moves.shape == (n,) and moves.dtype == np.int64
        live = team.alive
        assert ctx.allowed[np.arange(n), moves][live].all(), type(strategy).__name__
        assert (moves[~live] == 1).all()


def test_tie_breaking_first_and_random():
    reward = np.array([[1.0, 1.0, 0.5], [0.2, 0.7, 0.7], [0.3, 0.3, 0.3]])
    allowed = np.array([[True, True, True], [True, True, True], [False, True, True]])
    rng = np.random.default_rng(0)
    assert choose_best(reward, allowed, "first", rng).tolist() == [0, 1, 1]
    picks = np.array([choose_best(reward, allowed, "random", rng) for _ in range(400)])
    assert set(picks[:, 0]) == {0, 1} and set(picks[:, 1]) == {1, 2} and set(picks[:, 2]) == {1, 2}
    a = [choose_best(reward, allowed, "random", np.random.default_rng(5)) for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1])
    with pytest.raises(ValueError, match="tie_break"):
        GreedyStrategy(0.5, "last")  # type: ignore[arg-type]


def test_greedy_goes_for_the_most_uncertain_cell():
    area = Area(5, 5)
    team = make_team(area, [2], [0], [0])
    z = np.ones((5, 5))
    z[1, 2], z[2, 2] = 0.1, 0.5  # l and f candidates of the t+1 state (2, 1, N)
    ctx = build_context(team, z, area)
    assert GreedyStrategy(0.5).decide(ctx, team, np.random.default_rng(0)).tolist() == [2]


def run_moves(strategy, seed, steps=40, q=1):
    area = Area(20, 20, 1)
    x, y, o = south_edge_layout(area, 15)
    team = make_team(area, x, y, o, plan_ahead=q)
    recs = run_search(
        team,
        initial_map(area, 0.02),
        strategy,
        SearchParams(area, 0.5, 0.02),
        np.random.default_rng(seed),
        steps,
    )
    return np.array([r.info.moves for r in recs if r.info is not None])


@pytest.mark.parametrize("tie_break", ["random", "first"])
def test_lookahead_depth_one_is_the_base_strategy(tie_break):
    est = UniformCompetitorEstimator()
    np.testing.assert_array_equal(
        run_moves(LookaheadStrategy(0.5, 1, tie_break=tie_break), 3),
        run_moves(GreedyStrategy(0.5, tie_break), 3),
    )
    np.testing.assert_array_equal(
        run_moves(LookaheadStrategy(0.5, 1, est, tie_break), 4),
        run_moves(CooperativeStrategy(0.5, est, tie_break), 4),
    )


def test_cooperative_alone_unvisited_ranks_like_greedy():
    """With nu2 = 1 the cooperative reward is eta**nu1 times greedy; with nobody ahead, equal."""
    area = Area(9, 9)
    team = make_team(area, [1, 7], [0, 0], [0, 0])
    rng = np.random.default_rng(0)
    ctx = build_context(team, rng.uniform(0.1, 1, (9, 9)), area)
    assert (ctx.nu1 == 0).all()
    a = CooperativeStrategy(0.5, AloneEstimator()).decide(ctx, team, np.random.default_rng(1))
    b = GreedyStrategy(0.5).decide(ctx, team, np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("shape", [(20, 20, 1), (7, 5, 1), (5, 8, 2), (12, 6, 1), (9, 4, 3)])
def test_sweep_tour_is_flyable_and_covers_every_cell(shape):
    area = Area(*shape)
    tour = SweepTour(area)
    nxt = np.roll(np.arange(tour.x.size), -1)
    allowed = area.allowed_moves(tour.x, tour.y, tour.o)
    assert allowed[np.arange(tour.x.size), tour.moves].all()
    x1, y1, o1 = apply_move(tour.x, tour.y, tour.o, tour.moves)
    np.testing.assert_array_equal(
        np.stack([x1, y1, o1]), np.stack([tour.x, tour.y, tour.o])[:, nxt]
    )
    inside = area.inside(tour.x, tour.y)
    covered = np.zeros((area.lx, area.ly), dtype=bool)
    covered[tour.x[inside], tour.y[inside]] = True
    assert covered.all()
    # Passes are north-south: most tour steps inside the area fly straight N or S.
    assert np.isin(tour.o[inside], [0, 4]).mean() > 0.7


@pytest.mark.parametrize("n", [1, 3, 15])
def test_lawn_mower_team_covers_the_whole_area(n):
    area = Area(20, 20, 1)
    strategy = LawnMowerStrategy(area)
    x, y, o = south_edge_layout(area, n)
    team = make_team(area, x, y, o)
    seen = np.zeros((20, 20), dtype=bool)
    tour_len = strategy.tour.x.size
    for rec in run_search(
        team,
        initial_map(area, 0.02),
        strategy,
        SearchParams(area, 0.5, 0.02),
        np.random.default_rng(0),
        tour_len + 60,
    ):
        seen |= rec.counts > 0
    assert seen.all()


def test_lawn_mower_needs_a_margin():
    with pytest.raises(ValueError, match="margin"):
        LawnMowerStrategy(Area(6, 6, 0))
