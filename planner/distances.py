"""Distances of the cellular search (paper Sec. 6): ``d_N`` (Eq. 12) and the constrained ``d_C``.

``d_N`` is the Chebyshev distance; ``d_C`` the fewest moves under the turn rule from a state
``(x, y, o)`` until the vehicle *enters* a goal cell, moving only through viable states of
area-plus-margin (docs/model/world.md, "Viability"). Found by one vectorized breadth-first
search per batch of goals, run backwards over the state graph.

Distances are counted in moves (steps). A state whose cell is the goal cell has not entered it:
it must leave and come back, so ``d_C >= 1`` always (the paper's ``p_u = p_v`` case).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import NDArray

from planner.headings import DELTAS, N_HEADINGS, TURN
from planner.viability import Area

UNREACHABLE: Final = -1
"""Distance value for a goal that cannot be entered from a state (or a state that is not viable)."""


def d_n(
    x0: NDArray[np.int64] | int,
    y0: NDArray[np.int64] | int,
    x1: NDArray[np.int64] | int,
    y1: NDArray[np.int64] | int,
) -> NDArray[np.int64]:
    """Eq. 12: unconstrained (8-neighbour) distance ``max(|dx|, |dy|)`` in steps; broadcasts."""
    return np.maximum(
        np.abs(np.asarray(x1) - np.asarray(x0)), np.abs(np.asarray(y1) - np.asarray(y0))
    ).astype(np.int64)


@dataclass(frozen=True)
class StateGraph:
    """Transitions of the viable state graph of an area, flat-indexed for vectorized search.

    State index ``s = ((x + m) * wy + (y + m)) * 8 + o`` over ``flyable_shape + (8,)``; cell
    index ``c = (x + m) * wy + (y + m)``. ``succ`` is ``(n_states, 3)`` (moves l, f, r) with
    ``succ_cell`` the cell entered; ``allowed`` marks moves from a viable state into a viable
    state (the only ones a vehicle may take).
    """

    area: Area
    viable: NDArray[np.bool_]
    succ: NDArray[np.int64]
    succ_cell: NDArray[np.int64]
    allowed: NDArray[np.bool_]

    @classmethod
    def build(cls, area: Area) -> StateGraph:
        """Enumerate every state of area-plus-margin and its three successors."""
        wx, wy = area.flyable_shape
        m = area.margin
        gx, gy, go = (
            a.ravel()
            for a in np.meshgrid(
                np.arange(wx) - m, np.arange(wy) - m, np.arange(N_HEADINGS), indexing="ij"
            )
        )
        o2 = (go[:, None] + TURN[None, :]) % N_HEADINGS
        sx = gx[:, None] + DELTAS[o2, 0]
        sy = gy[:, None] + DELTAS[o2, 1]
        viable = area.viable.ravel()
        allowed = viable[:, None] & area.is_viable(sx, sy, o2)
        ix = np.clip(sx + m, 0, wx - 1)
        iy = np.clip(sy + m, 0, wy - 1)
        succ_cell = ix * wy + iy
        succ = np.where(allowed, succ_cell * N_HEADINGS + o2, 0)
        return cls(area, viable, succ, np.where(allowed, succ_cell, -1), allowed)

    @property
    def n_states(self) -> int:
        """Number of states ``wx * wy * 8`` (viable or not)."""
        return int(self.viable.size)

    def cell_index(self, x: NDArray[np.int64], y: NDArray[np.int64]) -> NDArray[np.int64]:
        """Flat cell index of flyable-frame cells ``(x, y)``."""
        m = self.area.margin
        return (np.asarray(x) + m) * self.area.flyable_shape[1] + (np.asarray(y) + m)

    def enterable_cells(self) -> NDArray[np.bool_]:
        """``flyable_shape`` mask of cells some allowed move (viable to viable) enters."""
        entered = np.zeros(self.area.flyable_shape[0] * self.area.flyable_shape[1], dtype=bool)
        entered[self.succ_cell[self.allowed]] = True
        return entered.reshape(self.area.flyable_shape)


def constrained_distances(
    graph: StateGraph, goal_x: NDArray[np.int64], goal_y: NDArray[np.int64]
) -> NDArray[np.int64]:
    """``d_C^o`` from every state to enter each goal cell: ``(k, wx, wy, 8)`` int64, steps.

    ``goal_x, goal_y`` are ``(k,)`` flyable-frame cells. Entry ``[g, x + m, y + m, o]`` is the
    fewest allowed moves from ``(x, y, o)`` until the vehicle's cell is goal ``g``
    (``UNREACHABLE`` when no path exists or the state is not viable). All goals are searched at
    once: layer ``d + 1`` holds the states with an allowed move into layer ``d``, cost
    ``O(k * n_states * 3)`` per layer. Memory is ``k * n_states`` bytes a layer, so callers batch
    goals on big areas.
    """
    gx, gy = np.atleast_1d(np.asarray(goal_x)), np.atleast_1d(np.asarray(goal_y))
    if gx.shape != gy.shape or gx.ndim != 1:
        raise ValueError(f"goal_x and goal_y must be (k,) arrays, got {gx.shape}, {gy.shape}")
    if not np.all(graph.area.flyable(gx, gy)):
        raise ValueError("every goal cell must lie in area-plus-margin")
    goals = graph.cell_index(gx, gy)
    dist = np.full((goals.size, graph.n_states), UNREACHABLE, dtype=np.int64)
    frontier = (graph.succ_cell[None, :, :] == goals[:, None, None]).any(axis=-1)
    depth = 1
    while frontier.any():
        dist[frontier] = depth
        reached = dist != UNREACHABLE
        step_in = (frontier[:, graph.succ] & graph.allowed[None]).any(axis=-1)
        frontier = step_in & ~reached
        depth += 1
    wx, wy = graph.area.flyable_shape
    return dist.reshape(goals.size, wx, wy, N_HEADINGS)


def reachable_cells(
    area: Area, x: NDArray[np.int64], y: NDArray[np.int64], o: NDArray[np.int64]
) -> NDArray[np.bool_]:
    """``(lx, ly)`` mask of searched cells some vehicle can enter from the start states given.

    Forward search over allowed moves from every viable start ``(x, y, o)`` (each (n,)); a
    start cell counts as reached. Prop. 1 (completeness) can hold only for the cells marked.
    """
    graph = StateGraph.build(area)
    m = area.margin
    wy = area.flyable_shape[1]
    x, y, o = (np.atleast_1d(np.asarray(a, dtype=np.int64)) for a in (x, y, o))
    ok = area.is_viable(x, y, o)
    seen = np.zeros(graph.n_states, dtype=bool)
    seen[((x[ok] + m) * wy + (y[ok] + m)) * N_HEADINGS + o[ok] % N_HEADINGS] = True
    frontier = seen.copy()
    while frontier.any():
        nxt = np.zeros_like(seen)
        src = np.flatnonzero(frontier)
        nxt[graph.succ[src][graph.allowed[src]]] = True
        frontier = nxt & ~seen
        seen |= nxt
    cells = np.asarray(seen.reshape(*area.flyable_shape, N_HEADINGS).any(axis=-1))
    return np.asarray(cells[m : m + area.lx, m : m + area.ly])


def d_c(area: Area, x: int, y: int, o: int, goal_x: int, goal_y: int) -> int:
    """``d_C^o``: fewest allowed moves from state ``(x, y, o)`` to enter cell ``(goal_x, goal_y)``.

    ``UNREACHABLE`` (-1) when the goal cannot be entered; raises ValueError if the start state
    is not viable (no vehicle may be there).
    """
    if not area.is_viable(np.array(x), np.array(y), np.array(o)):
        raise ValueError(f"start state (x={x}, y={y}, o={o}) is not viable in {area}")
    graph = StateGraph.build(area)
    dist = constrained_distances(graph, np.array([goal_x]), np.array([goal_y]))
    m = area.margin
    return int(dist[0, x + m, y + m, o % N_HEADINGS])


def d_c_any_heading(dist: NDArray[np.int64], area: Area, worst: bool = True) -> NDArray[np.int64]:
    """Collapse ``d_C^o`` over start headings: ``(k, wx, wy)`` steps.

    ``worst=True`` is the paper's ``d_C(u, v) = max_o d_C^o(u, v)`` (whatever the heading, the
    goal is entered within it), over the *viable* headings of each cell; ``UNREACHABLE`` when
    some viable heading cannot enter the goal at all, or the cell has no viable heading.
    ``worst=False`` is the best heading (``min_o``), ``UNREACHABLE`` when none enters it.
    """
    viable = area.viable[None]
    if worst:
        bad = (viable & (dist == UNREACHABLE)).any(axis=-1) | ~viable.any(axis=-1)
        out = np.where(viable, dist, 0).max(axis=-1)
    else:
        big = np.iinfo(np.int64).max
        out = np.where(viable & (dist != UNREACHABLE), dist, big).min(axis=-1)
        bad = out == big
    return np.where(bad, UNREACHABLE, out)
