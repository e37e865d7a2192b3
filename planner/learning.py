"""Learned occupancy estimators: centralized (CL), decentralized (DL), opportunistic (OCL), Sec. 7.

Each implements ``planner.estimators.OccupancyEstimator``: ``predict(ctx)`` gives the
predicted ``nu_k(t+2)`` (``(n, 3)``, >= 1, incl. the vehicle) from the state features of
Sec. 5.2, and ``learn(obs, rng)`` trains on the true ``nu_k(t+2)`` observed at ``t + 2``.

- **CL**: one network set; every live vehicle's sample goes to its window, which holds
  ``lm.window`` samples per vehicle (``n_vehicles * lm.window``), the same number of steps
  as a DL window; one LM update.
- **DL**: one set per vehicle (stable id = row), trained on its own samples only; all sets'
  LM updates run in one batched call.
- **OCL**: DL plus opportunistic copying. Each vehicle keeps the running reward average
  ``rho_bar <- (1 - alpha) rho_bar + alpha rho`` of the Eq. 7 rewards it actually received
  (``Observation.reward``; ``rho_bar`` starts at 0). After the step's training, two live
  vehicles are *neighbours* when their cells at ``t + 2`` are at Chebyshev distance <= 1 --
  we count the same cell (distance 0) as well: vehicles there are even closer, and the
  paper's rationale is the opportunity proximity gives. A vehicle with a neighbour of strictly
  higher ``rho_bar`` copies, with probability ``pi``, from its best such neighbour: the three
  networks, their LM damping, the sample window (the copied model comes with the data it was
  fitted to, so the next update does not immediately pull it back towards the discarded
  model; the vehicle's own samples replace the copied ones as it flies), and ``rho_bar``.
  All copies of a step read the state from before any copy of that step, so the result does
  not depend on vehicle order. One uniform number per vehicle with a better neighbour is
  drawn from the ``rng`` passed to ``learn``; with ``pi = 0`` nothing is drawn, so OCL with
  ``pi = 0`` is DL exactly, draw for draw.

**Limited communication** (``planner.communication``): OCL copies only from a neighbour whose
message got through that step (the paper's neighbouring-cells rule, further limited by the
radio); CL trains on the samples of vehicles linked to the ground station when they decided,
and a vehicle without a link predicts ``nu = 1`` (no network to ask: it decides as if alone,
Eq. 8 with ``nu2 = 1``); DL needs no link.

**Why CL predicts worse** (measured at the paper's setting, 15 UAVs, 6 seeds, n_train 100):
its error sits on vehicles that share their ``t + 1`` cell and heading with another. Such
vehicles have identical states ``s_i(t)``, so one shared network gives them identical
predictions and the same map gives them identical rewards: they take the same move and stay
together, and the true occupancy of the cell they pick is the pack size, not the predicted
~1-2 (a prediction of the crowd would just send the whole pack elsewhere together; no
function of ``s_i`` alone is right there). With random tie-breaks 33 % of CL's evaluation
predictions come from such packs (DL: 2 %, its vehicles' networks differ), with MAE 0.86
there against 0.08 elsewhere; with tie-break ``first`` 74 % (MAE 2.1). This is the paper's
own drawback (2) of CL, "all UAVs are forced to follow the same prediction model", and not
an optimisation failure: neither a larger window, a weight-decay term nor a lower damping
floor removes it (``planner.levenberg_marquardt``). ``planner.protocol`` reports the error
inside and outside packs separately.

Learning is switched off (``learning = False``) for the evaluation phase of Sec. 8; then
``learn`` does nothing. Network weights are initialised from a torch generator seeded from
the numpy generator given to the constructor. Threads are left to the caller
(``torch.set_num_threads``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import torch
from numpy.typing import NDArray

from planner.estimators import LEARNING_MODES, LearningMode
from planner.levenberg_marquardt import LMSettings, SampleWindow, lm_train
from planner.predictor import DTYPE, N_CANDIDATES, OccupancyNetworks

if TYPE_CHECKING:
    from planner.decision import DecisionContext
    from planner.estimators import Observation


@dataclass(frozen=True)
class LearningSettings:
    """Settings of a learned estimator (defaults ours: the paper gives none but ``beta = 8``).

    ``mode`` cl/dl/ocl; ``hidden`` tanh units per sub-network; ``pi`` copy probability and
    ``alpha`` reward-average rate (OCL only; ``0 <= pi <= 1``, ``0 < alpha <= 1``); ``lm``
    the Levenberg-Marquardt settings.
    """

    mode: LearningMode = "ocl"
    hidden: int = 6
    pi: float = 0.5
    alpha: float = 0.1
    lm: LMSettings = field(default_factory=LMSettings)

    def __post_init__(self) -> None:
        if self.mode not in LEARNING_MODES:
            raise ValueError(f"mode must be one of {LEARNING_MODES}, got {self.mode!r}")
        if self.hidden < 1:
            raise ValueError(f"hidden must be >= 1 unit, got {self.hidden}")
        if not 0.0 <= self.pi <= 1.0:
            raise ValueError(f"pi must be in [0, 1], got {self.pi}")
        if not 0.0 < self.alpha <= 1.0:
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha}")


class LearnedEstimator:
    """Occupancy estimator with online-trained networks; CL, DL or OCL by ``settings.mode``.

    ``n_vehicles`` is the team size (rows of every context, dead vehicles included).
    ``batched = False`` trains the sets one at a time (the twin of the batched update, for
    tests and benchmarks). Attributes: ``rho_bar`` ``(n,)`` running reward averages (OCL),
    ``copies`` number of network copies so far, ``learning`` whether ``learn`` trains.
    """

    def __init__(
        self,
        n_vehicles: int,
        settings: LearningSettings,
        rng: np.random.Generator,
        *,
        batched: bool = True,
    ) -> None:
        if n_vehicles < 1:
            raise ValueError(f"n_vehicles must be >= 1, got {n_vehicles}")
        self.n_vehicles = n_vehicles
        self.settings = settings
        self.shared = settings.mode == "cl"
        n_sets = 1 if self.shared else n_vehicles
        generator = torch.Generator().manual_seed(int(rng.integers(0, 2**63 - 1)))
        self.nets = OccupancyNetworks(n_sets, settings.hidden, generator)
        feeders = n_vehicles if self.shared else 1
        self.window = SampleWindow(n_sets, settings.lm.window * feeders)
        self.mu = torch.full((N_CANDIDATES * n_sets,), settings.lm.mu_init, dtype=DTYPE)
        self.rho_bar = np.zeros(n_vehicles)
        self.copies = 0
        self.learning = True
        self.batched = batched

    def predict(self, ctx: DecisionContext) -> NDArray[np.float64]:
        """Predicted ``nu_k(t+2)`` ``(n, 3)`` (>= 1) from the state features (Sec. 5.2)."""
        feats = torch.as_tensor(np.asarray(ctx.features), dtype=DTYPE)
        with torch.no_grad():
            if self.shared:
                out = self.nets.predict(feats[None])[0]
            else:
                out = self.nets.predict(feats[:, None])[:, 0]
        pred = np.asarray(out.numpy(), dtype=np.float64)
        if self.shared and ctx.linked is not None:  # no link to the central network: alone
            pred = np.where(ctx.linked[:, None], pred, 1.0)
        return pred

    def learn(self, obs: Observation, rng: np.random.Generator) -> None:
        """Store the live vehicles' samples, run the LM update, then (OCL) average and copy."""
        if not self.learning:
            return
        live = np.asarray(obs.alive, dtype=bool) & np.asarray(obs.ctx.alive, dtype=bool)
        if self.shared and obs.ctx.linked is not None:  # CL: only samples that were uploaded
            live &= obs.ctx.linked
        if not live.any():
            return
        rows = np.flatnonzero(live)
        feats = np.asarray(obs.ctx.features, dtype=np.float64)[rows]
        targets = np.asarray(obs.nu2_true, dtype=np.float64)[rows]
        if self.shared:
            sets = np.zeros(len(rows), dtype=np.int64)
            active_sets = np.array([True])
        else:
            sets = rows
            active_sets = live
        self.window.push(sets, feats, targets)
        self._train(active_sets)
        if self.settings.mode == "ocl":
            a = self.settings.alpha
            reward = np.asarray(obs.reward, dtype=np.float64)
            self.rho_bar[rows] = (1.0 - a) * self.rho_bar[rows] + a * reward[rows]
            self._copy(np.asarray(obs.x), np.asarray(obs.y), live, rng, obs.links)

    def _train(self, active_sets: NDArray[np.bool_]) -> None:
        """One LM update (``lm.iterations`` iterations) of the sets marked active.

        Batched: one ``lm_train`` call on all ``3 S`` sub-networks. Otherwise one call per
        active set on its three sub-networks (the twin the tests and benchmark compare).
        """
        inputs, targets, mask = self.window.per_network()
        active = torch.as_tensor(np.repeat(active_sets, N_CANDIDATES))
        hidden, lm = self.settings.hidden, self.settings.lm
        if self.batched:
            self.nets.params, self.mu = lm_train(
                self.nets.params, self.mu, inputs, targets, mask, active, hidden, lm
            )
            return
        params, mu = self.nets.params.clone(), self.mu.clone()
        for j in np.flatnonzero(active_sets):
            rows = slice(N_CANDIDATES * int(j), N_CANDIDATES * (int(j) + 1))
            params[rows], mu[rows] = lm_train(
                params[rows],
                mu[rows],
                inputs[rows],
                targets[rows],
                mask[rows],
                active[rows],
                hidden,
                lm,
            )
        self.nets.params, self.mu = params, mu

    def _copy(
        self,
        x: NDArray[np.int64],
        y: NDArray[np.int64],
        live: NDArray[np.bool_],
        rng: np.random.Generator,
        links: NDArray[np.bool_] | None = None,
    ) -> None:
        """OCL copy rule: lower ``rho_bar`` copies its best neighbour's with probability ``pi``.

        ``links`` ``[sender, receiver]``: under limited communication a neighbour can be
        copied only if its message got through this step (None: always).
        """
        pi = self.settings.pi
        if pi <= 0.0:
            return
        ids = np.flatnonzero(live)
        dist = np.maximum(
            np.abs(x[ids][:, None] - x[ids][None, :]), np.abs(y[ids][:, None] - y[ids][None, :])
        )
        rho = self.rho_bar[ids]
        better = (dist <= 1) & (rho[None, :] > rho[:, None])
        if links is not None:
            better &= links[np.ix_(ids, ids)].T
        has = better.any(axis=1)
        if not has.any():
            return
        best = np.argmax(np.where(better, rho[None, :], -np.inf), axis=1)
        take = rng.random(int(has.sum())) < pi
        dst = ids[has][take]
        src = ids[best[has]][take]
        if dst.size == 0:
            return
        dst_rows = (N_CANDIDATES * dst[:, None] + np.arange(N_CANDIDATES)).reshape(-1)
        src_rows = (N_CANDIDATES * src[:, None] + np.arange(N_CANDIDATES)).reshape(-1)
        d, s = torch.as_tensor(dst_rows), torch.as_tensor(src_rows)
        self.nets.params[d] = self.nets.params[s].clone()
        self.mu[d] = self.mu[s].clone()
        self.window.copy_sets(dst, src)
        self.rho_bar[dst] = self.rho_bar[src].copy()
        self.copies += int(dst.size)
