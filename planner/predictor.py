"""Occupancy predictor networks of Sec. 5.2 and 7: stacked small feed-forward nets in torch.

Each vehicle's predictor is a *set* of three independent sub-networks, one per candidate
cell l, f, r, each mapping the state ``s_i(t)`` (6 features, see
``planner.decision.DecisionContext.features``) to ``nu_k(t+2)``, the number of vehicles in
candidate ``k`` at ``t + 2`` including the vehicle itself. A sub-network is

    a = w2 . tanh(W1 s + b1) + b2,    nu_hat = 1 + softplus(a)  (>= 1, smooth)

and its parameters are one flat vector of length ``n_params(hidden) = 8 hidden + 1``
(order: W1 row-major (hidden, 6), b1 (hidden,), w2 (hidden,), b2 (1,)).

All sub-networks of a team are stacked along a leading axis ``G`` (a network set ``j`` owns
sub-networks ``3 j + k``), so one batched call evaluates, differentiates or trains all of
them. The Jacobian is written out analytically (batched matmuls), which is what the
Levenberg-Marquardt step needs; ``tests/test_predictor.py`` checks it against
``torch.func.jacrev``. Computation is in float64 (LM normal equations are ill-conditioned in
float32); CPU only.
"""

from __future__ import annotations

from typing import Final

import numpy as np
import torch

N_FEATURES: Final = 6
"""Length of the state ``s_i(t)`` (Sec. 5.2)."""
N_CANDIDATES: Final = 3
"""Sub-networks per set: candidates l, f, r."""
DTYPE: Final = torch.float64


def n_params(hidden: int) -> int:
    """Count the parameters of one sub-network with ``hidden`` tanh units."""
    return hidden * N_FEATURES + 2 * hidden + 1


def _unpack(
    params: torch.Tensor, hidden: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Split ``(G, P)`` flat parameters into W1 (G,H,6), b1 (G,H), w2 (G,H), b2 (G,)."""
    h, f = hidden, N_FEATURES
    w1 = params[:, : h * f].reshape(-1, h, f)
    b1 = params[:, h * f : h * f + h]
    w2 = params[:, h * f + h : h * f + 2 * h]
    b2 = params[:, h * f + 2 * h]
    return w1, b1, w2, b2


def init_params(n_nets: int, hidden: int, generator: torch.Generator) -> torch.Tensor:
    """Random ``(n_nets, P)`` parameters: W1 ~ N(0, 1/6), w2 ~ N(0, 1/hidden), biases 0.

    With zero output bias an untrained net predicts about ``1 + softplus(0) = 1.69``.
    """
    if n_nets < 1 or hidden < 1:
        raise ValueError(f"need n_nets >= 1 and hidden >= 1, got {n_nets} and {hidden}")
    w1 = torch.randn(n_nets, hidden * N_FEATURES, generator=generator, dtype=DTYPE)
    w1 = w1 / np.sqrt(N_FEATURES)
    w2 = torch.randn(n_nets, hidden, generator=generator, dtype=DTYPE) / np.sqrt(hidden)
    zeros_b1 = torch.zeros(n_nets, hidden, dtype=DTYPE)
    zeros_b2 = torch.zeros(n_nets, 1, dtype=DTYPE)
    return torch.cat([w1, zeros_b1, w2, zeros_b2], dim=1)


def forward(params: torch.Tensor, inputs: torch.Tensor, hidden: int) -> torch.Tensor:
    """Evaluate ``G`` sub-networks on their own inputs ``(G, B, 6)``: outputs ``(G, B)``, >= 1."""
    w1, b1, w2, b2 = _unpack(params, hidden)
    act = torch.tanh(torch.einsum("ghf,gbf->gbh", w1, inputs) + b1[:, None, :])
    pre = torch.einsum("gbh,gh->gb", act, w2) + b2[:, None]
    return 1.0 + torch.nn.functional.softplus(pre)


def forward_and_jacobian(
    params: torch.Tensor, inputs: torch.Tensor, hidden: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Evaluate outputs ``(G, B)`` and their Jacobian ``(G, B, P)`` w.r.t. each net's parameters."""
    w1, b1, w2, b2 = _unpack(params, hidden)
    act = torch.tanh(torch.einsum("ghf,gbf->gbh", w1, inputs) + b1[:, None, :])
    pre = torch.einsum("gbh,gh->gb", act, w2) + b2[:, None]
    out = 1.0 + torch.nn.functional.softplus(pre)
    dout = torch.sigmoid(pre)  # d out / d pre
    dhid = (1.0 - act * act) * w2[:, None, :]  # d pre / d (W1 s + b1), (G, B, H)
    g, b = inputs.shape[0], inputs.shape[1]
    d_w1 = (dhid[..., :, None] * inputs[..., None, :]).reshape(g, b, -1)
    d_b2 = torch.ones(g, b, 1, dtype=params.dtype)
    jac = torch.cat([d_w1, dhid, act, d_b2], dim=2) * dout[..., None]
    return out, jac


class OccupancyNetworks:
    """``n_sets`` tripartite predictors (one per vehicle, or one shared), stacked for batching.

    ``params`` is ``(3 n_sets, P)``: sub-network ``k`` of set ``j`` is row ``3 j + k``.
    """

    def __init__(self, n_sets: int, hidden: int, generator: torch.Generator) -> None:
        self.n_sets = n_sets
        self.hidden = hidden
        self.params = init_params(N_CANDIDATES * n_sets, hidden, generator)

    def predict(self, features: torch.Tensor) -> torch.Tensor:
        """Predictions ``(n_sets, B, 3)`` from per-set feature rows ``(n_sets, B, 6)``."""
        s, b = features.shape[0], features.shape[1]
        inputs = features.to(DTYPE)[:, None].expand(s, N_CANDIDATES, b, N_FEATURES)
        out = forward(self.params, inputs.reshape(s * N_CANDIDATES, b, N_FEATURES), self.hidden)
        return out.reshape(s, N_CANDIDATES, b).transpose(1, 2)
