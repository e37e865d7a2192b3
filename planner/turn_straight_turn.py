"""The turn-straight-turn procedure of the proof of Prop. 3 (paper Sec. 6) as a path generator.

Turn towards the goal, fly straight, turn in: a path whose length bounds ``d_C`` from above
(:mod:`planner.distances`), optionally kept to the viable states of an area.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.distances import UNREACHABLE, d_n
from planner.headings import DELTAS, N_HEADINGS, TURN
from planner.search_time import PROP3_SLACK
from planner.viability import Area


@dataclass(frozen=True)
class TurnStraightTurnPaths:
    """Vectorized result of :func:`turn_straight_turn_paths` for ``n`` (start, goal) pairs.

    ``moves`` ``(n, max_steps)`` int64 move indices (0 l, 1 f, 2 r; -1 after arrival);
    ``length`` ``(n,)`` moves to enter the goal (``UNREACHABLE`` if not within ``max_steps``,
    or, with an area, if no candidate path stays in viable states); ``viable`` ``(n,)`` whether
    a path was found and every state on it is viable (no viability test without an area).
    """

    moves: NDArray[np.int64]
    length: NDArray[np.int64]
    viable: NDArray[np.bool_]


def _tst_one_side(
    x: NDArray[np.int64],
    y: NDArray[np.int64],
    o: NDArray[np.int64],
    gx: NDArray[np.int64],
    gy: NDArray[np.int64],
    first: int,
    max_steps: int,
    area: Area | None,
    keep_moves: bool,
) -> TurnStraightTurnPaths:
    """Turn ``first`` (+1 right, -1 left) until the goal bears within 45 degrees, then steer."""
    n = x.size
    x, y, o = x.copy(), y.copy(), o.copy()
    moves = np.full((n, max_steps if keep_moves else 0), -1, dtype=np.int64)
    length = np.full(n, UNREACHABLE, dtype=np.int64)
    viable = np.ones(n, dtype=bool)
    turning = np.ones(n, dtype=bool)  # still in the first turn
    active = np.ones(n, dtype=bool)
    for step in range(max_steps):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        xi, yi, oi = x[idx], y[idx], o[idx]
        rx, ry = gx[idx] - xi, gy[idx] - yi
        # Goal among the three target cells: take the move that enters it.
        o3 = (oi[:, None] + TURN[None, :]) % N_HEADINGS
        hits = (DELTAS[o3, 0] == rx[:, None]) & (DELTAS[o3, 1] == ry[:, None])
        hit = hits.any(axis=1)
        # Bearing of the goal relative to the heading, exactly in integers: ``ahead`` and
        # ``right`` are the forward and clockwise-lateral components (both scaled by |h|).
        hx, hy = DELTAS[oi, 0], DELTAS[oi, 1]
        ahead = rx * hx + ry * hy
        right = rx * hy - ry * hx
        straight = ahead > np.abs(right)  # |theta| < 45 degrees
        steer = np.where((right > 0) | ((right == 0) & (ahead <= 0)), 1, -1)
        turn_by = np.where(straight, 0, np.where(turning[idx], first, steer))
        u = np.where(hit, hits.argmax(axis=1), turn_by + 1)
        turning[idx] &= ~(straight | hit)
        o2 = (oi + TURN[u]) % N_HEADINGS
        x[idx], y[idx], o[idx] = xi + DELTAS[o2, 0], yi + DELTAS[o2, 1], o2
        if keep_moves:
            moves[idx, step] = u
        if area is not None:
            viable[idx] &= area.is_viable(x[idx], y[idx], o[idx])
        length[idx[hit]] = step + 1
        active[idx[hit]] = False
    return TurnStraightTurnPaths(moves, length, viable)


def turn_straight_turn_paths(
    x: NDArray[np.int64],
    y: NDArray[np.int64],
    o: NDArray[np.int64],
    goal_x: NDArray[np.int64],
    goal_y: NDArray[np.int64],
    area: Area | None = None,
    max_steps: int | None = None,
    keep_moves: bool = True,
) -> TurnStraightTurnPaths:
    """Run the turn-straight-turn procedure of Prop. 3's proof for ``n`` (state, goal) pairs.

    Our reading of the paper's box (its text, "if t > 8 turn left, else turn right", circles
    for ever around a goal inside the turning circle): at each step, if the goal is one of the
    three target cells, enter it; else if it bears less than 45 degrees off the heading, go
    straight; else turn. The first turn keeps one side until the goal bears within 45
    degrees; later turns steer toward the goal (right at exactly 180 degrees). Like Dubins'
    word choice, both first sides are tried and the shorter path is kept (right on a tie).
    With an ``area``, a path through a non-viable state is rejected, so the result is a legal
    plan inside area-plus-margin or ``UNREACHABLE``. In open space the length never exceeds
    ``d_N + 8`` (checked by enumeration in the tests and ``benchmarks/prop3_enumeration.py``).
    ``keep_moves=False`` leaves ``moves`` empty ``(n, 0)`` to save memory on big enumerations.
    """
    arrays = np.broadcast_arrays(
        *(np.atleast_1d(np.asarray(a, dtype=np.int64)) for a in (x, y, o, goal_x, goal_y))
    )
    xs, ys, os_, gx, gy = (a.ravel() for a in arrays)
    if max_steps is None:
        far = int(d_n(xs, ys, gx, gy).max(initial=0))
        max_steps = far + 3 * PROP3_SLACK
    sides = [
        _tst_one_side(xs, ys, os_ % N_HEADINGS, gx, gy, s, max_steps, area, keep_moves)
        for s in (1, -1)
    ]
    big = np.iinfo(np.int64).max
    keys = [np.where((p.length != UNREACHABLE) & p.viable, p.length, big) for p in sides]
    take_left = keys[1] < keys[0]
    moves = np.where(take_left[:, None], sides[1].moves, sides[0].moves)
    best = np.minimum(keys[0], keys[1])
    length = np.where(best == big, UNREACHABLE, best)
    viable = np.where(take_left, sides[1].viable, sides[0].viable)
    return TurnStraightTurnPaths(moves, length, viable & (length != UNREACHABLE))


def turn_straight_turn(
    x: int, y: int, o: int, goal_x: int, goal_y: int, area: Area | None = None
) -> NDArray[np.int64] | None:
    """Move sequence (0 l, 1 f, 2 r) of the turn-straight-turn path from ``(x, y, o)``.

    The last move enters ``(goal_x, goal_y)``. ``None`` when, with an ``area``, neither first
    side gives a path through viable states only. See :func:`turn_straight_turn_paths`.
    """
    paths = turn_straight_turn_paths(
        np.array([x]), np.array([y]), np.array([o]), np.array([goal_x]), np.array([goal_y]), area
    )
    n = int(paths.length[0])
    return None if n == UNREACHABLE else paths.moves[0, :n].copy()
