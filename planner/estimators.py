"""Occupancy estimators: predict ``nu_k(t+2)`` for each candidate cell (paper Sec. 5.2).

The cooperative strategy reads ``nu2_hat`` from any :class:`OccupancyEstimator`; learned
predictors (CL/DL/OCL) implement the same protocol and are trained through ``learn``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol, get_args, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from planner.decision import DecisionContext, frame_of

LearningMode = Literal["cl", "dl", "ocl"]
LEARNING_MODES: tuple[LearningMode, ...] = get_args(LearningMode)
"""How learned predictors share their networks (Sec. 7): centralized, decentralized, opportunistic.

Here rather than in ``planner.learning`` so that reading a scenario does not import torch."""


@dataclass(frozen=True)
class Observation:
    """What the team observes at ``t+q+1`` about the decision made at step ``t`` (``t+2`` for q=1).

    ``ctx``: the context of that decision; ``moves`` (n,) int64 moves chosen;
    ``nu2_true`` (n, 3) int64: 1 + other live vehicles in candidate ``k`` when it was entered
    (what ``nu2`` would have been had the vehicle gone to ``k``); ``reward`` (n,) float64:
    Eq. 7 with the true ``nu2`` for the chosen cell (0 for lost vehicles and margin cells);
    ``x, y`` (n,) int64 cells then; ``alive`` (n,) bool; ``links`` (n, n) bool
    ``[sender, receiver]`` messages that got through at ``t+q+1`` (None: perfect communication).
    """

    ctx: DecisionContext
    moves: NDArray[np.int64]
    nu2_true: NDArray[np.int64]
    reward: NDArray[np.float64]
    x: NDArray[np.int64]
    y: NDArray[np.int64]
    alive: NDArray[np.bool_]
    links: NDArray[np.bool_] | None = None


@runtime_checkable
class OccupancyEstimator(Protocol):
    """Predicts ``nu2_hat`` (n, 3) >= 1, including the vehicle itself, and may learn online."""

    def predict(self, ctx: DecisionContext) -> NDArray[np.float64]:
        """Predicted occupancy of each candidate cell when entered, (n, 3), each >= 1."""
        ...

    def learn(self, obs: Observation, rng: np.random.Generator) -> None:
        """Learn from one delivered observation (no-op for non-learned estimators)."""
        ...


class AloneEstimator:
    """``nu2 = 1``: assume no other vehicle enters the cell at the same time."""

    def predict(self, ctx: DecisionContext) -> NDArray[np.float64]:
        """Ones, (n, 3)."""
        return np.ones(ctx.allowed.shape, dtype=np.float64)

    def learn(self, obs: Observation, rng: np.random.Generator) -> None:
        """Nothing to learn."""


class UniformCompetitorEstimator:
    """``nu2 = 1 + sum`` over other live vehicles of the chance each picks ``k``.

    Each competitor is assumed to pick uniformly among its allowed moves.

    Computed for the whole team with one weighted ``np.bincount``: every live vehicle adds
    ``1 / (its number of allowed moves)`` to each of its allowed candidate cells; each
    vehicle's own share is subtracted again.
    """

    def predict(self, ctx: DecisionContext) -> NDArray[np.float64]:
        """Return the expected occupancy of each candidate cell, (n, 3), >= 1."""
        if ctx.others_share is not None:  # each vehicle's own picture of the others
            return np.asarray(1.0 + ctx.others_share)
        allowed = ctx.allowed
        n_allowed = allowed.sum(axis=1, keepdims=True)
        share = np.where(allowed, 1.0 / np.maximum(n_allowed, 1), 0.0)
        expected = np.bincount(
            ctx.cand_flat[allowed], weights=share[allowed], minlength=frame_of(ctx.area).size
        )
        return np.asarray(1.0 + np.maximum(expected[ctx.cand_flat] - share, 0.0))

    def learn(self, obs: Observation, rng: np.random.Generator) -> None:
        """Nothing to learn."""
