"""Team step and search driver: q = 1 timing, determinism, completeness, losses, learning, reset."""

import numpy as np
import pytest

from planner.decision import build_context
from planner.estimators import Observation, UniformCompetitorEstimator
from planner.layouts import south_edge_layout
from planner.lookahead import LookaheadStrategy
from planner.simulation import run_search
from planner.strategies import (
    CooperativeStrategy,
    GreedyStrategy,
    LawnMowerStrategy,
    RandomStrategy,
)
from planner.team import make_team
from planner.team_step import (
    Loss,
    SearchParams,
    advance,
    decide,
    replace_states,
    scan_team,
    team_step,
)
from planner.uncertainty import initial_map, scan, visit_counts
from planner.viability import Area


def paper_run(strategy, seed, steps=60, losses=(), estimator=None, q=1):
    area = Area(20, 20, 1)
    x, y, o = south_edge_layout(area, 15)
    team = make_team(area, x, y, o, plan_ahead=q)
    return list(
        run_search(
            team,
            initial_map(area, 0.02),
            strategy,
            SearchParams(area, 0.5, 0.02),
            np.random.default_rng(seed),
            steps,
            losses=losses,
            estimator=estimator,
        )
    )


def test_q1_timing_on_a_hand_worked_example():
    """One vehicle at (2, 0) heading N, first move f, ties by fixed order (l first).

    t=0: start cell (2,0) scanned. Step 0 decides from the t+1 state (2,1,N): candidates
    (1,2) (2,2) (3,2) all at z=1, so l; then the vehicle flies f to (2,1) and scans it.
    Step 1 decides from (1,2,NW) (the l move already decided): candidates (0,2) (0,3) (1,3);
    l again; the vehicle flies to (1,2) and scans it.
    """
    area = Area(5, 5, 1)
    params = SearchParams(area, 0.5, 0.02)
    recs = list(
        run_search(
            make_team(area, [2], [0], [0]),
            initial_map(area, 0.02),
            GreedyStrategy(0.5, "first"),
            params,
            np.random.default_rng(0),
            2,
        )
    )
    z0, z1, z2 = (r.z for r in recs)
    assert z0[2, 0] == 0.5 and z0.sum() == 24.5
    s1, s2 = recs[1], recs[2]
    assert (s1.state.x[0], s1.state.y[0], s1.state.o[0]) == (2, 1, 0)
    assert s1.info.ctx.cand_x[0].tolist() == [1, 2, 3] and s1.info.ctx.cand_y[0].tolist() == [2] * 3
    assert s1.info.moves.tolist() == [0] and s1.state.planned.tolist() == [[0]]
    assert z1[2, 1] == 0.5 and z1.sum() == 24.0
    assert (s2.state.x[0], s2.state.y[0], s2.state.o[0]) == (1, 2, 7)
    assert s2.info.ctx.cand_x[0].tolist() == [0, 0, 1] and s2.info.ctx.cand_y[0].tolist() == [
        2,
        3,
        3,
    ]
    # The decision at step 1 saw z(1): (2, 1) scanned, its own t+1 cell (1, 2) not yet.
    assert s2.info.ctx.z_map[2, 1] == 0.5 and s2.info.ctx.z_map[1, 2] == 1.0
    assert z2[1, 2] == 0.5 and z2.sum() == 23.5


@pytest.mark.parametrize(
    "make",
    [
        lambda: GreedyStrategy(0.5),
        lambda: CooperativeStrategy(0.5, UniformCompetitorEstimator()),
        RandomStrategy,
        lambda: LawnMowerStrategy(Area(20, 20, 1)),
        lambda: LookaheadStrategy(0.5, 2),
    ],
)
def test_same_seed_identical_outputs(make):
    a, b = paper_run(make(), 7), paper_run(make(), 7)
    for ra, rb in zip(a, b, strict=True):
        np.testing.assert_array_equal(ra.z, rb.z)
        np.testing.assert_array_equal(ra.state.x, rb.state.x)
        np.testing.assert_array_equal(ra.state.y, rb.state.y)
        np.testing.assert_array_equal(ra.state.o, rb.state.o)
    if not isinstance(make(), LawnMowerStrategy):
        c = paper_run(make(), 8)
        assert any(not np.array_equal(ra.z, rc.z) for ra, rc in zip(a, c, strict=True))


@pytest.mark.parametrize("tie_break", ["random", "first"])
@pytest.mark.parametrize("cooperative", [False, True])
def test_completeness_small_area(tie_break, cooperative):
    """Prop. 1: with a margin of one cell and enough steps, every cell is fully searched."""
    area = Area(7, 5, 1)
    params = SearchParams(area, 0.5, 0.02)
    x, y, o = south_edge_layout(area, 3)
    strategy = (
        CooperativeStrategy(0.5, UniformCompetitorEstimator(), tie_break)
        if cooperative
        else GreedyStrategy(0.5, tie_break)
    )
    for rec in run_search(
        make_team(area, x, y, o),
        initial_map(area, 0.02),
        strategy,
        params,
        np.random.default_rng(1),
        1500,
    ):
        if rec.fully_searched == area.n_cells:
            break
    assert rec.fully_searched == area.n_cells, f"only {rec.fully_searched} of 35 cells"
    assert (rec.z <= 0.02).all()


def test_losses_leave_the_team_and_the_rest_carry_on():
    recs = paper_run(
        GreedyStrategy(0.5), 2, steps=80, losses=[Loss(3, 10), Loss(11, 10), Loss(0, 40)]
    )
    lost_at = {3: 10, 11: 10, 0: 40}
    for r in recs:
        alive = r.state.alive
        assert r.n_alive == 15 - sum(1 for s in lost_at.values() if r.step >= s)
        for vid, s in lost_at.items():
            assert alive[vid] == (r.step < s)
        if r.step >= 11:
            # Lost vehicles are frozen, with their ids kept, and never scan.
            prev = recs[r.step - 1].state
            assert r.state.x[3] == prev.x[3] and r.state.y[3] == prev.y[3]
            live_counts = visit_counts(Area(20, 20, 1), r.state.x, r.state.y, alive)
            np.testing.assert_array_equal(r.counts, live_counts)
        np.testing.assert_array_equal(r.state.ids, np.arange(15))
    assert recs[-1].certainty > recs[40].certainty > recs[10].certainty
    assert recs[40].lost == (0,)
    with pytest.raises(ValueError, match="unknown vehicle"):
        paper_run(GreedyStrategy(0.5), 2, steps=3, losses=[Loss(99, 1)])


class RecordingEstimator(UniformCompetitorEstimator):
    """The uniform estimator that keeps what it was asked to learn from."""

    def __init__(self) -> None:
        self.observations: list[Observation] = []

    def learn(self, obs, rng):
        """Keep the observation."""
        self.observations.append(obs)


@pytest.mark.parametrize("q", [1, 2])
def test_observations_arrive_when_the_decided_cells_are_entered(q):
    est = RecordingEstimator()
    recs = paper_run(
        CooperativeStrategy(0.5, est), 5, steps=20, estimator=est, q=q, losses=[Loss(4, 6)]
    )
    assert len(est.observations) == 20 - q
    area = Area(20, 20, 1)
    for t, obs in enumerate(est.observations):
        decided, entered = recs[t + 1], recs[t + 1 + q]  # record t+1 holds the step-t decision
        assert obs.ctx is decided.info.ctx
        np.testing.assert_array_equal(obs.moves, decided.info.moves)
        st = entered.state
        np.testing.assert_array_equal(obs.x, st.x)
        live = st.alive
        chosen = (
            obs.ctx.cand_x[np.arange(15), obs.moves],
            obs.ctx.cand_y[np.arange(15), obs.moves],
        )
        assert (chosen[0][live] == st.x[live]).all() and (chosen[1][live] == st.y[live]).all()
        for i in range(15):
            for k in range(3):
                cell = (obs.ctx.cand_x[i, k], obs.ctx.cand_y[i, k])
                others = sum(
                    1 for j in range(15) if j != i and live[j] and (st.x[j], st.y[j]) == cell
                )
                assert obs.nu2_true[i, k] == 1 + others
            # Eq. 7 with the true occupancies: z before the scan, shared among the m visitors.
            if live[i] and area.inside(st.x[i], st.y[i]):
                zb = recs[t + q].z[st.x[i], st.y[i]]
                m = entered.counts[st.x[i], st.y[i]]
                assert obs.reward[i] == pytest.approx(zb * (1 - 0.5**m) / m)
            else:
                assert obs.reward[i] == 0.0


def test_reset_rule_restores_cells_visited_enough_times():
    area = Area(6, 5, 1)
    params = SearchParams(area, 0.5, 0.02, reset_after_visits=3)
    x, y, o = south_edge_layout(area, 4)
    recs = list(
        run_search(
            make_team(area, x, y, o),
            initial_map(area, 0.02),
            GreedyStrategy(0.5),
            params,
            np.random.default_rng(0),
            60,
        )
    )
    visits = np.zeros((6, 5), dtype=np.int64)
    z = initial_map(area, 0.02)
    for r in recs:
        z = scan(z, r.counts, 0.5)
        visits += r.counts
        full = visits >= 3
        z[full], visits[full] = 1.0, 0
        np.testing.assert_array_equal(r.z, z)
    assert recs[-1].certainty < 0.9  # the map keeps being refilled
    with pytest.raises(ValueError, match="reset_after_visits"):
        SearchParams(area, 0.5, 0.02, reset_after_visits=0)


def test_split_loop_equals_team_step():
    area = Area(20, 20, 1)
    params = SearchParams(area, 0.5, 0.02)
    x, y, o = south_edge_layout(area, 15)
    team = make_team(area, x, y, o)
    z = initial_map(area, 0.02)
    _, z1, info = team_step(team, z, GreedyStrategy(0.5), params, np.random.default_rng(3))
    moves, _ = decide(team, z, GreedyStrategy(0.5), area, np.random.default_rng(3))
    s2 = advance(team, moves)
    z2, counts, _ = scan_team(z, s2, area, 0.5)
    np.testing.assert_array_equal(moves, info.moves)
    np.testing.assert_array_equal(z1, z2)
    np.testing.assert_array_equal(counts, info.counts)
    np.testing.assert_array_equal(z2, scan(z, visit_counts(area, s2.x, s2.y), 0.5))


def test_replace_states_keeps_the_team_viable():
    area = Area(6, 6, 1)
    team = make_team(area, [1, 3, 4], [2, 0, 3], [0, 0, 0])
    team = advance(team, np.array([1, 1, 1]))
    # Vehicle 0 flown onto a good state; vehicle 1 outside the flyable area; 2 into a dead end.
    out = replace_states(team, np.array([2, 9, 6]), np.array([3, 2, 6]), np.array([1, 2, 0]), area)
    assert area.is_viable(out.x, out.y, out.o).all()
    assert (out.x[0], out.y[0], out.o[0]) == (2, 3, 1)
    allowed = area.allowed_moves(out.x, out.y, out.o)
    assert allowed[np.arange(3), out.planned[:, 0]].all()
    ctx = build_context(out, np.ones((6, 6)), area)
    assert ctx.allowed.any(axis=1).all()


def test_plan_ahead_two_flies_each_decision_two_steps_later():
    recs = paper_run(LookaheadStrategy(0.5, 2), 4, steps=12, q=2)
    for t in range(1, 10):
        decided = recs[t + 1].info.moves  # decided at step t
        np.testing.assert_array_equal(recs[t + 1].state.planned[:, 1], decided)
        np.testing.assert_array_equal(recs[t + 2].state.planned[:, 0], decided)


def test_bad_start_states_refused():
    area = Area(5, 5, 1)
    with pytest.raises(ValueError, match="not viable"):
        make_team(area, [6], [0], [2])
    with pytest.raises(ValueError, match="non-viable"):
        make_team(area, [2], [4], [0], plan_ahead=3)


class FixedMoves:
    """A strategy that returns the moves it was given, allowed or not."""

    def __init__(self, moves):
        self.moves = np.asarray(moves)

    def decide(self, ctx, state, rng):
        """Return the fixed moves."""
        return self.moves


def test_decide_refuses_bad_strategy_output():
    area = Area(5, 5, 1)
    team = make_team(area, [2, 2], [0, 3], [0, 0])  # vehicle 1 reaches (2, 4) N: no f
    z = initial_map(area, 0.02)
    rng = np.random.default_rng(0)
    assert decide(team, z, FixedMoves([1, 0]), area, rng)[0].tolist() == [1, 0]
    with pytest.raises(ValueError, match="shape"):
        decide(team, z, FixedMoves([1, 1, 1]), area, rng)
    with pytest.raises(ValueError, match="not allowed"):
        decide(team, z, FixedMoves([1, 1]), area, rng)  # straight out of the margin
