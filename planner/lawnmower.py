"""A boustrophedon (lawn-mower) tour of an area under the turn rule (docs/model/baselines.md).

The area is swept in north-south passes, one per column, in the order of three interleaved
stride-3 chains (0, 3, 6, ... then 1, 4, 7, ... then 2, 5, 8, ...), directions alternating.
Stride 3 is the tightest U-turn the turn rule allows through a one-cell margin
(N -> NE -> E -> SE: three columns over). The connection from the end of one pass to the
start of the next is a shortest constrained path found by breadth-first search over viable
states, so every U-turn and every return leg is flyable and stays in area-plus-margin. Blocked
cells (keep-outs) split a column into straight runs, each joined the same way; the tour covers
the cells of the one strongly connected set of states its first pass lies in (cells a keep-out
cuts off from it are left out, as no vehicle could reach them and come back). The
passes and connections close into one cyclic tour (two laps with flipped directions when the
number of columns is odd), which covers every searched cell. Vehicles not on the tour fly the
shortest constrained path onto it (a distance field over all states).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from planner.decision import frame_of
from planner.headings import DELTAS, N_HEADINGS, apply_move
from planner.viability import Area

_DELTAS: list[tuple[int, int]] = [(int(a), int(b)) for a, b in DELTAS.tolist()]

State = tuple[int, int, int]


@dataclass(frozen=True)
class SweepTour:
    """The cyclic lawn-mower tour of ``area`` and the policy that joins it.

    ``x, y, o`` (L,) int64 tour states; ``moves`` (L,) int64 the move from state ``i`` to
    ``i+1`` (cyclic). ``index`` (wx, wy, 8) first tour index of a state or -1.
    ``join_move`` (wx, wy, 8) first move of a shortest path onto the tour.
    """

    area: Area

    def __post_init__(self) -> None:
        if self.area.margin < 1:
            raise ValueError(
                f"a lawn-mower sweep needs margin >= 1 to turn at the area's edge, "
                f"got margin {self.area.margin}"
            )
        if self.area.ly < 2:
            raise ValueError(f"a lawn-mower sweep needs ly >= 2 rows, got {self.area.ly}")

    def _viable(self, s: State) -> bool:
        x, y, o = s
        return bool(self.area.is_viable(np.array(x), np.array(y), np.array(o)))

    @cached_property
    def _allowed(self) -> list[list[list[tuple[bool, bool, bool]]]]:
        """Allowed-move table as nested Python lists, for fast scalar look-ups in the search."""
        table = frame_of(self.area).allowed_table
        return [[[tuple(c) for c in row] for row in col] for col in table.tolist()]

    def _succ(self, s: State) -> list[State]:
        x, y, o = s
        m = self.area.margin
        allowed = self._allowed[x + m][y + m][o]
        out = []
        for u in range(3):
            if allowed[u]:
                o1 = (o + u - 1) % N_HEADINGS
                dx, dy = _DELTAS[o1]
                out.append((x + dx, y + dy, o1))
        return out

    def _bfs(self, start: State, targets: set[State]) -> list[State]:
        """Shortest constrained path from ``start`` to any target: states after ``start``."""
        parent: dict[State, State | None] = {start: None}
        queue = deque([start])
        while queue:
            s = queue.popleft()
            for t in self._succ(s):
                if t in parent:
                    continue
                parent[t] = s
                if t in targets:
                    path = [t]
                    while parent[path[-1]] != start:
                        p = parent[path[-1]]
                        if p is None:
                            break
                        path.append(p)
                    return path[::-1]
                queue.append(t)
        raise ValueError(
            f"a lawn-mower sweep finds no flyable turn from state {start} into the next pass in "
            f"a {self.area.lx} x {self.area.ly} area with margin {self.area.margin}; "
            "the area is too narrow for this margin"
        )

    def _component(self, s0: State) -> set[State]:
        """States reachable from ``s0`` that can return to it (empty when ``s0`` is on no cycle)."""
        forward: set[State] = {s0}
        queue = deque([s0])
        back: dict[State, list[State]] = {}
        while queue:
            s = queue.popleft()
            for t in self._succ(s):
                back.setdefault(t, []).append(s)
                if t not in forward:
                    forward.add(t)
                    queue.append(t)
        both: set[State] = {s0} if s0 in back else set()
        queue = deque(both)
        while queue:
            s = queue.popleft()
            for p in back.get(s, ()):
                if p not in both:
                    both.add(p)
                    queue.append(p)
        return both

    def _segments(
        self, c: int, up: bool, live: set[State]
    ) -> list[tuple[set[State], list[State]]]:
        """Straight runs of column ``c`` in direction ``up`` within ``live``: (arrivals, body).

        Without blocked cells a column is one run: arrive in its first row with a heading
        within 45 degrees of the pass, then fly straight to its last row. A keep-out splits the
        column into the runs between the cells that cannot be entered or flown straight.
        """
        ly = self.area.ly
        h = 0 if up else 4
        hs = (7, 0, 1) if up else (3, 4, 5)
        rows = list(range(ly)) if up else list(range(ly - 1, -1, -1))
        out: list[tuple[set[State], list[State]]] = []
        k = 0
        while k < len(rows):
            arr = {(c, rows[k], a) for a in hs} & live
            if not arr:
                k += 1
                continue
            body: list[State] = []
            k += 1
            while k < len(rows) and (c, rows[k], h) in live:
                body.append((c, rows[k], h))
                k += 1
            out.append((arr, body))
        return out

    @cached_property
    def _tour(self) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
        lx, ly = self.area.lx, self.area.ly
        order = [c for r in range(3) for c in range(r, lx, 3)]
        passes = [(c, j % 2 == 0) for j, c in enumerate(order)]
        if len(order) % 2 == 1:
            passes += [(c, not up) for c, up in passes]
        c0, up0 = passes[0]
        h0 = 0 if up0 else 4
        rows0 = range(ly) if up0 else range(ly - 1, -1, -1)
        live: set[State] = set()
        for y in rows0:  # the first straight state of pass 0 on a cycle names the tour's set
            if self._viable((c0, y, h0)):
                live = self._component((c0, y, h0))
                if live:
                    break
        segments = [seg for c, up in passes for seg in self._segments(c, up, live)]
        if not segments:
            raise ValueError(
                f"a lawn-mower sweep finds no flyable pass in a {lx} x {ly} area with margin "
                f"{self.area.margin}; use a wider margin"
            )
        first_arr, first_body = segments[0]
        states: list[State] = [min(first_arr), *first_body]
        for arr, body in [*segments[1:], segments[0]]:
            states += self._bfs(states[-1], arr)
            states += body
        # The last connection ends in the first segment's first cell: that arrival opens the cycle.
        n_body = len(first_body)
        states = [states[-n_body - 1], *states[1 : -n_body - 1]]
        arr_ = np.array(states, dtype=np.int64)
        return arr_[:, 0].copy(), arr_[:, 1].copy(), arr_[:, 2].copy()

    @property
    def x(self) -> NDArray[np.int64]:
        """(L,) tour cells, x."""
        return self._tour[0]

    @property
    def y(self) -> NDArray[np.int64]:
        """(L,) tour cells, y."""
        return self._tour[1]

    @property
    def o(self) -> NDArray[np.int64]:
        """(L,) tour headings."""
        return self._tour[2]

    @cached_property
    def moves(self) -> NDArray[np.int64]:
        """(L,) move from tour state ``i`` to ``i + 1`` (the last one closes the cycle)."""
        o_next = np.roll(self.o, -1)
        x_next, y_next = np.roll(self.x, -1), np.roll(self.y, -1)
        d = (o_next - self.o) % N_HEADINGS
        moves = np.select([d == N_HEADINGS - 1, d == 0, d == 1], [0, 1, 2], default=-1)
        step_ok = np.all(DELTAS[o_next] == np.stack([x_next - self.x, y_next - self.y], 1), 1)
        if np.any(moves < 0) or not np.all(step_ok):
            raise ValueError("internal error: lawn-mower tour is not a chain of allowed moves")
        return np.asarray(moves, dtype=np.int64)

    @cached_property
    def index(self) -> NDArray[np.int64]:
        """(wx, wy, 8) first tour index of each state, -1 off the tour."""
        m = self.area.margin
        idx = np.full((*self.area.flyable_shape, N_HEADINGS), -1, dtype=np.int64)
        order = np.arange(self.x.size)[::-1]  # written last-first so the first index wins
        idx[self.x[order] + m, self.y[order] + m, self.o[order]] = order
        return idx

    @cached_property
    def join_move(self) -> NDArray[np.int64]:
        """(wx, wy, 8) first move of a shortest constrained path onto the tour (f on ties)."""
        area, m = self.area, self.area.margin
        wx, wy = area.flyable_shape
        gx, gy, go = np.meshgrid(
            np.arange(wx) - m, np.arange(wy) - m, np.arange(N_HEADINGS), indexing="ij"
        )
        sx, sy, so = apply_move(gx[..., None], gy[..., None], go[..., None], np.arange(3))
        ok = area.is_viable(sx, sy, so)
        succ = (np.clip(sx + m, 0, wx - 1) * wy + np.clip(sy + m, 0, wy - 1)) * N_HEADINGS + so
        succ, ok = succ.reshape(-1, 3), ok.reshape(-1, 3)
        dist = np.where(self.index.ravel() >= 0, 0.0, np.inf)
        while True:
            via = np.where(ok, dist[succ], np.inf)
            new = np.minimum(dist, 1.0 + via.min(axis=1))
            if np.array_equal(new, dist):
                break
            dist = new
        # an allowed move that cannot reach the tour (a part cut off by a keep-out) still beats
        # a move that is not allowed: such a vehicle keeps flying where it is
        via = np.where(ok, np.minimum(dist[succ], 1e18), np.inf)
        pref = np.array([1, 0, 2])  # straight first, then left, then right
        best = pref[np.argmin(via[:, pref], axis=1)]
        return best.reshape(wx, wy, N_HEADINGS).astype(np.int64)
