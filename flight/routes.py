"""Timed waypoint routes of 45-degree turns, for tests, benchmarks and flyability checks.

No cell or planner knowledge: a route is a start point, a start heading (one of eight compass
directions, 0 = north, 1 = north-east, ... clockwise) and a sequence of turns in {-1, 0, +1}
(times 45 degrees). Each step moves one cell straight or diagonally (``sqrt(2)`` cells) and
takes ``dt_s`` seconds, as one step of the cellular planner does.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from flight.reference import TimedWaypoints

DIRS = np.array(
    [(0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1)], dtype=np.float64
)
"""(east, north) step per compass heading index 0..7 (N, NE, E, SE, S, SW, W, NW)."""


def turn_route(
    turns: NDArray[np.int64],
    cell_m: float,
    dt_s: float,
    *,
    start: tuple[float, float] = (0.0, 0.0),
    heading_index: int = 0,
    t0: float = 0.0,
    tolerance_m: float | None = None,
) -> TimedWaypoints:
    """Waypoints after each turn-then-step of ``turns`` (k,) in {-1, 0, 1}: k points.

    Waypoint ``i`` is reached at ``t0 + (i + 1) * dt_s``; tolerance defaults to 0.4 cell.
    """
    turns = np.asarray(turns, dtype=np.int64)
    if turns.ndim != 1 or np.any(np.abs(turns) > 1):
        raise ValueError(f"turns must be a 1-D array of -1, 0, 1, got {turns!r}")
    if cell_m <= 0.0 or dt_s <= 0.0:
        raise ValueError(f"cell_m and dt_s must be positive, got {cell_m}, {dt_s}")
    if not 0 <= heading_index < 8:
        raise ValueError(f"heading_index must be in 0..7, got {heading_index}")
    headings = (heading_index + np.cumsum(turns)) % 8
    steps = DIRS[headings] * cell_m
    pos = np.asarray(start, dtype=np.float64)[None, :] + np.cumsum(steps, axis=0)
    k = turns.size
    tol = 0.4 * cell_m if tolerance_m is None else tolerance_m
    return TimedWaypoints(
        position=pos,
        time=t0 + dt_s * np.arange(1, k + 1, dtype=np.float64),
        tolerance=np.full(k, float(tol)),
    )


def random_turns(n: int, rng: np.random.Generator) -> NDArray[np.int64]:
    """``n`` uniformly random turns in {-1, 0, 1} (45-degree units): (n,) int64."""
    return rng.integers(-1, 2, size=n).astype(np.int64)


def straight_line_speeds(
    waypoints: TimedWaypoints, start: tuple[float, float], t0: float
) -> NDArray[np.float64]:
    """Speed (m/s) to fly each leg as a straight line between centres on schedule: (k,)."""
    pos = np.concatenate([np.asarray(start, dtype=np.float64)[None, :], waypoints.position])
    times = np.concatenate([[t0], waypoints.time])
    return np.hypot(*np.diff(pos, axis=0).T) / np.diff(times)
