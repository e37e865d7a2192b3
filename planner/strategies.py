"""Path-decision strategies (paper Sec. 5.3, Eq. 9) and baselines, each deciding for the whole team.

A strategy maps a :class:`~planner.decision.DecisionContext` to one move per vehicle, only
among its allowed moves; lost vehicles get 1 (f). Ties among equally good moves are broken
uniformly at random with the run's generator (``tie_break="random"``) or by the fixed order
l, f, r (``"first"``).
"""

from __future__ import annotations

import dataclasses
from typing import Literal, Protocol, get_args, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from planner.decision import DecisionContext, frame_of
from planner.estimators import OccupancyEstimator
from planner.lawnmower import SweepTour
from planner.rewards import cooperative_reward, greedy_reward
from planner.team import TeamState
from planner.uncertainty import check_eta
from planner.viability import Area

TieBreak = Literal["random", "first"]
TIE_BREAKS: tuple[TieBreak, ...] = get_args(TieBreak)
TIE_RTOL = 1e-12
"""Rewards within this relative distance of the best count as tied (same value, other rounding)."""


@runtime_checkable
class Strategy(Protocol):
    """Decides the next move of every vehicle from the decision context."""

    def decide(
        self, ctx: DecisionContext, state: TeamState, rng: np.random.Generator
    ) -> NDArray[np.int64]:
        """(n,) int64 move indices (0 l, 1 f, 2 r), allowed ones only; 1 for lost vehicles."""
        ...


def check_tie_break(tie_break: str) -> TieBreak:
    """Validate a tie-break rule name."""
    if tie_break not in TIE_BREAKS:
        raise ValueError(f"tie_break must be one of {TIE_BREAKS}, got {tie_break!r}")
    return tie_break


def choose_best(
    reward: NDArray[np.float64],
    allowed: NDArray[np.bool_],
    tie_break: TieBreak,
    rng: np.random.Generator,
) -> NDArray[np.int64]:
    """Best allowed move per row of ``reward`` (n, 3) (Eq. 9), ties broken by ``tie_break``.

    With ``"random"`` one ``rng.random((n, 3))`` draw is made every call, so the stream of
    random numbers does not depend on how many ties occurred.
    """
    r = np.where(allowed, reward, -np.inf)
    best = r.max(axis=1, keepdims=True)
    ties = allowed & (r >= best - TIE_RTOL * np.abs(best))
    if tie_break == "first":
        moves = np.argmax(ties, axis=1)
    else:
        keys = np.where(ties, rng.random(r.shape), -1.0)
        moves = np.argmax(keys, axis=1)
    return np.where(allowed.any(axis=1), moves, 1).astype(np.int64)


class GreedyStrategy:
    """Greedy estimation (Sec. 5.1): maximize ``(1 - eta) z(k, t)``."""

    def __init__(self, eta: float, tie_break: TieBreak = "random") -> None:
        self.eta = check_eta(eta)
        self.tie_break = check_tie_break(tie_break)

    def decide(
        self, ctx: DecisionContext, state: TeamState, rng: np.random.Generator
    ) -> NDArray[np.int64]:
        """Best greedy reward among allowed moves."""
        return choose_best(greedy_reward(ctx.z_k, self.eta), ctx.allowed, self.tie_break, rng)


class CooperativeStrategy:
    """Cooperative estimation (Eq. 8): ``eta**nu1 (1 - eta**nu2_hat) / nu2_hat z(k, t)``."""

    def __init__(
        self, eta: float, estimator: OccupancyEstimator, tie_break: TieBreak = "random"
    ) -> None:
        self.eta = check_eta(eta)
        self.estimator = estimator
        self.tie_break = check_tie_break(tie_break)

    def rewards(self, ctx: DecisionContext) -> NDArray[np.float64]:
        """Estimated two-step reward of each candidate, (n, 3) (Eq. 8)."""
        return estimated_rewards(ctx, self.estimator, self.eta)

    def decide(
        self, ctx: DecisionContext, state: TeamState, rng: np.random.Generator
    ) -> NDArray[np.int64]:
        """Best estimated cooperative reward among allowed moves (Eq. 9)."""
        return choose_best(self.rewards(ctx), ctx.allowed, self.tie_break, rng)


def estimated_rewards(
    ctx: DecisionContext, estimator: OccupancyEstimator, eta: float
) -> NDArray[np.float64]:
    """Eq. 8 for every candidate, (n, 3), with ``estimator``'s occupancies (at least 1)."""
    nu2 = np.maximum(estimator.predict(ctx), 1.0)
    return cooperative_reward(ctx.z_k, ctx.nu1, nu2, eta)


class RandomStrategy:
    """Baseline: a move drawn uniformly among the allowed ones."""

    def decide(
        self, ctx: DecisionContext, state: TeamState, rng: np.random.Generator
    ) -> NDArray[np.int64]:
        """Uniform random allowed move."""
        keys = np.where(ctx.allowed, rng.random(ctx.allowed.shape), -1.0)
        return np.where(ctx.allowed.any(axis=1), np.argmax(keys, axis=1), 1).astype(np.int64)


class LawnMowerStrategy:
    """Baseline: every vehicle flies the area's boustrophedon tour (:class:`SweepTour`).

    A vehicle on the tour takes the tour's next move; one off it (at the start, or after its
    state was replaced by a flown one) flies the shortest constrained path onto it. The
    strategy remembers each vehicle's place on the tour (the tour may pass a state twice), so
    one instance serves one run.
    """

    def __init__(self, area: Area) -> None:
        self.area = area
        self.tour = SweepTour(area)
        self._pos: NDArray[np.int64] | None = None

    def decide(
        self, ctx: DecisionContext, state: TeamState, rng: np.random.Generator
    ) -> NDArray[np.int64]:
        """Next tour move, or the joining move when off the tour."""
        tour, m = self.tour, self.area.margin
        length = tour.x.size
        if self._pos is None or self._pos.shape != ctx.x.shape:
            self._pos = np.full(ctx.x.shape, -1, dtype=np.int64)
        nxt = (self._pos + 1) % length
        on_next = (
            (self._pos >= 0)
            & (tour.x[nxt] == ctx.x)
            & (tour.y[nxt] == ctx.y)
            & (tour.o[nxt] == ctx.o)
        )
        ix, iy = ctx.x + m, ctx.y + m
        idx = np.where(on_next, nxt, tour.index[ix, iy, ctx.o])
        on_tour = (idx >= 0) & ctx.alive
        moves = np.where(on_tour, tour.moves[np.maximum(idx, 0)], tour.join_move[ix, iy, ctx.o])
        self._pos = np.where(on_tour, idx, -1)
        return np.where(ctx.alive, moves, 1).astype(np.int64)


class PocWeightedStrategy:
    """Any reward-based strategy with each candidate's ``z(k, t)`` weighted by its POC.

    With greedy rewards ``(1 - eta) z_k POC_k`` is the gain in POS of scanning cell ``k``,
    so the weighted strategy maximizes the expected POS increment. ``weight`` (lx, ly) >= 0 is
    the containment map (its scale does not matter: rewards are only compared).
    """

    def __init__(self, inner: Strategy, area: Area, weight: NDArray[np.float64]) -> None:
        self.inner = inner
        w = np.asarray(weight, dtype=np.float64)
        mean = float(w[w > 0].mean()) if np.any(w > 0) else 1.0
        self._padded = frame_of(area).pad_map(w / mean)

    def decide(
        self, ctx: DecisionContext, state: TeamState, rng: np.random.Generator
    ) -> NDArray[np.int64]:
        """Decide with the inner strategy from POC-weighted candidate values."""
        weighted = dataclasses.replace(ctx, z_k=ctx.z_k * self._padded[ctx.cand_flat])
        return self.inner.decide(weighted, state, rng)
