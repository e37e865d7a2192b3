"""Headings and moves of the cellular vehicle model (paper Sec. 4.2; docs/model/world.md).

Heading ``o`` in 0..7 is ``o * 45`` degrees clockwise from north. A move ``u`` in
{l, f, r}, stored as index 0, 1, 2, turns the heading by -1, 0, +1 (mod 8) and then steps
one cell in the new heading. Cells are ``(x, y)`` with ``x`` east and ``y`` north.
"""

from __future__ import annotations

from typing import Final, Literal, get_args

import numpy as np
from numpy.typing import NDArray

N_HEADINGS: Final = 8
MoveName = Literal["l", "f", "r"]
MOVE_NAMES: tuple[MoveName, ...] = get_args(MoveName)
MOVE_INDEX: Final = {name: i for i, name in enumerate(MOVE_NAMES)}
TURN: Final = np.array([-1, 0, 1], dtype=np.int64)
"""Heading change of move index 0 (l), 1 (f), 2 (r)."""

DELTAS: Final = np.array(
    [(0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1)], dtype=np.int64
)
"""(8, 2) cell step ``(dx, dy)`` for each heading: 0 N, 1 NE, 2 E, ..., 7 NW."""

HEADING_NAMES: Final = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")


def turn(o: NDArray[np.int64] | int, u: NDArray[np.int64] | int) -> NDArray[np.int64]:
    """Heading after move index ``u`` (0 l, 1 f, 2 r) from heading ``o``; broadcasts."""
    return np.asarray((np.asarray(o) + TURN[np.asarray(u)]) % N_HEADINGS, dtype=np.int64)


def apply_move(
    x: NDArray[np.int64], y: NDArray[np.int64], o: NDArray[np.int64], u: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """State ``(x, y, o)`` after move ``u``: turn first, then step one cell (Sec. 4.2)."""
    o2 = turn(o, u)
    d = DELTAS[o2]
    return np.asarray(x + d[..., 0]), np.asarray(y + d[..., 1]), o2


def successors(
    x: NDArray[np.int64], y: NDArray[np.int64], o: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Return the three successor states (l, f, r) of each state, shaped ``x.shape + (3,)``."""
    u = np.arange(3)
    return apply_move(
        np.asarray(x)[..., None], np.asarray(y)[..., None], np.asarray(o)[..., None], u
    )
