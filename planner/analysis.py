"""Performance analysis of the cellular search (paper Sec. 6): search-time bounds and distances.

* Eq. 11, the strategy-independent lower bound on the search time, and Eq. 18, the upper bound
  of Prop. 4, both as whole steps computed exactly in integers (Eq. 18 is astronomically large:
  about 1.98e34 for the paper's setting, and beyond any float for big areas).
* ``d_N`` (Eq. 12, Chebyshev) and the constrained distance ``d_C``: the fewest moves under the
  turn rule from a state ``(x, y, o)`` until the vehicle *enters* a goal cell, moving only
  through viable states of area-plus-margin (docs/model/world.md, "Viability"). Found by one
  vectorized breadth-first search per batch of goals, run backwards over the state graph.
* The turn-straight-turn procedure of the proof of Prop. 3 as a path generator, and Prop. 3
  (``d_C <= d_N + 8``, Eq. 13) checked by enumeration over every viable start state and every
  goal cell of an area.

Distances are counted in moves (steps). A state whose cell is the goal cell has not entered it:
it must leave and come back, so ``d_C >= 1`` always (the paper's ``p_u = p_v`` case).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from fractions import Fraction
from typing import Final

import numpy as np
from numpy.typing import NDArray

from planner.headings import DELTAS, N_HEADINGS, TURN
from planner.viability import Area

LAMBDA: Final = math.ceil(40 / 3)
"""``lambda = ceil(40/3) = 14`` of Prop. 4 (Eq. 18)."""

PROP3_SLACK: Final = 8
"""The ``+ 8`` of Prop. 3 (Eq. 13): the most extra moves the turn rule is claimed to cost."""

UNREACHABLE: Final = -1
"""Distance value for a goal that cannot be entered from a state (or a state that is not viable)."""


# --------------------------------------------------------------------------------------------
# Bounds (Eqs. 11 and 18)
# --------------------------------------------------------------------------------------------


def _check_sensor(eta: float, C: float) -> None:
    if not 0.0 < eta < 1.0:
        raise ValueError(
            f"eta must be in (0, 1) for a finite search time, got {eta!r} "
            "(eta = 1 means a scan never lowers uncertainty)"
        )
    if not 0.0 < C < 1.0:
        raise ValueError(f"C must be in (0, 1), got {C!r}")


def scans_to_full_search(eta: float, C: float, z0: float = 1.0) -> int:
    """Fewest scans ``m`` with ``z0 * eta**m <= C`` (``T_c = ceil(log_eta C)`` for ``z0 = 1``).

    Exact at integer logarithms: the values are taken as the decimals they print as (``0.1``
    is 1/10) and compared in rational arithmetic, so ``eta = 0.5, C = 0.25`` gives 2 and
    ``eta = 0.1, C = 0.001`` gives 3, where a float ``log`` or power can be one off.
    "Fully searched" is ``z <= C`` (docs/model/world.md, "Uncertainty map").
    """
    _check_sensor(eta, C)
    if not C <= z0 <= 1.0:
        raise ValueError(f"initial uncertainty z0 must be in [C, 1] = [{C}, 1], got {z0!r}")
    e, c, z = (Fraction(repr(float(v))) for v in (eta, C, z0))
    if z <= c:
        return 0
    m = max(1, math.ceil(math.log(C / z0) / math.log(eta)) - 1)
    while m > 1 and z * e ** (m - 1) <= c:
        m -= 1
    while z * e**m > c:
        m += 1
    return m


def _check_team(n_vehicles: int) -> None:
    if isinstance(n_vehicles, bool) or not isinstance(n_vehicles, int | np.integer):
        raise TypeError(f"n_vehicles must be an int, got {n_vehicles!r}")
    if n_vehicles < 1:
        raise ValueError(f"n_vehicles must be >= 1, got {n_vehicles}")


def _ceil_div(num: int, den: int) -> int:
    return -(-num // den)


def lower_bound_steps(
    area: Area,
    n_vehicles: int,
    eta: float,
    C: float,
    prior: NDArray[np.float64] | int | None = None,
) -> int:
    """Eq. 11: ``t_s >= (A - I) / N * ceil(log_eta C)``, rounded up to whole steps.

    ``prior`` is either ``I``, the count of cells of no interest (start at ``C``, need no
    scan), or an ``(lx, ly)`` map of start values in ``[C, 1]``; ``None`` means ``I = 0``.
    With a map, each cell needs ``scans_to_full_search(eta, C, z0)`` scans, which is Eq. 11's
    ``T_c`` for cells at 1 and 0 for cells at ``C``; for values in between (not covered by the
    paper) this keeps the bound valid. Rounding: the search time is a whole number of steps,
    so the bound is ``ceil(total scans / N)``; for the paper's setting (400 cells, N = 15,
    ``T_c = 6``) the quotient is exactly 160, so the golden value does not depend on it.
    """
    _check_team(n_vehicles)
    t_c = scans_to_full_search(eta, C)
    if prior is None:
        scans = area.n_cells * t_c
    elif isinstance(prior, int | np.integer) and not isinstance(prior, bool):
        if not 0 <= prior <= area.n_cells:
            raise ValueError(
                f"no-interest cell count I must be in [0, {area.n_cells}], got {prior}"
            )
        scans = (area.n_cells - int(prior)) * t_c
    else:
        z0 = np.asarray(prior, dtype=np.float64)
        if z0.shape != (area.lx, area.ly):
            raise ValueError(
                f"prior map must have shape (lx, ly) = {(area.lx, area.ly)}, got {z0.shape}"
            )
        if not np.all((z0 >= C) & (z0 <= 1.0)):
            raise ValueError(f"prior map values must lie in [C, 1] = [{C}, 1]")
        values, counts = np.unique(z0, return_counts=True)
        scans = sum(
            int(n) * scans_to_full_search(eta, C, float(v))
            for v, n in zip(values, counts, strict=True)
        )
    return _ceil_div(scans, int(n_vehicles))


def upper_bound_steps(area: Area, n_vehicles: int, eta: float, C: float) -> int:
    """Eq. 18 (Prop. 4): ``t_s <= A * lambda**(L+8) / N * ceil(log_eta C)``, whole steps.

    ``lambda = ceil(40/3) = 14``, ``L = max(lx, ly)``, ``A = lx * ly`` (all cells, as in the
    paper). Computed exactly with Python integers, so it never overflows; rounded up.
    ``float()`` of it gives 1.9756e+34 for the paper's setting (20 x 20, N = 15).
    """
    _check_team(n_vehicles)
    t_c = scans_to_full_search(eta, C)
    big_l = max(area.lx, area.ly)
    return _ceil_div(area.n_cells * LAMBDA ** (big_l + PROP3_SLACK) * t_c, int(n_vehicles))


def search_time_bounds(
    area: Area,
    n_vehicles: int,
    eta: float,
    C: float,
    prior: NDArray[np.float64] | int | None = None,
) -> dict[str, int]:
    """Eqs. 11 and 18 for a scenario as ``{"lower_bound_steps", "upper_bound_steps"}`` (steps).

    ``prior`` as in :func:`lower_bound_steps` (count ``I`` or ``(lx, ly)`` start-value map).
    Both values are exact Python ints (the upper one may have hundreds of digits).
    """
    return {
        "lower_bound_steps": lower_bound_steps(area, n_vehicles, eta, C, prior),
        "upper_bound_steps": upper_bound_steps(area, n_vehicles, eta, C),
    }


def scans_to_certainty(z0: NDArray[np.float64], eta: float, level: float) -> int | None:
    """Fewest scans after which certainty ``1 - Z / Z(z0)`` can reach ``level`` (a fraction).

    Each scan multiplies one cell's ``z`` by ``eta``, removing ``(1 - eta) z``; since a cell's
    successive gains shrink, scanning the cell of largest ``z`` each time is optimal, so the
    count is the length of the shortest prefix of all cells' gains ``(1 - eta) z0 eta**k``,
    sorted largest first, whose sum reaches ``level * Z0``. Any strategy needs at least that
    many scans of searched cells. None when ``eta = 1`` (no scan removes anything).
    """
    z = np.asarray(z0, dtype=np.float64).ravel()
    total = float(z.sum())
    if eta >= 1.0 or total <= 0.0:
        return None if level > 0 else 0
    need = level * total * (1.0 - 1e-12)  # the map's own rounding at an exact boundary
    k = np.arange(1, max(2, math.ceil(math.log(1e-15) / math.log(eta))) + 1)
    remaining = z[:, None] * np.power(eta, k)[None, :]
    gains = np.sort(np.concatenate([z[:, None] - remaining[:, :1],
                                    remaining[:, :-1] - remaining[:, 1:]], axis=1).ravel())[::-1]
    reached = np.flatnonzero(np.cumsum(gains) >= need)
    return int(reached[0]) + 1 if reached.size else None


def scan_bound_steps(
    z0: NDArray[np.float64], eta: float, level: float, live: NDArray[np.int64]
) -> int | None:
    """First step ``t`` by which the team could have made :func:`scans_to_certainty` scans.

    ``live`` (steps + 1,): vehicles alive at each step ``0 .. steps`` (the start scan at 0
    included), each scanning at most one cell per step. None if the count is not reachable.
    """
    need = scans_to_certainty(z0, eta, level)
    if need is None:
        return None
    capacity = np.cumsum(np.asarray(live, dtype=np.int64))
    reached = np.flatnonzero(capacity >= need)
    return int(reached[0]) if reached.size else None


# --------------------------------------------------------------------------------------------
# Distances (Eq. 12 and the constrained distance of Prop. 3)
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# Turn-straight-turn procedure (proof of Prop. 3)
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# Prop. 3 by enumeration
# --------------------------------------------------------------------------------------------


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
    s_idx = np.flatnonzero(start_mask)
    goal_x, goal_y = (
        a.ravel() for a in np.meshgrid(np.arange(area.lx), np.arange(area.ly), indexing="ij")
    )
    open_goal = area.flyable(goal_x, goal_y)  # blocked cells are never goals
    goal_x, goal_y = goal_x[open_goal], goal_y[open_goal]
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
            px, py, po, qx, qy = np.broadcast_arrays(
                sx[s_idx][None, :],
                sy[s_idx][None, :],
                so[s_idx][None, :],
                bx[:, None],
                by[:, None],
            )
            tst = turn_straight_turn_paths(px, py, po, qx, qy, area=area, keep_moves=False)
            found = tst.length != UNREACHABLE
            tst_found += int(found.sum())
            ex = tst.length[found] - dn.ravel()[found]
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
