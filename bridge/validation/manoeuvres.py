"""The worst manoeuvre sequences the planner can order, as routes of viable cell states.

``validate --fly`` flies these to bound what a mission will do
(:mod:`bridge.validation.flown_routes`). Every route is a sequence of planner moves (turn
-1/0/+1, then one cell, paper Sec. 4.2) that stays in the viable set of its area, so the planner
could order each of them:

- *edge routes*: from the area's middle in each of the 8 headings, straight on while that
  stays viable, else the turn of one sense, else the other: each run ends in the latest,
  tightest turn at an edge (reached straight or after a diagonal run), then follows the
  outermost viable cells round the corners of the margin, where references meet the keep-in
  box, at every heading relative to the wind;
- *reversal routes*: the search's back and forth, straight to an edge then a 180-degree turn
  as late as allowed (or one cell early), from the middle at each heading in both senses;
- *approach routes*: a diagonal run to an edge, a 45-degree turn onto a straight heading,
  ``0..2`` straight cells, then a 180-degree reversal at once, in both senses: the speed
  drops from ``sqrt(2) V`` to ``V`` just before the tightest turns, in the margin column;
- *open routes*: :data:`WORST_TURNS` (a full circle, reversals, straight/diagonal switches)
  started at each of the 8 headings, in open air;
- *start routes*: reversal routes from the team's own start states, the start transient
  (trimmed in still air, the wind switched on) carried into the first turn at an edge;
- *random walks*: seeded uniform walks over the allowed moves, the planner's mix of both.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.headings import N_HEADINGS, apply_move
from planner.viability import Area

WORST_TURNS = np.array(
    [0, 1, 0, 0, 0]            # straight, then a long diagonal run (speed up to sqrt(2) V)
    + [1] * 8                  # a full circle of 45-degree turns, one per cell
    + [-1, 1] * 4              # reversals: the bank swings from one limit to the other
    + [-1, -1, 0, 1, 0, -1]    # straight/diagonal switches
    + [0, 0],
    dtype=np.int64,
)
"""Turns (-1 left, 0 straight, +1 right, 45 degrees each) of the open route."""

EDGE_AREA_MAX = 8
"""Edge routes fly on the scenario's area when neither side exceeds this many cells, else on
an area of this size with the same margin (corners do not depend on how far apart they are;
keep-out zones are then not flown)."""

OPEN_SIDE = 64
"""Side (cells) of the open area the open routes fly in, far from every edge."""


@dataclass(frozen=True)
class Manoeuvre:
    """A route of planner states: ``x, y, o`` (k+1,) int64 cells and headings, start first.

    ``layer``: the altitude layer it is flown in (a start route's vehicle's own).
    """

    name: str
    family: str
    x: NDArray[np.int64]
    y: NDArray[np.int64]
    o: NDArray[np.int64]
    layer: int = 0

    @property
    def steps(self) -> int:
        """Number of moves (scheduled visits) of the route."""
        return int(self.x.size - 1)


def _route(name: str, family: str, states: list[tuple[int, int, int]]) -> Manoeuvre:
    """Pack ``states`` ``(x, y, o)`` into a :class:`Manoeuvre`."""
    x, y, o = (np.array(v, dtype=np.int64) for v in zip(*states, strict=True))
    return Manoeuvre(name, family, x, y, o)


def _move(state: tuple[int, int, int], u: int) -> tuple[int, int, int]:
    """State after move index ``u`` (0 l, 1 f, 2 r) from ``state`` ``(x, y, o)``."""
    x, y, o = apply_move(*(np.array(v, dtype=np.int64) for v in (*state, u)))
    return int(x), int(y), int(o)


def _allowed(area: Area, x: int, y: int, o: int) -> NDArray[np.bool_]:
    """(3,) moves l, f, r from ``(x, y, o)`` that lead into a viable state."""
    return area.allowed_moves(np.array([x]), np.array([y]), np.array([o]))[0]


def edge_route(
    area: Area, start: tuple[int, int, int], sense: int, steps: int, name: str
) -> Manoeuvre:
    """Straight on from ``start`` ``(x, y, o)`` while that stays viable, else turn ``sense``.

    ``sense``: +1 prefers right turns, -1 left; the other turn is taken when it alone is
    allowed. ``steps`` moves.
    """
    states = [start]
    prefer = [1, 1 + sense, 1 - sense]  # move indices: straight, preferred turn, the other
    for _ in range(steps):
        ok = _allowed(area, *states[-1])
        states.append(_move(states[-1], next(m for m in prefer if ok[m])))
    return _route(f"{name}-{'right' if sense > 0 else 'left'}", "edge", states)


def reversal_route(
    area: Area, start: tuple[int, int, int], sense: int, steps: int, name: str, early: int = 0,
    now: bool = False,
) -> Manoeuvre:
    """Sweeps from ``start``: straight on to an edge, then a 180-degree turn of ``sense``.

    The turn starts when ``early + 1`` more straight moves would no longer be allowed (0: the
    latest, tightest turn) and keeps turning ``sense`` (+1 right) while allowed, straight
    or the other way when not, until the heading is reversed; then straight on again: the
    back-and-forth of a search. ``now``: the first reversal begins at the first move.
    ``steps`` moves.
    """
    states = [start]
    prefer = [1 + sense, 1, 1 - sense]  # move indices while turning
    turned: int | None = None  # 45-degree turns of ``sense`` so far in a reversal, or None
    for k in range(steps):
        ok = _allowed(area, *states[-1])
        if (turned is None and not (now and k == 0) and ok[1]
                and _straight_room(area, _move(states[-1], 1), early)):
            states.append(_move(states[-1], 1))
            continue
        u = next(m for m in prefer if ok[m])
        turned = (turned or 0) + (u - 1) * sense
        states.append(_move(states[-1], u))
        if turned >= 4:
            turned = None
    return _route(f"{name}-{'right' if sense > 0 else 'left'}", "reversal", states)


def approach_route(
    area: Area, start: tuple[int, int, int], turn: int, straights: int, sense: int, name: str,
    after: int = 8,
) -> Manoeuvre | None:
    """Diagonal run from ``start``, turn ``turn`` (+1 right), ``straights`` cells, reversal.

    The diagonal run is the longest for which the turn and the straight cells stay allowed,
    so the reversal (of ``sense``, begun at once, then :func:`reversal_route`'s back and
    forth for ``after`` moves) comes as close to the edge as the planner may bring it.
    None when ``start`` is not diagonal or no such route exists.
    """
    if start[2] % 2 == 0:
        return None
    best: list[tuple[int, int, int]] | None = None
    run = [start]
    for _ in range(MAX_ROUTE):
        cand = _turn_then_straight(area, run, turn, straights)
        if cand is not None:
            best = cand
        if not _allowed(area, *run[-1])[1]:
            break
        run.append(_move(run[-1], 1))
    if best is None:
        return None
    rest = reversal_route(area, best[-1], sense, after, name, now=True)
    states = best + list(zip(rest.x[1:].tolist(), rest.y[1:].tolist(), rest.o[1:].tolist(),
                             strict=True))
    turn_name = "right" if turn > 0 else "left"
    return _route(f"{rest.name}-{turn_name}{straights}", "approach", states)


def _turn_then_straight(
    area: Area, run: list[tuple[int, int, int]], turn: int, straights: int
) -> list[tuple[int, int, int]] | None:
    """``run`` then a turn ``turn`` and ``straights`` straight moves, None if not all allowed."""
    states = list(run)
    moves = [1 + turn] + [1] * straights
    for u in moves:
        if not _allowed(area, *states[-1])[u]:
            return None
        states.append(_move(states[-1], u))
    return states


def approach_routes(area: Area) -> list[Manoeuvre]:
    """:func:`approach_route` from ``area``'s middle at each diagonal heading, every variant."""
    x, y = area.lx // 2, area.ly // 2
    out = []
    for o in range(1, N_HEADINGS, 2):
        if not area.is_viable(np.array(x), np.array(y), np.array(o)):
            continue
        for turn in (1, -1):
            for straights in (0, 1, 2):
                for sense in (1, -1):
                    r = approach_route(area, (x, y, o), turn, straights, sense,
                                       f"approach-h{o}")
                    if r is not None:
                        out.append(r)
    return out


def _straight_room(area: Area, state: tuple[int, int, int], moves: int) -> bool:
    """Whether ``moves`` straight moves from ``state`` stay allowed."""
    for _ in range(moves):
        if not _allowed(area, *state)[1]:
            return False
        state = _move(state, 1)
    return True


def open_route(area: Area, o: int, turns: NDArray[np.int64] = WORST_TURNS) -> Manoeuvre:
    """Fly ``turns`` (-1, 0, +1 each) from the middle of ``area`` at heading ``o``."""
    states = [(area.lx // 2, area.ly // 2, o)]
    for t in turns:
        states.append(_move(states[-1], int(t) + 1))
    route = _route(f"open-h{o}", "open", states)
    if not area.is_viable(route.x, route.y, route.o).all():
        raise ValueError(f"{route.name}: leaves the viable set of a {area.lx} x {area.ly} area")
    return route


def random_walk(area: Area, o: int, steps: int, rng: np.random.Generator, k: int) -> Manoeuvre:
    """Walk ``steps`` uniformly random allowed moves from ``area``'s middle at heading ``o``."""
    states = [(area.lx // 2, area.ly // 2, o)]
    for _ in range(steps):
        states.append(_move(states[-1], int(rng.choice(np.flatnonzero(
            _allowed(area, *states[-1]))))))
    return _route(f"walk-{k}", "walk", states)


def edge_area(area: Area) -> Area:
    """Return the area edge routes fly on: ``area``, or one :data:`EDGE_AREA_MAX` a side."""
    if area.lx <= EDGE_AREA_MAX and area.ly <= EDGE_AREA_MAX:
        return area
    return Area(min(area.lx, EDGE_AREA_MAX), min(area.ly, EDGE_AREA_MAX), area.margin)


def open_area(margin: int) -> Area:
    """Return an area of :data:`OPEN_SIDE` cells a side: room for :data:`WORST_TURNS` anywhere."""
    return Area(OPEN_SIDE, OPEN_SIDE, margin)


def perimeter(area: Area) -> int:
    """Count the moves of a lap round ``area``'s outermost cells, at most :data:`MAX_ROUTE`."""
    return min(2 * (area.lx + area.ly) + 8 * area.margin, MAX_ROUTE)


MAX_ROUTE = 60
"""Longest route (moves)."""

MAX_STARTS = 4
"""Start routes fly from at most this many of the team's start states (spread over the team)."""


def edge_routes(area: Area, walks: int, rng: np.random.Generator) -> list[Manoeuvre]:
    """Edge and reversal routes from the middle of ``area`` and ``walks`` random walks.

    Edge routes at each of the 8 headings (right turns preferred at even headings, left at
    odd: each lap meets all four corners), reversal routes at each heading in both senses;
    each runs :func:`perimeter` moves; ``area`` is :func:`edge_area`'s.
    """
    steps = perimeter(area)
    x, y = area.lx // 2, area.ly // 2
    heads = [o for o in range(N_HEADINGS) if area.is_viable(np.array(x), np.array(y),
                                                            np.array(o))]
    out = [edge_route(area, (x, y, o), 1 - 2 * (o % 2), steps, f"edge-h{o}") for o in heads]
    out += [reversal_route(area, (x, y, o), s, steps, f"reversal-h{o}")
            for o in heads for s in (1, -1)]
    out += [random_walk(area, int(rng.choice(heads)), steps, rng, k) for k in range(walks)]
    return out


def start_routes(
    area: Area, starts: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]
) -> list[Manoeuvre]:
    """Reversal routes from the team's start states (both senses, latest and one-early turn).

    A mission starts trimmed in still air, the wind switched on at once, and its first turn
    at an edge comes after a run from the start; ``starts``: (n,) ``x, y, o`` each.
    """
    n = starts[0].size
    picked = sorted({round(k * (n - 1) / max(MAX_STARTS - 1, 1)) for k in range(min(n,
                                                                             MAX_STARTS))})
    steps = perimeter(area)
    out = []
    for k in picked:
        x, y, o = (int(a[k]) for a in starts)
        out += [dataclasses.replace(
            reversal_route(area, (x, y, o), s, steps, f"start-v{k}-early{e}", e),
            family="start", layer=k) for s in (1, -1) for e in (0, 1)]
    return out


def open_routes(area: Area) -> list[Manoeuvre]:
    """:data:`WORST_TURNS` at each of the 8 headings on ``area`` (:func:`open_area`'s)."""
    return [open_route(area, o) for o in range(N_HEADINGS)]
