"""The team of vehicles as arrays (docs/model/timing.md): cells, headings, the queued moves.

Vehicles keep their index and ``ids`` for the whole run; a lost vehicle stays in the arrays
with ``alive`` False, frozen in its last state, and is counted nowhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.headings import N_HEADINGS, apply_move
from planner.viability import Area


@dataclass
class TeamState:
    """Team at step ``t``: cells and headings, and the moves already decided for ``t .. t+q-1``.

    ``x, y, o``: (n,) int64 cells (flyable frame) and headings at step ``t``.
    ``planned``: (n, q) int64 move indices (0 l, 1 f, 2 r); column ``j`` is the move
    ``t+j -> t+j+1`` (column 0 is flown next). ``alive``: (n,) bool. ``ids``: (n,) int64.
    """

    x: NDArray[np.int64]
    y: NDArray[np.int64]
    o: NDArray[np.int64]
    planned: NDArray[np.int64]
    alive: NDArray[np.bool_]
    ids: NDArray[np.int64]

    @property
    def n(self) -> int:
        """Number of vehicles, live or lost."""
        return int(self.x.shape[0])

    @property
    def plan_ahead(self) -> int:
        """``q``: how many moves ahead the team has decided."""
        return int(self.planned.shape[1])

    @property
    def n_alive(self) -> int:
        """Number of live vehicles."""
        return int(np.count_nonzero(self.alive))

    def copy(self) -> TeamState:
        """Deep copy (all arrays copied)."""
        return TeamState(
            self.x.copy(),
            self.y.copy(),
            self.o.copy(),
            self.planned.copy(),
            self.alive.copy(),
            self.ids.copy(),
        )


def queued_state(
    state: TeamState, j: int
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """States at ``t+j`` (``0 <= j <= q``) after flying the first ``j`` queued moves."""
    x, y, o = state.x, state.y, state.o
    for k in range(j):
        x1, y1, o1 = apply_move(x, y, o, state.planned[:, k])
        x = np.where(state.alive, x1, x)
        y = np.where(state.alive, y1, y)
        o = np.where(state.alive, o1, o)
    return x, y, o


def make_team(
    area: Area,
    x: NDArray[np.int64],
    y: NDArray[np.int64],
    o: NDArray[np.int64],
    *,
    first_moves: NDArray[np.int64] | int = 1,
    plan_ahead: int = 1,
    ids: NDArray[np.int64] | None = None,
) -> TeamState:
    """Team at ``t = 0`` with the given start states and first moves (default straight, 1).

    ``first_moves``: a move index for all, (n,) per vehicle, or (n, q) for the whole first
    queue; missing columns are straight. Raises ValueError when a start state or a state
    reached by the first queue is not viable (docs/model/world.md, "Viability").
    """
    x = np.asarray(x, dtype=np.int64).ravel()
    y = np.asarray(y, dtype=np.int64).ravel()
    o = np.asarray(o, dtype=np.int64).ravel()
    n = x.shape[0]
    if y.shape != (n,) or o.shape != (n,):
        raise ValueError(f"x, y, o must have one value per vehicle, got {n}, {y.size}, {o.size}")
    if plan_ahead < 1:
        raise ValueError(f"plan_ahead (q) must be >= 1, got {plan_ahead}")
    if np.any((o < 0) | (o >= N_HEADINGS)):
        raise ValueError(f"headings must be in 0..7, got {sorted(set(o.tolist()))}")
    fm = np.asarray(first_moves, dtype=np.int64)
    planned = np.ones((n, plan_ahead), dtype=np.int64)
    if fm.ndim == 0:
        planned[:, 0] = fm
    elif fm.ndim == 1 and fm.shape == (n,):
        planned[:, 0] = fm
    elif fm.ndim == 2 and fm.shape[0] == n and fm.shape[1] <= plan_ahead:
        planned[:, : fm.shape[1]] = fm
    else:
        raise ValueError(
            f"first_moves must be a move, (n,) or (n, <=q) array; got shape {fm.shape}"
        )
    if np.any((planned < 0) | (planned > 2)):
        raise ValueError("first moves must be move indices 0 (l), 1 (f) or 2 (r)")
    if ids is None:
        ids_arr = np.arange(n, dtype=np.int64)
    else:
        ids_arr = np.asarray(ids, dtype=np.int64).ravel()
        if ids_arr.shape != (n,) or np.unique(ids_arr).size != n:
            raise ValueError(f"ids must be {n} distinct integers, got {ids_arr.tolist()}")
    state = TeamState(x, y, o, planned, np.ones(n, dtype=bool), ids_arr)
    bad = ~area.is_viable(x, y, o)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"start state of vehicle {ids_arr[i]} (x={x[i]}, y={y[i]}, o={o[i]}) is not viable "
            f"in a {area.lx} x {area.ly} area with margin {area.margin}"
        )
    for j in range(1, plan_ahead + 1):
        xj, yj, oj = queued_state(state, j)
        bad = ~area.is_viable(xj, yj, oj)
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"first move(s) {planned[i, :j].tolist()} of vehicle {ids_arr[i]} lead to the "
                f"non-viable state (x={xj[i]}, y={yj[i]}, o={oj[i]})"
            )
    return state
