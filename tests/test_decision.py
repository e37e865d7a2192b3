"""Decision context (Sec. 5.1-5.2): candidates, nu1, competitors, estimators, rewards."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.decision import build_context
from planner.estimators import AloneEstimator, UniformCompetitorEstimator
from planner.headings import apply_move
from planner.rewards import cooperative_reward, greedy_reward
from planner.team import make_team
from planner.viability import Area


def random_team(area, n, rng, dead_share=0.2):
    viable = np.argwhere(area.viable)
    m = area.margin
    pick = viable[rng.integers(0, len(viable), n)]
    x, y, o = pick[:, 0] - m, pick[:, 1] - m, pick[:, 2]
    allowed = area.allowed_moves(x, y, o)
    keys = np.where(allowed, rng.random(allowed.shape), -1.0)
    team = make_team(area, x, y, o, first_moves=np.argmax(keys, axis=1))
    team.alive = rng.random(n) >= dead_share
    return team


@settings(max_examples=40, deadline=None)
@given(
    st.integers(2, 9),
    st.integers(2, 7),
    st.integers(0, 2),
    st.integers(1, 25),
    st.integers(0, 2**31),
)
def test_nu1_and_competitors_match_brute_force(lx, ly, margin, n, seed):
    area = Area(lx, ly, margin)
    if not area.viable.any():
        return
    rng = np.random.default_rng(seed)
    team = random_team(area, n, rng)
    z = rng.uniform(0.02, 1.0, (lx, ly))
    ctx = build_context(team, z, area)
    x1, y1, o1 = apply_move(team.x, team.y, team.o, team.planned[:, 0])
    x1 = np.where(team.alive, x1, team.x)
    y1 = np.where(team.alive, y1, team.y)
    o1 = np.where(team.alive, o1, team.o)
    cands, allowed = [], []
    for i in range(n):
        c = [tuple(int(v) for v in apply_move(x1[i], y1[i], o1[i], u)) for u in range(3)]
        cands.append(c)
        allowed.append([bool(area.is_viable(*s)) and bool(team.alive[i]) for s in c])
    for i in range(n):
        for k in range(3):
            cx, cy, co = cands[i][k]
            assert (ctx.cand_x[i, k], ctx.cand_y[i, k], ctx.cand_o[i, k]) == (cx, cy, co)
            assert ctx.allowed[i, k] == allowed[i][k]
            if not team.alive[i]:
                assert ctx.nu1[i, k] == 0 and ctx.competitors[i, k] == 0
                continue
            nu1 = sum(1 for j in range(n) if team.alive[j] and (x1[j], y1[j]) == (cx, cy))
            comp = sum(
                1
                for j in range(n)
                if j != i and any(allowed[j][u] and cands[j][u][:2] == (cx, cy) for u in range(3))
            )
            expect_z = z[cx, cy] if 0 <= cx < lx and 0 <= cy < ly else 0.0
            assert ctx.nu1[i, k] == nu1
            assert ctx.competitors[i, k] == comp
            assert ctx.z_k[i, k] == expect_z
    feats = ctx.features
    assert feats.shape == (n, 6) and feats.dtype == np.float32
    np.testing.assert_allclose(feats[:, 3:], ctx.competitors / 8.0)


@settings(max_examples=30, deadline=None)
@given(st.integers(3, 9), st.integers(3, 7), st.integers(1, 20), st.integers(0, 2**31))
def test_uniform_estimator_matches_brute_force(lx, ly, n, seed):
    area = Area(lx, ly, 1)
    rng = np.random.default_rng(seed)
    team = random_team(area, n, rng)
    ctx = build_context(team, np.ones((lx, ly)), area)
    nu2 = UniformCompetitorEstimator().predict(ctx)
    for i in range(n):
        for k in range(3):
            cell = (ctx.cand_x[i, k], ctx.cand_y[i, k])
            expect = 1.0
            for j in range(n):
                if j == i or not ctx.allowed[j].any():
                    continue
                hits = sum(
                    1
                    for u in range(3)
                    if ctx.allowed[j, u] and (ctx.cand_x[j, u], ctx.cand_y[j, u]) == cell
                )
                expect += hits / ctx.allowed[j].sum()
            assert nu2[i, k] == pytest.approx(expect)
    np.testing.assert_array_equal(AloneEstimator().predict(ctx), 1.0)


def test_rewards_are_eqs_7_and_8():
    assert greedy_reward(0.8, 0.5) == pytest.approx(0.4)
    # One vehicle there at t+1, two (with us) at t+2: 0.5 * (1 - 0.25) / 2 * 0.8.
    assert cooperative_reward(0.8, 1, 2, 0.5) == pytest.approx(0.15)
    # Alone and unvisited the cooperative reward is the greedy one.
    assert cooperative_reward(0.3, 0, 1, 0.7) == pytest.approx(greedy_reward(0.3, 0.7))


def test_plan_ahead_context_discounts_known_scans():
    """With q = 2 the decision is made from the t+2 state and z already counts the t+1 scans."""
    area = Area(5, 6, 1)
    team = make_team(area, [2, 2], [0, 1], [0, 0], plan_ahead=2)
    z = np.ones((5, 6))
    ctx = build_context(team, z, area, eta=0.5)
    np.testing.assert_array_equal(ctx.y, [2, 3])
    assert ctx.z_map[2, 1] == 0.5 and ctx.z_map[2, 2] == 0.5 and ctx.z_map[2, 3] == 1.0
    # Vehicle 0's forward candidate (2, 3) holds vehicle 1 at t+2: nu1 = 1.
    assert ctx.nu1[0, 1] == 1 and ctx.z_k[0, 1] == 1.0
    with pytest.raises(ValueError, match="eta"):
        build_context(team, z, area)
