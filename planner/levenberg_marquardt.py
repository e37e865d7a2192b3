"""Levenberg-Marquardt training of the stacked occupancy networks (paper Sec. 7), batched.

The paper trains its predictors online "using the Levenberg-Marquardt procedure" and gives no
settings; ours, with their defaults (``LMSettings``):

- **Loss**: per sub-network, the sum of squared errors ``sum (nu_true - nu_hat)**2`` over the
  samples in its window.
- **Window** (``window = 64``): each network set keeps its most recent samples (state
  ``s_i(t)`` and the three true ``nu_k(t+2)``) in a ring buffer of ``window`` samples *per
  vehicle feeding it* (``planner.learning``: a per-vehicle DL/OCL set holds 64, the shared CL
  set of a 15-UAV team 64 x 15 = 960), so every set remembers the same 64 steps of
  experience. Sized in samples alone, CL's window spanned about 4 steps: at the paper's
  setting it then held ~6 distinct states (``J^T J`` of rank <= 4 of 49), and CL forgot what
  it had seen a few steps before (evaluation MAE on vehicles not sharing their state with
  another 0.081 -> 0.060 with the per-vehicle size, 6 seeds).
- **Step**: solve ``(J^T J + mu I) dw = J^T e`` per sub-network (``torch.linalg.solve`` on the
  stacked ``(G, P, P)`` systems), ``e = nu_true - nu_hat``; a step is accepted only if it lowers
  that network's loss.
- **Damping** (``mu_init = 1e-2``, bounded to ``[mu_min, mu_max] = [1e-3, 1e8]``, factor 10):
  each sub-network has its own ``mu``, divided by 10 after an accepted step and multiplied
  by 10 after a rejected one (the step is then undone). ``mu`` carries over between updates.
  The floor matters: the windows hold many identical states, so ``J^T J`` is rank-deficient,
  and with ``mu_min = 1e-8`` the weights drifted along its null space to |w| ~ 1e3 over 100
  online updates (predictions up to ~900 for rarely seen states); ``1e-3`` keeps them ~10-40.
  A weight-decay term (``+ lambda |w|^2``, regularised LM) was tried instead and rejected:
  with ``lambda = 1e-2`` CL's evaluation MAE rose from 0.33 to 0.52 (6 seeds) -- the
  large errors are not weight blow-up (see ``planner.learning``, "Why CL predicts worse").
- **Iterations** (``iterations = 3``): a fixed number of LM iterations per online update.

Every operation is batched over the leading network axis ``G``; running the same function on
one network at a time gives the same result (``tests/test_predictor.py`` holds them equal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import NDArray

from planner.predictor import DTYPE, N_CANDIDATES, N_FEATURES, forward, forward_and_jacobian


@dataclass(frozen=True)
class LMSettings:
    """Levenberg-Marquardt settings (see the module docstring for their meaning)."""

    iterations: int = 3
    window: int = 64
    mu_init: float = 1e-2
    mu_min: float = 1e-3
    mu_max: float = 1e8
    factor: float = 10.0

    def __post_init__(self) -> None:
        if self.iterations < 1:
            raise ValueError(f"iterations must be >= 1, got {self.iterations}")
        if self.window < 1:
            raise ValueError(f"window must be >= 1 sample, got {self.window}")
        if not 0 < self.mu_min <= self.mu_init <= self.mu_max:
            raise ValueError(
                "need 0 < mu_min <= mu_init <= mu_max, got "
                f"{self.mu_min}, {self.mu_init}, {self.mu_max}"
            )
        if self.factor <= 1:
            raise ValueError(f"factor must be > 1, got {self.factor}")


class SampleWindow:
    """Ring buffers of the most recent ``window`` samples, one per network set.

    ``inputs`` ``(S, W, 6)``, ``targets`` ``(S, W, 3)``, ``filled`` ``(S, W)`` bool, ``next``
    ``(S,)`` the slot the next sample goes to.
    """

    def __init__(self, n_sets: int, window: int) -> None:
        self.window = window
        self.inputs = torch.zeros(n_sets, window, N_FEATURES, dtype=DTYPE)
        self.targets = torch.zeros(n_sets, window, N_CANDIDATES, dtype=DTYPE)
        self.filled = torch.zeros(n_sets, window, dtype=torch.bool)
        self.next = np.zeros(n_sets, dtype=np.int64)

    def push(
        self,
        set_index: NDArray[np.int64],
        inputs: NDArray[np.floating],
        targets: NDArray[np.floating],
    ) -> None:
        """Append samples: row ``i`` (state ``(6,)``, true ``nu`` ``(3,)``) to set ``set_index[i]``.

        Several samples may go to one set; they are stored in order, and if more than ``window``
        arrive at once only the last ``window`` are kept.
        """
        idx = np.asarray(set_index, dtype=np.int64)
        if idx.size == 0:
            return
        order = np.argsort(idx, kind="stable")
        idx_sorted = idx[order]
        starts = np.searchsorted(idx_sorted, idx_sorted, side="left")
        rank = np.arange(idx.size) - starts  # position among this push's samples of the same set
        count = np.bincount(idx_sorted, minlength=len(self.next))[idx_sorted]
        keep = rank >= count - self.window
        rows, rank, count = idx_sorted[keep], rank[keep], count[keep]
        slots = (self.next[rows] + rank) % self.window
        src = torch.as_tensor(order[keep])
        r, c = torch.as_tensor(rows), torch.as_tensor(slots)
        self.inputs[r, c] = torch.as_tensor(np.asarray(inputs), dtype=DTYPE)[src]
        self.targets[r, c] = torch.as_tensor(np.asarray(targets), dtype=DTYPE)[src]
        self.filled[r, c] = True
        added = np.bincount(idx, minlength=len(self.next))
        self.next = (self.next + added) % self.window

    def copy_sets(self, dst: NDArray[np.int64], src: NDArray[np.int64]) -> None:
        """Overwrite the windows of sets ``dst`` with those of ``src`` (read before writing)."""
        d, s = torch.as_tensor(dst), torch.as_tensor(src)
        self.inputs[d] = self.inputs[s].clone()
        self.targets[d] = self.targets[s].clone()
        self.filled[d] = self.filled[s].clone()
        self.next[dst] = self.next[src].copy()

    def per_network(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Lay the windows out per sub-network: inputs ``(3S, W, 6)``, targets, mask ``(3S, W)``.

        Sub-network ``3 j + k`` sees set ``j``'s states and candidate ``k``'s true occupancy.
        """
        s, w = self.filled.shape
        inputs = self.inputs[:, None].expand(s, N_CANDIDATES, w, N_FEATURES)
        targets = self.targets.transpose(1, 2)
        mask = self.filled[:, None].expand(s, N_CANDIDATES, w)
        return (
            inputs.reshape(s * N_CANDIDATES, w, N_FEATURES),
            targets.reshape(s * N_CANDIDATES, w),
            mask.reshape(s * N_CANDIDATES, w).to(DTYPE),
        )


def sse(
    params: torch.Tensor,
    inputs: torch.Tensor,
    targets: torch.Tensor,
    mask: torch.Tensor,
    hidden: int,
) -> torch.Tensor:
    """Per-network sum of squared errors ``(G,)`` over the masked samples."""
    err = (targets - forward(params, inputs, hidden)) * mask
    return (err * err).sum(dim=1)


def lm_train(
    params: torch.Tensor,
    mu: torch.Tensor,
    inputs: torch.Tensor,
    targets: torch.Tensor,
    mask: torch.Tensor,
    active: torch.Tensor,
    hidden: int,
    settings: LMSettings,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``settings.iterations`` LM iterations on ``G`` networks at once; returns new params, mu.

    ``params`` ``(G, P)``, ``mu`` ``(G,)``, ``inputs`` ``(G, W, 6)``, ``targets`` and ``mask``
    ``(G, W)`` (1 for a filled slot), ``active`` ``(G,)`` bool: inactive networks are left as
    they are (parameters and damping).
    """
    n_p = params.shape[1]
    eye = torch.eye(n_p, dtype=params.dtype)
    for _ in range(settings.iterations):
        out, jac = forward_and_jacobian(params, inputs, hidden)
        err = (targets - out) * mask
        jac = jac * mask[..., None]
        loss = (err * err).sum(dim=1)
        jtj = jac.transpose(1, 2) @ jac
        jte = (jac.transpose(1, 2) @ err[..., None])[..., 0]
        step = torch.linalg.solve(jtj + mu[:, None, None] * eye, jte)
        trial = params + step
        trial_loss = sse(trial, inputs, targets, mask, hidden)
        accept = active & (trial_loss < loss)
        params = torch.where(accept[:, None], trial, params)
        mu_new = torch.where(accept, mu / settings.factor, mu * settings.factor)
        mu = torch.where(active, mu_new.clamp(settings.mu_min, settings.mu_max), mu)
    return params, mu
