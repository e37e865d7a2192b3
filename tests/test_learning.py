"""CL/DL/OCL estimators: who trains on what, the reward average, the copy rule, determinism."""

import dataclasses

import numpy as np
import pytest
import torch

from planner.decision import DecisionContext, build_context
from planner.estimators import Observation, OccupancyEstimator
from planner.learning import LearnedEstimator, LearningSettings
from planner.levenberg_marquardt import LMSettings, SampleWindow
from planner.team import make_team
from planner.viability import Area

AREA = Area(10, 10, margin=1)
SMALL_LM = LMSettings(iterations=2, window=8)


def _context(n: int = 5) -> DecisionContext:
    """Vehicles heading north along y = 2, two columns apart; the last one lost."""
    x = np.arange(n, dtype=np.int64) * 2
    state = make_team(AREA, x, np.full(n, 2), np.zeros(n, dtype=np.int64))
    state.alive[-1] = False
    return build_context(state, np.ones((10, 10)), AREA)


def _obs(
    ctx: DecisionContext,
    nu2: np.ndarray,
    reward: np.ndarray,
    x: np.ndarray | None = None,
    y: np.ndarray | None = None,
) -> Observation:
    n = ctx.n
    return Observation(
        ctx=ctx,
        moves=np.ones(n, dtype=np.int64),
        nu2_true=np.asarray(nu2, dtype=np.int64),
        reward=np.asarray(reward, dtype=np.float64),
        x=ctx.cand_x[:, 1] if x is None else np.asarray(x, dtype=np.int64),
        y=ctx.cand_y[:, 1] if y is None else np.asarray(y, dtype=np.int64),
        alive=ctx.alive.copy(),
    )


def _est(mode: str, n: int = 5, seed: int = 0, **kw: float) -> LearnedEstimator:
    settings = LearningSettings(mode=mode, lm=SMALL_LM, hidden=4, **kw)  # type: ignore[arg-type]
    return LearnedEstimator(n, settings, np.random.default_rng(seed))


def test_implements_protocol_and_predicts_at_least_one() -> None:
    ctx = _context()
    for mode in ("cl", "dl", "ocl"):
        est = _est(mode)
        assert isinstance(est, OccupancyEstimator)
        pred = est.predict(ctx)
        assert pred.shape == (5, 3) and bool((pred >= 1.0).all())


def test_cl_one_network_trained_on_every_live_vehicle() -> None:
    ctx = _context()
    est = _est("cl")
    est.learn(_obs(ctx, np.full((5, 3), 2), np.zeros(5)), np.random.default_rng(1))
    assert est.nets.n_sets == 1
    assert int(est.window.filled[0].sum()) == 4  # four live vehicles, the lost one left out
    pred = est.predict(ctx)
    same = np.all(ctx.features == ctx.features[0], axis=1)
    np.testing.assert_array_equal(pred[same], np.broadcast_to(pred[0], pred[same].shape))


def test_dl_each_vehicle_trains_on_its_own_samples_only() -> None:
    ctx = _context()
    est = _est("dl")
    before = est.nets.params.clone()
    nu2 = np.array([[1, 2, 3]] * 5)
    est.learn(_obs(ctx, nu2, np.zeros(5)), np.random.default_rng(1))
    assert est.window.filled.sum(dim=1).tolist() == [1, 1, 1, 1, 0]
    assert torch.equal(est.window.targets[2, 0], torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64))
    changed = (est.nets.params != before).any(dim=1).reshape(5, 3).any(dim=1)
    assert changed.tolist() == [True, True, True, True, False]  # the lost vehicle untouched


def test_learning_moves_predictions_towards_truth() -> None:
    ctx = _context()
    est = _est("dl")
    nu2 = np.array([[1, 3, 2]] * 5)
    err0 = np.abs(est.predict(ctx) - nu2)[:4].mean()
    for _ in range(10):
        est.learn(_obs(ctx, nu2, np.zeros(5)), np.random.default_rng(1))
    err = np.abs(est.predict(ctx) - nu2)[:4].mean()
    assert err < 0.05 * err0, (err0, err)


def test_learning_off_is_a_no_op() -> None:
    ctx = _context()
    est = _est("ocl", pi=1.0)
    est.learning = False
    before = est.nets.params.clone()
    est.learn(_obs(ctx, np.full((5, 3), 2), np.ones(5)), np.random.default_rng(1))
    assert torch.equal(est.nets.params, before) and not est.rho_bar.any()
    assert not est.window.filled.any()


def test_reward_average() -> None:
    ctx = _context()
    est = _est("ocl", pi=0.0, alpha=0.25)
    r1 = np.array([0.4, 0.2, 0.0, 0.8, 0.9])
    r2 = np.array([0.0, 0.4, 0.4, 0.4, 0.9])
    est.learn(_obs(ctx, np.ones((5, 3)), r1), np.random.default_rng(1))
    est.learn(_obs(ctx, np.ones((5, 3)), r2), np.random.default_rng(1))
    expected = 0.75 * (0.25 * r1) + 0.25 * r2
    expected[4] = 0.0  # lost: receives nothing
    np.testing.assert_allclose(est.rho_bar, expected, rtol=0, atol=1e-15)


def test_copy_rule_pi_one() -> None:
    """Neighbours (Chebyshev <= 1, same cell included) copy from the best; far ones do not."""
    ctx = _context()
    est = _est("ocl", pi=1.0, alpha=1.0)
    # after learning: rho_bar = reward. Vehicles 0, 1 neighbours (1 apart); 2 shares 3's cell;
    # 4 is lost (never copies nor is copied).
    x = np.array([0, 1, 6, 6, 1])
    y = np.array([3, 4, 3, 3, 3])
    reward = np.array([0.1, 0.3, 0.5, 0.2, 0.9])
    est.learn(_obs(ctx, np.full((5, 3), 2), reward, x, y), np.random.default_rng(1))
    p = est.nets.params.reshape(5, 3, -1)
    assert torch.equal(p[0], p[1]) and torch.equal(p[3], p[2])
    assert not torch.equal(p[1], p[2]) and not torch.equal(p[4], p[1])
    np.testing.assert_array_equal(est.rho_bar[:4], [0.3, 0.3, 0.5, 0.5])
    assert est.rho_bar[4] == 0.0
    assert torch.equal(est.window.inputs[0], est.window.inputs[1])
    assert torch.equal(est.mu.reshape(5, 3)[3], est.mu.reshape(5, 3)[2])
    assert est.copies == 2


def test_copy_rule_takes_the_best_neighbour_from_before_any_copy() -> None:
    ctx = _context()
    est = _est("ocl", pi=1.0, alpha=1.0)
    x = np.array([0, 1, 2, 8, 8])  # 0-1-2 in a row: 0 sees 1, 1 sees 0 and 2
    y = np.array([3, 3, 3, 8, 8])
    reward = np.array([0.1, 0.2, 0.3, 0.0, 0.0])
    est.learn(_obs(ctx, np.full((5, 3), 2), reward, x, y), np.random.default_rng(1))
    # 1 copies 2's; 0 copies 1's networks as they were before this step's copies
    np.testing.assert_array_equal(est.rho_bar[:3], [0.2, 0.3, 0.3])
    p = est.nets.params.reshape(5, 3, -1)
    assert torch.equal(p[1], p[2]) and not torch.equal(p[0], p[2])


def test_copy_rule_pi_zero_is_dl_draw_for_draw() -> None:
    ctx = _context()
    dl, ocl = _est("dl", seed=3), _est("ocl", seed=3, pi=0.0)
    rng_dl, rng_ocl = np.random.default_rng(9), np.random.default_rng(9)
    x = np.array([0, 1, 1, 2, 2])
    y = np.array([3, 3, 4, 4, 3])
    for step in range(4):
        reward = np.linspace(0.1, 0.5, 5) * (step + 1)
        nu2 = np.full((5, 3), 1 + step % 3)
        dl.learn(_obs(ctx, nu2, reward, x, y), rng_dl)
        ocl.learn(_obs(ctx, nu2, reward, x, y), rng_ocl)
    assert torch.equal(dl.nets.params, ocl.nets.params) and ocl.copies == 0
    assert rng_dl.random() == rng_ocl.random()


@pytest.mark.parametrize("pi", [0.3, 0.7])
def test_copy_probability_is_drawn_from_the_rng(pi: float) -> None:
    ctx = _context()
    copies = []
    for seed in range(60):
        est = _est("ocl", pi=pi, alpha=1.0)
        reward = np.array([0.1, 0.3, 0.0, 0.0, 0.0])
        x, y = np.array([0, 1, 6, 9, 9]), np.array([3, 3, 6, 0, 0])
        est.learn(_obs(ctx, np.ones((5, 3)), reward, x, y), np.random.default_rng(seed))
        copies.append(est.copies)
    share = np.mean(copies)
    assert abs(share - pi) < 0.2, share


def test_batched_and_per_vehicle_training_agree() -> None:
    ctx = _context()
    settings = LearningSettings(mode="ocl", pi=0.5, lm=SMALL_LM, hidden=4)
    a = LearnedEstimator(5, settings, np.random.default_rng(4))
    b = LearnedEstimator(5, settings, np.random.default_rng(4), batched=False)
    ra, rb = np.random.default_rng(5), np.random.default_rng(5)
    for step in range(6):
        nu2 = np.full((5, 3), 1 + step % 3)
        obs = _obs(ctx, nu2, np.linspace(0.0, 0.4, 5) + 0.1 * step)
        a.learn(obs, ra)
        b.learn(obs, rb)
    diff = (a.nets.params - b.nets.params).abs().max().item()
    assert diff < 1e-9, f"largest parameter difference {diff}"
    np.testing.assert_array_equal(a.rho_bar, b.rho_bar)


def test_same_seed_same_estimator() -> None:
    ctx = _context()
    runs = []
    for _ in range(2):
        est = _est("ocl", seed=11, pi=0.5)
        rng = np.random.default_rng(12)
        for step in range(3):
            est.learn(_obs(ctx, np.full((5, 3), 1 + step), np.arange(5) * 0.1), rng)
        runs.append((est.nets.params.clone(), est.predict(ctx)))
    assert torch.equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_settings_refuse_bad_values() -> None:
    with pytest.raises(ValueError, match="pi"):
        LearningSettings(pi=1.5)
    with pytest.raises(ValueError, match="alpha"):
        LearningSettings(alpha=0.0)
    with pytest.raises(ValueError, match="mode"):
        LearningSettings(mode="xl")  # type: ignore[arg-type]


def _protocol_parts(n_train: int, reset: int, seed: int = 0, mode: str = "ocl") -> tuple:
    from planner.protocol import ProtocolSettings
    from planner.strategies import CooperativeStrategy
    from planner.team_step import SearchParams
    from planner.uncertainty import initial_map

    area = Area(8, 6, margin=1)
    state = make_team(area, np.array([1, 3, 5, 6]), np.zeros(4), np.zeros(4, dtype=np.int64))
    rng = np.random.default_rng(seed)
    est = LearnedEstimator(4, LearningSettings(mode=mode, lm=SMALL_LM, hidden=4), rng)
    strategy = CooperativeStrategy(0.5, est)
    params = SearchParams(area=area, eta=0.5, C=0.02)
    settings = ProtocolSettings(n_train=n_train, n_eval=30, reset_after_visits=reset)
    return state, initial_map(area, 0.02), strategy, params, rng, settings, est


def test_reset_rule_in_training_and_fresh_map_for_evaluation() -> None:
    from planner.protocol import run_protocol

    # reset after 1 visit: every scanned cell is back at 1 at once, so certainty stays 0
    *args, est = _protocol_parts(n_train=20, reset=1)
    res = run_protocol(*args, estimator=est)
    assert len(res.train) == 21 and all(t.certainty == 0.0 for t in res.train)
    # reset after 3 visits: no cell gets below eta**2 = 0.25, so certainty <= 0.75
    *args, est = _protocol_parts(n_train=40, reset=3)
    res = run_protocol(*args, estimator=est)
    assert max(t.certainty for t in res.train) <= 0.75 + 1e-12
    assert max(t.certainty for t in res.train) > 0.0
    # evaluation starts on a fresh map: step 0 is just the start scan of 4 cells
    assert res.eval[0].certainty == pytest.approx(4 * 0.5 / 48)
    assert not est.learning and est.window.filled.any()
    assert res.prediction_mae is not None and res.prediction_mae >= 0.0


def test_evaluation_does_not_learn() -> None:
    from planner.protocol import run_protocol

    *args, est = _protocol_parts(n_train=10, reset=3)
    run_protocol(*args, estimator=est)
    frozen = est.nets.params.clone()
    state, z, strategy, params, rng, settings = args
    no_training = dataclasses.replace(settings, n_train=0)
    run_protocol(state, z, strategy, params, rng, no_training, estimator=est)
    assert torch.equal(est.nets.params, frozen)


@pytest.mark.parametrize("mode", ["cl", "dl", "ocl"])
def test_protocol_deterministic_with_one_seed(mode: str) -> None:
    from planner.protocol import run_protocol

    results = []
    for _ in range(2):
        *args, est = _protocol_parts(n_train=15, reset=3, seed=21, mode=mode)
        res = run_protocol(*args, estimator=est)
        results.append(
            (
                [(t.certainty, t.copies) for t in res.train],
                [(e.certainty, e.abs_error_sum, e.x.tolist(), e.y.tolist()) for e in res.eval],
                est.nets.params.clone(),
            )
        )
    assert results[0][:2] == results[1][:2]
    assert torch.equal(results[0][2], results[1][2])


def _block_team(n: int) -> DecisionContext:
    """Vehicles on a 20 x 20 grid far apart (all features 0), heading north."""
    area = Area(20, 20, margin=1)
    x, y = (np.arange(n) % 5) * 4 + 1, (np.arange(n) // 5) * 6 + 2
    state = make_team(area, x, y, np.zeros(n, dtype=np.int64))
    return build_context(state, np.ones((20, 20)), area)


@pytest.mark.parametrize("seed", [0, 1])
def test_cl_window_spans_steps_not_samples(seed: int) -> None:
    """CL keeps ``window`` steps of all vehicles' samples, so it does not forget a recent state.

    Toy of the failure at the paper's setting: 15 vehicles see a crowded state (3 competitors
    per candidate, true nu 2) for 6 steps, then a lone one (nu 1) for 6 steps. A window of 8
    steps still holds 2 crowded steps and predicts ~2 there; a window of 8 *samples* (the old
    sizing, about half a step of a 15-UAV team) holds only lone samples and predicts ~1.
    """
    n = 15
    lone = _block_team(n)
    crowded = dataclasses.replace(lone, competitors=np.full((n, 3), 3, dtype=np.int64))
    preds = []
    for sized_in_steps in (True, False):
        settings = LearningSettings(mode="cl", hidden=4, lm=LMSettings(window=8))
        est = LearnedEstimator(n, settings, np.random.default_rng(seed))
        assert est.window.window == 8 * n
        if not sized_in_steps:
            est.window = SampleWindow(1, 8)
        rng = np.random.default_rng(0)
        for ctx, nu in [(crowded, 2)] * 6 + [(lone, 1)] * 6:
            est.learn(_obs(ctx, np.full((n, 3), nu), np.zeros(n)), rng)
        preds.append(est.predict(crowded)[0])
    np.testing.assert_allclose(preds[0], 2.0, atol=0.1)
    np.testing.assert_allclose(preds[1], 1.0, atol=0.1)


def test_dl_window_is_per_vehicle() -> None:
    est = _est("dl")
    assert est.window.window == SMALL_LM.window and est.window.inputs.shape[:2] == (5, 8)


def test_packed_marks_shared_cell_and_heading_only() -> None:
    """Two vehicles in one cell with one heading are a pack; another heading or cell is not."""
    from planner.protocol import packed

    area = Area(10, 10, margin=1)
    x = np.array([4, 4, 4, 6, 6])
    y = np.array([4, 4, 4, 4, 4])
    o = np.array([0, 0, 2, 0, 0])  # 0, 1 share cell and heading; 2 same cell, heading E
    state = make_team(area, x, y, o, first_moves=1)
    state.alive[4] = False  # 3 and 4 would share, but 4 is lost
    ctx = build_context(state, np.ones((10, 10)), area)
    assert packed(ctx).tolist() == [True, True, False, False, False]
