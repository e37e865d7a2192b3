"""Prop. 3 of the paper (``d_C <= d_N + 8``, Eq. 13) checked by enumeration.

Over every viable start state and every goal cell of an area, with the constrained distance
(:mod:`planner.distances`) and the turn-straight-turn paths (:mod:`planner.turn_straight_turn`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.distances import (
    UNREACHABLE,
    StateGraph,
    constrained_distances,
    d_n,
)
from planner.headings import N_HEADINGS
from planner.search_time import PROP3_SLACK
from planner.turn_straight_turn import turn_straight_turn_paths
from planner.viability import Area


@dataclass(frozen=True)
class Prop3Result:
    """Prop. 3 (``d_C <= d_N + 8``, Eq. 13) checked over every (viable start state, goal) pair.

    Start states are the viable states whose cell is a searched cell (the paper's
    ``p_u in E``) or, with ``starts="flyable"``, every viable state; goals are the searched
    cells. ``worst_excess`` is the largest ``d_C - d_N`` over pairs where the goal can be
    entered (None if none); a pair *breaks* the bound when ``d_C > d_N + 8`` or the goal cannot
    be entered at all. ``never_enterable`` lists the searched cells ``(x, y)`` that no allowed
    move from any viable state enters. ``tst_*`` describe the turn-straight-turn paths for the
    same pairs, constrained to viable states. ``seconds`` is the wall time of the ``d_C``
    enumeration, ``tst_seconds`` that of the path generator (0 when skipped).
    """

    lx: int
    ly: int
    margin: int
    starts: str
    n_viable_states: int
    n_start_states: int
    n_pairs: int
    worst_excess: int | None
    n_breaking: int
    n_unreachable_pairs: int
    never_enterable: tuple[tuple[int, int], ...]
    tst_n_found: int
    tst_worst_excess: int | None
    tst_n_breaking: int
    seconds: float
    tst_seconds: float

    @property
    def share_breaking(self) -> float:
        """Share of (start state, goal) pairs breaking Prop. 3 (unreachable ones included)."""
        return self.n_breaking / self.n_pairs if self.n_pairs else 0.0

    @property
    def holds(self) -> bool:
        """Whether Prop. 3 holds for every pair."""
        return self.n_breaking == 0


def prop3_enumeration(
    area: Area, starts: str = "area", goal_batch: int = 64, with_paths: bool = True
) -> Prop3Result:
    """Check Prop. 3 for every viable start state and every searched goal cell of ``area``.

    ``starts``: ``"area"`` (start cell in the searched area, as in the paper) or ``"flyable"``
    (also start states over the margin). Goals are processed ``goal_batch`` at a time to bound
    memory; ``with_paths=False`` skips the (slower) path-generator statistics.
    """
    if starts not in ("area", "flyable"):
        raise ValueError(f"starts must be 'area' or 'flyable', got {starts!r}")
    if goal_batch < 1:
        raise ValueError(f"goal_batch must be >= 1, got {goal_batch}")
    t0 = time.perf_counter()
    graph = StateGraph.build(area)
    m = area.margin
    sx, sy, so, s_idx = _start_states(area, graph, starts)
    goal_x, goal_y = _goal_cells(area)
    worst: int | None = None
    n_breaking = n_unreachable = 0
    tst_found = tst_breaking = 0
    tst_worst: int | None = None
    tst_seconds = 0.0
    for lo in range(0, goal_x.size, goal_batch):
        bx, by = goal_x[lo : lo + goal_batch], goal_y[lo : lo + goal_batch]
        dist = constrained_distances(graph, bx, by).reshape(bx.size, -1)[:, s_idx]
        dn = d_n(sx[s_idx][None, :], sy[s_idx][None, :], bx[:, None], by[:, None])
        reach = dist != UNREACHABLE
        n_unreachable += int((~reach).sum())
        n_breaking += int((~reach | (dist > dn + PROP3_SLACK)).sum())
        if reach.any():
            excess = int((dist - dn)[reach].max())
            worst = excess if worst is None else max(worst, excess)
        if with_paths:
            t1 = time.perf_counter()
            found, ex = _tst_excess(area, sx[s_idx], sy[s_idx], so[s_idx], bx, by, dn)
            tst_found += found
            tst_breaking += int((ex > PROP3_SLACK).sum())
            if ex.size:
                tst_worst = int(ex.max()) if tst_worst is None else max(tst_worst, int(ex.max()))
            tst_seconds += time.perf_counter() - t1
    enterable = graph.enterable_cells()[m : m + area.lx, m : m + area.ly]
    blocked = area.blocked_mask[m : m + area.lx, m : m + area.ly]
    never = tuple((int(a), int(b)) for a, b in np.argwhere(~enterable & ~blocked))
    return Prop3Result(
        lx=area.lx,
        ly=area.ly,
        margin=area.margin,
        starts=starts,
        n_viable_states=int(graph.viable.sum()),
        n_start_states=int(s_idx.size),
        n_pairs=int(s_idx.size * goal_x.size),
        worst_excess=worst,
        n_breaking=n_breaking,
        n_unreachable_pairs=n_unreachable,
        never_enterable=never,
        tst_n_found=tst_found,
        tst_worst_excess=tst_worst,
        tst_n_breaking=tst_breaking,
        seconds=time.perf_counter() - t0 - tst_seconds,
        tst_seconds=tst_seconds,
    )


def _tst_excess(
    area: Area, sx: NDArray[np.int64], sy: NDArray[np.int64], so: NDArray[np.int64],
    bx: NDArray[np.int64], by: NDArray[np.int64], dn: NDArray[np.int64],
) -> tuple[int, NDArray[np.int64]]:
    """Turn-straight-turn paths from the start states to a batch of goals: found, excess.

    Returns how many (goal, start) pairs got a viable path and, for those, the path length
    less ``d_N`` (``dn``, goals by starts).
    """
    px, py, po, qx, qy = np.broadcast_arrays(
        sx[None, :], sy[None, :], so[None, :], bx[:, None], by[:, None]
    )
    tst = turn_straight_turn_paths(px, py, po, qx, qy, area=area, keep_moves=False)
    found = tst.length != UNREACHABLE
    return int(found.sum()), tst.length[found] - dn.ravel()[found]


def _start_states(
    area: Area, graph: StateGraph, starts: str
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Every flyable state ``(x, y, o)`` (graph order) and the indices of the start states."""
    m = area.margin
    wx, wy = area.flyable_shape
    sx, sy, so = (
        a.ravel()
        for a in np.meshgrid(
            np.arange(wx) - m, np.arange(wy) - m, np.arange(N_HEADINGS), indexing="ij"
        )
    )
    start_mask = graph.viable.copy()
    if starts == "area":
        start_mask &= area.inside(sx, sy)
    return sx, sy, so, np.flatnonzero(start_mask)


def _goal_cells(area: Area) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Return the goal cells ``(x, y)``: every searched cell that is not blocked."""
    goal_x, goal_y = (
        a.ravel() for a in np.meshgrid(np.arange(area.lx), np.arange(area.ly), indexing="ij")
    )
    open_goal = area.flyable(goal_x, goal_y)  # blocked cells are never goals
    return goal_x[open_goal], goal_y[open_goal]
