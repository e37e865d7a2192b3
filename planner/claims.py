"""Claims look-ahead: a simultaneous depth-``d`` look-ahead that best-responds to others' claims.

Why: greedy and the q-step look-ahead let vehicles that see the same cells chase the same
ones (vehicles in one state score sequences identically and stay together), and the marginal
value of a cell another vehicle will scan first is only ``eta`` times its face value.

What each vehicle uses is what the paper lets it share, in one exchange per step: the map
``z(t)`` and every vehicle's state at ``t+1`` (its already decided move). From that common
knowledge every vehicle computes the same two rounds for the whole team, then flies its own move:

1. *claims*: every vehicle's best ``d``-move sequence on the map ``z'`` = ``z(t)`` after the
   known scans at ``t+1``, each cell scored ``(1 - eta) z'(c) eta**r`` (``r`` = earlier visits
   of ``c`` in the same sequence), as :class:`~planner.lookahead.LookaheadStrategy` does;
2. *best response*: vehicles are ranked by the value of their claim (higher first; equal
   values in a random order drawn from the run's generator, which breaks the symmetry of
   vehicles in one state); each vehicle scores its sequences again with every cell discounted by
   ``eta**k``, ``k`` the number of claims of higher-ranked vehicles on that cell, and takes the
   first move of its best sequence: its own claim's first move when that is among the best
   (so others' picture of it stays right), otherwise ties broken by ``tie_break``.

The claims are the paper's information only, so no further exchange is needed; the higher
ranked vehicles' moves may still differ from their claims (they best-respond too), which is
what separates this from :class:`SequentialStrategy`, the centralised reference in which each
vehicle, in id order, sees the sequences actually chosen by those before it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from planner.decision import DecisionContext, frame_of
from planner.lookahead import MAX_DEPTH, best_per_first_move, move_sequences, sequence_cells
from planner.strategies import TIE_RTOL, TieBreak, check_tie_break, choose_best
from planner.team import TeamState
from planner.uncertainty import check_eta


class _SequenceScores:
    """Per-vehicle sequences of one decision: cells, in-sequence repeats, allowed, the map."""

    def __init__(self, ctx: DecisionContext, eta: float, depth: int) -> None:
        fr = frame_of(ctx.area)
        self.size = fr.size
        self.eta = eta
        self.z = fr.pad_map(ctx.z_map) * np.power(eta, ctx.occupancy)  # after the t+q scans
        self.cells, self.repeats, self.ok = sequence_cells(ctx, depth)
        self.ok &= ctx.alive[:, None]

    def values(self, claimed: NDArray[np.int64] | None) -> NDArray[np.float64]:
        """(n, S) sequence values, ``claimed`` (n, size) scans discounted; ``-inf`` if barred."""
        exponent = self.repeats
        if claimed is not None:
            rows = np.arange(self.cells.shape[0])[:, None, None]
            exponent = exponent + claimed[rows, self.cells]
        gain = (1.0 - self.eta) * self.z[self.cells] * np.power(self.eta, exponent)
        return np.where(self.ok, gain.sum(axis=2), -np.inf)

    def vehicle_values(self, i: int, claimed: NDArray[np.int64]) -> NDArray[np.float64]:
        """(S,) values of vehicle ``i``'s sequences with ``claimed`` (size,) scans discounted."""
        cells = self.cells[i]
        exponent = self.repeats[i] + claimed[cells]
        gain = (1.0 - self.eta) * self.z[cells] * np.power(self.eta, exponent)
        return np.where(self.ok[i], gain.sum(axis=1), -np.inf)

    def counts(self, cells: NDArray[np.int64]) -> NDArray[np.int64]:
        """(m, size) visits of each cell by each of ``m`` sequences' cells (m, d)."""
        out = np.zeros((cells.shape[0], self.size), dtype=np.int64)
        np.add.at(out, (np.arange(cells.shape[0])[:, None], cells), 1)
        return out


def _best_sequence(value: NDArray[np.float64], rng: np.random.Generator) -> NDArray[np.int64]:
    """Index of the best sequence per row of (n, S) ``value``, ties at random (one draw)."""
    best = value.max(axis=1, keepdims=True)
    ties = np.isfinite(value) & (value >= best - TIE_RTOL * np.abs(best))
    return np.argmax(np.where(ties, rng.random(value.shape), -1.0), axis=1)


class _DepthStrategy:
    """Settings shared by the depth-``d`` look-aheads: sensor ``eta``, depth, tie-break rule."""

    def __init__(self, eta: float, depth: int = 3, tie_break: TieBreak = "random") -> None:
        if not 1 <= depth <= MAX_DEPTH:
            raise ValueError(f"{type(self).__name__} depth must be in 1..{MAX_DEPTH}, got {depth}")
        self.eta = check_eta(eta)
        self.depth = depth
        self.tie_break = check_tie_break(tie_break)


class ClaimsStrategy(_DepthStrategy):
    """Depth-``d`` look-ahead best-responding to the claims of higher-ranked vehicles."""

    def decide(
        self, ctx: DecisionContext, state: TeamState, rng: np.random.Generator
    ) -> NDArray[np.int64]:
        """Claims, ranking, best response: one move per vehicle (1 for lost vehicles)."""
        scores = _SequenceScores(ctx, self.eta, self.depth)
        value0 = scores.values(None)
        claim = _best_sequence(value0, rng)
        n = ctx.n
        claim_value = np.where(ctx.alive, value0[np.arange(n), claim], -np.inf)
        order = np.lexsort((rng.random(n), -claim_value))  # best claim first
        claim_cells = scores.cells[np.arange(n), claim]
        per_rank = scores.counts(claim_cells[order]) * ctx.alive[order][:, None]
        before = np.cumsum(per_rank, axis=0) - per_rank  # claims of higher-ranked vehicles
        claimed = np.empty_like(before)
        claimed[order] = before
        value = best_per_first_move(scores.values(claimed), ctx.allowed, self.depth)
        allowed = ctx.allowed & np.isfinite(value)
        moves = choose_best(np.where(allowed, value, 0.0), allowed, self.tie_break, rng)
        own = move_sequences(self.depth)[claim, 0]  # a vehicle keeps its claim when still best
        best = np.where(allowed, value, -np.inf).max(axis=1)
        mine = value[np.arange(n), own]
        keep = allowed[np.arange(n), own] & (mine >= best - TIE_RTOL * np.abs(best))
        return np.where(ctx.alive, np.where(keep, own, moves), 1).astype(np.int64)


class SequentialStrategy(_DepthStrategy):
    """Centralised reference: in id order, each vehicle best-responds to the choices before it.

    Not a decentralised strategy: vehicle ``i`` needs the sequences vehicles ``0 .. i-1`` chose
    at this step, i.e. ``n - 1`` exchanges per step. Labelled as a reference in the benchmark.
    """

    def decide(
        self, ctx: DecisionContext, state: TeamState, rng: np.random.Generator
    ) -> NDArray[np.int64]:
        """Vehicles in id order, each taking its best sequence given the earlier ones'."""
        scores = _SequenceScores(ctx, self.eta, self.depth)
        n = ctx.n
        u0 = move_sequences(self.depth)[:, 0]
        claimed = np.zeros(scores.size, dtype=np.int64)
        moves = np.ones(n, dtype=np.int64)
        for i in np.argsort(state.ids, kind="stable"):  # one vehicle after another, by design
            if not ctx.alive[i]:
                continue
            value = scores.vehicle_values(int(i), claimed)
            first = best_per_first_move(value[None, :], ctx.allowed[i : i + 1], self.depth)
            allowed = ctx.allowed[i : i + 1] & np.isfinite(first)
            move = int(choose_best(np.where(allowed, first, 0.0), allowed, self.tie_break, rng)[0])
            pick = value.copy()
            pick[u0 != move] = -np.inf
            seq = _best_sequence(pick[None, :], rng)[0]
            claimed = claimed + scores.counts(scores.cells[i, seq][None, :])[0]
            moves[i] = move
        return moves
