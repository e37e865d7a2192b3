"""Predictor networks and Levenberg-Marquardt: Jacobian, convergence, batched == per-network."""

import numpy as np
import pytest
import torch
from torch.func import jacrev, vmap

from planner.levenberg_marquardt import LMSettings, SampleWindow, lm_train, sse
from planner.predictor import (
    DTYPE,
    OccupancyNetworks,
    forward,
    forward_and_jacobian,
    init_params,
    n_params,
)

HIDDEN = 6


def _toy(n_nets: int, n_samples: int, seed: int) -> tuple[torch.Tensor, ...]:
    """Make a smooth toy regression with targets >= 1, like occupancies."""
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(n_nets, n_samples, 6, generator=g, dtype=DTYPE)
    t = 1.0 + 2.0 * x[..., 0] ** 2 + x[..., 3] - 0.5 * x[..., 1] * x[..., 5]
    params = init_params(n_nets, HIDDEN, g)
    mask = torch.ones(n_nets, n_samples, dtype=DTYPE)
    return params, x, t, mask


def test_analytic_jacobian_matches_autograd() -> None:
    params, x, _, _ = _toy(5, 17, seed=1)

    def one(p: torch.Tensor, xx: torch.Tensor) -> torch.Tensor:
        return forward(p[None], xx[None], HIDDEN)[0]

    expected = vmap(jacrev(one))(params, x)
    out, jac = forward_and_jacobian(params, x, HIDDEN)
    assert jac.shape == (5, 17, n_params(HIDDEN))
    diff = (jac - expected).abs().max().item()
    assert diff < 1e-12, f"largest Jacobian difference {diff}"
    assert torch.equal(out, forward(params, x, HIDDEN))


def test_outputs_at_least_one() -> None:
    g = torch.Generator().manual_seed(3)
    params = 20.0 * init_params(4, HIDDEN, g)
    x = 10.0 * torch.randn(4, 50, 6, generator=g, dtype=DTYPE)
    assert bool((forward(params, x, HIDDEN) >= 1.0).all())


def test_lm_converges_on_toy_regression() -> None:
    params, x, t, mask = _toy(4, 64, seed=2)
    mu = torch.full((4,), 1e-2, dtype=DTYPE)
    active = torch.ones(4, dtype=torch.bool)
    start = sse(params, x, t, mask, HIDDEN)
    trained, _ = lm_train(params, mu, x, t, mask, active, HIDDEN, LMSettings(iterations=40))
    end = sse(trained, x, t, mask, HIDDEN)
    assert bool((end < 1e-2 * start).all()), f"start {start.tolist()} end {end.tolist()}"


def test_lm_never_increases_loss_and_respects_mu_bounds() -> None:
    params, x, t, mask = _toy(6, 30, seed=4)
    settings = LMSettings(iterations=1, mu_min=1e-3, mu_max=1e2)
    mu = torch.full((6,), 1e-2, dtype=DTYPE)
    active = torch.ones(6, dtype=torch.bool)
    loss = sse(params, x, t, mask, HIDDEN)
    for _ in range(25):
        params, mu = lm_train(params, mu, x, t, mask, active, HIDDEN, settings)
        new = sse(params, x, t, mask, HIDDEN)
        assert bool((new <= loss).all())
        assert bool(((mu >= 1e-3) & (mu <= 1e2)).all())
        loss = new


def test_inactive_networks_untouched() -> None:
    params, x, t, mask = _toy(3, 20, seed=5)
    mu = torch.full((3,), 1e-2, dtype=DTYPE)
    active = torch.tensor([True, False, True])
    new, new_mu = lm_train(params, mu, x, t, mask, active, HIDDEN, LMSettings())
    assert torch.equal(new[1], params[1]) and new_mu[1] == mu[1]
    assert not torch.equal(new[0], params[0])


def test_batched_equals_per_network() -> None:
    """One batched LM update of 45 networks equals 45 separate updates to 1e-9."""
    params, x, t, mask = _toy(45, 40, seed=6)
    mask[:, 30:] = 0.0  # partly filled windows
    mu = torch.logspace(-4, 2, 45, dtype=DTYPE)
    active = torch.ones(45, dtype=torch.bool)
    settings = LMSettings(iterations=4)
    batched, batched_mu = lm_train(params, mu, x, t, mask, active, HIDDEN, settings)
    for g in range(45):
        s = slice(g, g + 1)
        one, one_mu = lm_train(params[s], mu[s], x[s], t[s], mask[s], active[s], HIDDEN, settings)
        diff = (one - batched[s]).abs().max().item()
        assert diff < 1e-9, f"network {g}: largest parameter difference {diff}"
        assert torch.allclose(one_mu, batched_mu[s], rtol=0, atol=0)


def test_window_keeps_latest_samples_in_order() -> None:
    w = SampleWindow(n_sets=2, window=4)
    feats = np.arange(36, dtype=float).reshape(6, 6)
    nu = np.arange(18, dtype=float).reshape(6, 3)
    w.push(np.array([0, 0, 1, 0, 0, 0]), feats, nu)
    # set 0 got rows 0, 1, 3, 4, 5: a window of 4 keeps rows 1, 3, 4, 5 (slot 0 wrapped)
    assert w.inputs[0, :, 0].tolist() == [30.0, 6.0, 18.0, 24.0]
    assert w.filled[0].all() and w.filled[1].tolist() == [True, False, False, False]
    assert w.targets[1, 0].tolist() == [6.0, 7.0, 8.0]
    w.push(np.array([0]), feats[:1], nu[:1])
    assert w.inputs[0, 1, 0].item() == 0.0  # the oldest (row 1 in slot 1) is replaced


@pytest.mark.parametrize("n_sets", [1, 4])
def test_network_sets_route_candidates(n_sets: int) -> None:
    nets = OccupancyNetworks(n_sets, HIDDEN, torch.Generator().manual_seed(7))
    feats = torch.rand(n_sets, 5, 6, dtype=DTYPE, generator=torch.Generator().manual_seed(8))
    out = nets.predict(feats)
    assert out.shape == (n_sets, 5, 3)
    j, k = n_sets - 1, 2
    row = nets.params[3 * j + k : 3 * j + k + 1]
    assert torch.allclose(out[j, :, k], forward(row, feats[j][None], HIDDEN)[0])


def test_state_features_hand_built_example() -> None:
    """s_i(t) of Sec. 5.2 for a hand-built team (all moves allowed in a 10 x 10 interior).

    At t+1: A (4,5) N and B (4,5) E share a cell, C (5,6) S, D (2,8) N far away, E lost.
    A's candidates (3,6) (4,6) (5,6); B's (5,6) (5,5) (5,4); C's (6,5) (5,5) (4,5).
    """
    from planner.decision import build_context
    from planner.team import make_team
    from planner.viability import Area

    area = Area(10, 10, margin=1)
    x = np.array([4, 3, 5, 2, 4])
    y = np.array([4, 5, 7, 7, 4])
    o = np.array([0, 2, 4, 0, 0])
    state = make_team(area, x, y, o, first_moves=1)
    state.alive[4] = False
    ctx = build_context(state, np.ones((10, 10)), area)
    expected = np.array(
        [
            [0, 0, 1, 0, 0, 1 / 8],  # A: C is in (5,6) at t+1; B can reach (5,6)
            [1, 0, 0, 1 / 8, 1 / 8, 0],  # B: (5,6) held by C, reachable by A; (5,5) by C
            [0, 0, 2, 0, 1 / 8, 0],  # C: A and B are in (4,5) at t+1; B can reach (5,5)
            [0, 0, 0, 0, 0, 0],  # D: alone
            [0, 0, 0, 0, 0, 0],  # E: lost, counted nowhere
        ],
        dtype=np.float32,
    )
    assert ctx.features.dtype == np.float32
    np.testing.assert_allclose(ctx.features, expected, rtol=0, atol=1e-7)
