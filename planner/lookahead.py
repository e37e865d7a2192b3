"""Plan-ahead with ``q > 1``: the paper's stated extension (Sec. 4.2, "q-steps-ahead").

Each UAV "plans its path q steps ahead of its current location, adding a new move at each
time step". Two parts, used together by a scenario's ``plan_ahead = q``:

* the queue: :class:`~planner.team.TeamState` holds ``q`` decided moves per vehicle; each step
  flies the first and appends one new move, decided from the state at ``t+q`` with the map
  ``z(t)`` discounted by the team's known scans of ``t+1 .. t+q-1`` (``build_context``);
* the choice of that move, :class:`LookaheadStrategy`: every sequence of ``depth`` moves
  (default ``q``) out of the decision state is scored, and the first move of the best sequence
  is taken. The first cell is scored like the base strategy (greedy, or Eq. 8 with an
  occupancy estimator); each later cell ``c`` scores ``(1 - eta) z'(c) eta**r``, with ``r``
  the number of earlier visits of ``c`` in the same sequence and ``z'`` the decision's map
  (for the cooperative base, after the known scans at ``t+q`` as well). Later cells ignore
  other vehicles' future moves, which nobody knows yet.

With ``q = 1`` and ``depth = 1`` this is exactly the greedy or cooperative strategy.
"""

from __future__ import annotations

import itertools
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from planner.decision import DecisionContext, frame_of
from planner.estimators import OccupancyEstimator
from planner.headings import apply_move
from planner.rewards import greedy_reward
from planner.strategies import TieBreak, check_tie_break, choose_best, estimated_rewards
from planner.team import TeamState
from planner.uncertainty import check_eta

MAX_DEPTH = 8
"""Largest sequence length: ``3**8 = 6561`` sequences per vehicle."""


@lru_cache(maxsize=MAX_DEPTH)
def move_sequences(depth: int) -> NDArray[np.int64]:
    """All ``3**depth`` move sequences, shape ``(3**depth, depth)``, first move slowest."""
    return np.array(list(itertools.product(range(3), repeat=depth)), dtype=np.int64).reshape(
        -1, depth
    )


class LookaheadStrategy:
    """Score every ``depth``-move sequence; take the first move of the best sequence."""

    def __init__(
        self,
        eta: float,
        depth: int,
        estimator: OccupancyEstimator | None = None,
        tie_break: TieBreak = "random",
    ) -> None:
        if not 1 <= depth <= MAX_DEPTH:
            raise ValueError(f"lookahead depth must be in 1..{MAX_DEPTH}, got {depth}")
        self.eta = check_eta(eta)
        self.depth = depth
        self.estimator = estimator
        self.tie_break = check_tie_break(tie_break)

    def first_rewards(self, ctx: DecisionContext) -> NDArray[np.float64]:
        """Score of the first cell of each candidate, (n, 3): greedy or Eq. 8."""
        if self.estimator is None:
            return greedy_reward(ctx.z_k, self.eta)
        return estimated_rewards(ctx, self.estimator, self.eta)

    def sequence_values(self, ctx: DecisionContext) -> NDArray[np.float64]:
        """Best sequence value per first move, (n, 3); ``-inf`` where no allowed sequence starts."""
        first = self.first_rewards(ctx)
        if self.depth == 1:
            return np.where(ctx.allowed, first, -np.inf)
        fr = frame_of(ctx.area)
        eta = self.eta
        z_later = fr.pad_map(ctx.z_map)
        if self.estimator is not None:
            z_later = z_later * np.power(eta, ctx.occupancy)
        seq = move_sequences(self.depth)  # (S, d)
        u0 = seq[:, 0]
        cells, repeats, ok = sequence_cells(ctx, self.depth)
        value = first[:, u0]
        for j in range(1, self.depth):
            flat = cells[..., j]
            value = value + (1.0 - eta) * z_later[flat] * np.power(eta, repeats[..., j])
        value = np.where(ok, value, -np.inf)
        return best_per_first_move(value, ctx.allowed, self.depth)

    def decide(
        self, ctx: DecisionContext, state: TeamState, rng: np.random.Generator
    ) -> NDArray[np.int64]:
        """First move of the best allowed sequence."""
        values = self.sequence_values(ctx)
        allowed = ctx.allowed & np.isfinite(values)
        return choose_best(np.where(allowed, values, 0.0), allowed, self.tie_break, rng)


def sequence_cells(
    ctx: DecisionContext, depth: int
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
    """Cells every ``depth``-move sequence enters, per vehicle: flat indices, repeats, allowed.

    Returns ``cells`` (n, S, d) padded-frame indices (:func:`move_sequences` order; column
    ``j`` is entered at ``t+q+1+j``), ``repeats`` (n, S, d) earlier visits of the same cell in
    the same sequence, and ``ok`` (n, S) whether every move of the sequence is allowed.
    """
    fr = frame_of(ctx.area)
    seq = move_sequences(depth)
    n, s_count = ctx.n, seq.shape[0]
    u0 = seq[:, 0]
    x = ctx.cand_x[:, u0]
    y = ctx.cand_y[:, u0]
    o = ctx.cand_o[:, u0]
    ok = ctx.allowed[:, u0]
    cells = [ctx.cand_flat[:, u0]]
    repeats = [np.zeros((n, s_count), dtype=np.int64)]
    for j in range(1, depth):
        u = np.broadcast_to(seq[:, j], (n, s_count))
        allowed = fr.allowed(x.ravel(), y.ravel(), o.ravel()).reshape(n, s_count, 3)
        ok = ok & np.take_along_axis(allowed, u[..., None], axis=2)[..., 0]
        x, y, o = apply_move(x, y, o, u)
        flat = fr.flat(np.clip(x, -fr.pad, None), np.clip(y, -fr.pad, None))
        flat = np.clip(flat, 0, fr.size - 1)
        repeats.append(np.sum([c == flat for c in cells], axis=0, dtype=np.int64))
        cells.append(flat)
    return np.stack(cells, axis=2), np.stack(repeats, axis=2), ok


def best_per_first_move(
    value: NDArray[np.float64], allowed: NDArray[np.bool_], depth: int
) -> NDArray[np.float64]:
    """Best of the (n, S) sequence values for each first move, (n, 3); ``-inf`` where none."""
    u0 = move_sequences(depth)[:, 0]
    out = np.full((value.shape[0], 3), -np.inf)
    for k in range(3):
        out[:, k] = value[:, u0 == k].max(axis=1)
    return np.where(allowed, out, -np.inf)
