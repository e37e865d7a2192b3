"""The synchronous team step (docs/model/timing.md) as pure functions.

At step ``t`` (plan-ahead ``q``, the paper's case ``q = 1``): every vehicle decides the move out of
its queued state at ``t+q`` from the map ``z(t)`` (:func:`decide`); all fly the first queued
move to their ``t+1`` cells (:func:`advance`) and those cells are scanned (Eqs. 2-3). The
start cells are scanned at ``t = 0`` (:func:`start_search`); the first ``q`` moves are given.
The grid world (:class:`planner.simulation.GridWorld`) and the flown loop call :func:`advance`
and a scan separately; :func:`team_step` chains decide, advance and scan in one call.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.decision import DecisionContext, build_context, frame_of
from planner.estimators import Observation
from planner.headings import N_HEADINGS
from planner.strategies import Strategy
from planner.team import TeamState, queued_state
from planner.uncertainty import (
    check_eta,
    check_threshold,
    scan_cells,
    visit_counts,
)
from planner.viability import Area


@dataclass(frozen=True)
class SearchParams:
    """Settings of a grid search: area, sensor ``eta`` (0, 1], threshold ``C`` (0, 1).

    ``reset_after_visits``: training-phase rule of Sec. 8: once a cell has been visited this
    many times its ``z`` is reset to 1 and its count restarts (None: never).
    """

    area: Area
    eta: float
    C: float
    reset_after_visits: int | None = None

    def __post_init__(self) -> None:
        check_eta(self.eta)
        check_threshold(self.C)
        if self.reset_after_visits is not None and self.reset_after_visits < 1:
            raise ValueError(
                f"reset_after_visits must be >= 1 or None, got {self.reset_after_visits}"
            )


@dataclass(frozen=True)
class Loss:
    """Vehicle ``vehicle_id`` is lost at step ``step``: absent from the team from that step on.

    It is removed before the team step that reaches ``step``: it neither scans at ``step``
    nor decides or flies from then on (step 0: it is lost before the start scan).
    """

    vehicle_id: int
    step: int


@dataclass(frozen=True)
class StepInfo:
    """What happened in one team step ``t -> t+1``.

    ``ctx``/``moves``: the decision made at ``t`` (for the cells entered at ``t+q+1``);
    ``x, y, o`` (n,): the cells entered at ``t+1``; ``counts`` (lx, ly) scans at ``t+1``;
    ``rewards`` (n,): Eq. 7 reward received at ``t+1`` with the true occupancies
    (``z`` before the scan times ``(1 - eta**m) / m`` for ``m`` vehicles in the cell; 0 for
    lost vehicles and margin cells).
    """

    ctx: DecisionContext
    moves: NDArray[np.int64]
    x: NDArray[np.int64]
    y: NDArray[np.int64]
    o: NDArray[np.int64]
    counts: NDArray[np.int64]
    rewards: NDArray[np.float64]


def decide(
    state: TeamState,
    z: NDArray[np.float64],
    strategy: Strategy,
    area: Area,
    rng: np.random.Generator,
    eta: float | None = None,
) -> tuple[NDArray[np.int64], DecisionContext]:
    """Decide at step ``t`` the moves out of the queued states at ``t+q``; return moves and context.

    ``eta`` is needed only for ``q > 1`` (see :func:`planner.decision.build_context`).
    """
    return choose(build_context(state, z, area, eta), state, strategy, rng)


def choose(
    ctx: DecisionContext, state: TeamState, strategy: Strategy, rng: np.random.Generator
) -> tuple[NDArray[np.int64], DecisionContext]:
    """Let ``strategy`` decide from ``ctx``, checking its moves; return moves and context."""
    moves = np.asarray(strategy.decide(ctx, state, rng), dtype=np.int64)
    name = type(strategy).__name__
    if moves.shape != (ctx.n,):
        raise ValueError(f"strategy {name} returned moves of shape {moves.shape}, not ({ctx.n},)")
    bad = ctx.alive & ~ctx.allowed[np.arange(ctx.n), np.clip(moves, 0, 2)]
    if np.any(bad):
        raise ValueError(f"strategy {name} chose a move that is not allowed")
    return moves, ctx


def advance(state: TeamState, moves: NDArray[np.int64]) -> TeamState:
    """Fly ``planned[:, 0]`` to ``t+1`` and queue ``moves`` at the end; lost vehicles stay put."""
    x1, y1, o1 = queued_state(state, 1)
    planned = np.concatenate([state.planned[:, 1:], np.asarray(moves, np.int64)[:, None]], axis=1)
    return TeamState(x1, y1, o1, planned, state.alive.copy(), state.ids.copy())


def scan_team(
    z: NDArray[np.float64], state: TeamState, area: Area, eta: float
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
    """Scan the live vehicles' cells: new map, (lx, ly) counts and each vehicle's Eq. 7 reward."""
    inside = area.inside(state.x, state.y) & state.alive
    flat = state.x * area.ly + state.y
    counts = visit_counts(area, state.x, state.y, state.alive)
    cell = np.where(inside, flat, 0)
    m = np.maximum(counts.reshape(-1)[cell], 1)
    rewards = np.where(inside, z.reshape(-1)[cell] * (1.0 - np.power(eta, m)) / m, 0.0)
    new_z = scan_cells(z, flat[inside], eta)
    return new_z, counts, rewards


def team_step(
    state: TeamState,
    z: NDArray[np.float64],
    strategy: Strategy,
    params: SearchParams,
    rng: np.random.Generator,
) -> tuple[TeamState, NDArray[np.float64], StepInfo]:
    """One synchronous step ``t -> t+1``: decide (from ``z(t)``), move, scan the ``t+1`` cells."""
    moves, ctx = decide(state, z, strategy, params.area, rng, params.eta)
    new_state = advance(state, moves)
    new_z, counts, rewards = scan_team(z, new_state, params.area, params.eta)
    info = StepInfo(ctx, moves, new_state.x, new_state.y, new_state.o, counts, rewards)
    return new_state, new_z, info


def start_search(
    state: TeamState, z_prior: NDArray[np.float64], params: SearchParams
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Scan of the start cells at ``t = 0``: map ``z(0)`` after it and the (lx, ly) counts."""
    z, counts, _ = scan_team(z_prior, state, params.area, params.eta)
    return z, counts


def lose(state: TeamState, vehicle_ids: Iterable[int]) -> TeamState:
    """Copy of ``state`` with the given vehicles marked lost (unknown ids raise ValueError)."""
    ids = np.asarray(list(vehicle_ids), dtype=np.int64)
    unknown = np.setdiff1d(ids, state.ids)
    if unknown.size:
        raise ValueError(f"unknown vehicle id(s) {unknown.tolist()}; ids are {state.ids.tolist()}")
    out = state.copy()
    out.alive &= ~np.isin(state.ids, ids)
    return out


def replace_states(
    state: TeamState,
    x: NDArray[np.int64],
    y: NDArray[np.int64],
    o: NDArray[np.int64],
    area: Area,
) -> TeamState:
    """Put the live vehicles in the flown cells/headings, kept viable, with a flyable queue.

    A non-viable flown state is replaced by the nearest viable one (same cell, nearest
    heading; else the nearest flyable cell towards the area). Queued moves that are no longer
    allowed from the new states become the allowed move nearest to straight.
    """
    x = np.where(state.alive, np.asarray(x, dtype=np.int64), state.x)
    y = np.where(state.alive, np.asarray(y, dtype=np.int64), state.y)
    o = np.where(state.alive, np.asarray(o, dtype=np.int64) % N_HEADINGS, state.o)
    bad = np.flatnonzero(~area.is_viable(x, y, o))
    for i in bad:  # rare recovery path, not part of the hot loop
        x[i], y[i], o[i] = _nearest_viable(area, int(x[i]), int(y[i]), int(o[i]))
    out = TeamState(x, y, o, state.planned.copy(), state.alive.copy(), state.ids.copy())
    fr = frame_of(area)
    for j in range(out.plan_ahead):
        xj, yj, oj = queued_state(out, j)
        allowed = fr.allowed(xj, yj, oj)
        col = out.planned[:, j]
        ok = allowed[np.arange(out.n), col]
        fallback = np.argmax(allowed[:, [1, 0, 2]], axis=1)
        fallback = np.array([1, 0, 2])[fallback]
        out.planned[:, j] = np.where(ok, col, fallback)
    return out


def _nearest_viable(area: Area, x: int, y: int, o: int) -> tuple[int, int, int]:
    """Nearest viable state to ``(x, y, o)``: closest cell (Chebyshev), then closest heading."""
    m = area.margin
    cx = min(max(x, -m), area.lx + m - 1)
    cy = min(max(y, -m), area.ly + m - 1)
    for radius in range(max(area.flyable_shape)):
        for dx in range(-radius, radius + 1):
            for dy in range(-radius, radius + 1):
                if max(abs(dx), abs(dy)) != radius:
                    continue
                for dh in (0, 1, -1, 2, -2, 3, -3, 4):
                    h = (o + dh) % N_HEADINGS
                    if bool(area.is_viable(np.array(cx + dx), np.array(cy + dy), np.array(h))):
                        return cx + dx, cy + dy, h
    raise ValueError(f"area {area} has no viable state")


class PendingDecisions:
    """Decisions awaiting their observation, shared by the grid and the flown drivers.

    The decision of step ``t`` (its context and moves) can be learnt from once its cells have
    been entered, after step ``t + q``: :meth:`push` queues a decision and returns the one that
    is now due, or None while fewer than ``q + 1`` are queued.
    """

    def __init__(self, q: int) -> None:
        self.q = q
        self._queue: deque[tuple[DecisionContext, NDArray[np.int64]]] = deque()

    def push(
        self, ctx: DecisionContext, moves: NDArray[np.int64]
    ) -> tuple[DecisionContext, NDArray[np.int64]] | None:
        """Queue the decision just made; return the decision whose cells were just entered."""
        self._queue.append((ctx, moves))
        return self._queue.popleft() if len(self._queue) > self.q else None


def reset_visited(
    z: NDArray[np.float64], visits: NDArray[np.int64], after: int
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Training-phase rule (Sec. 8): cells visited ``after`` times get ``z = 1`` and count 0."""
    full = visits >= after
    return np.where(full, 1.0, z), np.where(full, 0, visits)


def observation(
    ctx: DecisionContext,
    moves: NDArray[np.int64],
    state: TeamState,
    rewards: NDArray[np.float64],
) -> Observation:
    """Observation of ``ctx``'s decision, now that its cells were entered (``state``).

    ``rewards``: (n,) the Eq. 7 rewards of the step that entered them (``StepInfo.rewards``).
    """
    fr = frame_of(ctx.area)
    alive = state.alive
    occ = np.bincount(fr.flat(state.x[alive], state.y[alive]), minlength=fr.size)
    own = (np.arange(3)[None, :] == moves[:, None]) & alive[:, None]
    nu2 = 1 + occ[ctx.cand_flat] - own
    return Observation(
        ctx=ctx,
        moves=moves,
        nu2_true=nu2.astype(np.int64),
        reward=np.where(alive, rewards, 0.0),
        x=state.x.copy(),
        y=state.y.copy(),
        alive=alive.copy(),
    )

