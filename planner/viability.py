"""The flyable area (search area plus margin) and its viable states (docs/model/world.md).

A state ``(x, y, o)`` is viable when a vehicle in it can keep flying inside area-plus-margin forever
under the turn rule, never entering a *blocked* cell (one touching a keep-out zone;
docs/model/places.md, "Cells of no interest and blocked cells"): blocked cells are removed from the
flyable region. The viable set is the greatest fixed point of "has an allowed successor", found by
iteration: drop states none of whose three successors is viable.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from planner.headings import N_HEADINGS, successors


@dataclass(frozen=True)
class Area:
    """``lx x ly`` searched cells plus a flyable margin of ``margin`` cells on every side.

    Searched cells are ``0 <= x < lx``, ``0 <= y < ly``; the flyable region is
    ``-margin <= x < lx + margin`` (likewise ``y``), where nothing is scanned or rewarded,
    less the ``blocked`` cells ``(x, y)`` (flyable frame, sorted), which are never entered.
    """

    lx: int
    ly: int
    margin: int = 1
    blocked: tuple[tuple[int, int], ...] = ()

    def __post_init__(self) -> None:
        if self.lx < 1 or self.ly < 1:
            raise ValueError(f"area size must be at least 1 x 1 cells, got {self.lx} x {self.ly}")
        if self.margin < 0:
            raise ValueError(f"margin must be >= 0 cells, got {self.margin}")
        cells = tuple(sorted({(int(x), int(y)) for x, y in self.blocked}))
        m = self.margin
        for x, y in cells:
            if not (-m <= x < self.lx + m and -m <= y < self.ly + m):
                raise ValueError(f"blocked cell {(x, y)} lies outside area-plus-margin")
        object.__setattr__(self, "blocked", cells)

    @property
    def n_cells(self) -> int:
        """Number of searched cells ``A``."""
        return self.lx * self.ly

    @property
    def flyable_shape(self) -> tuple[int, int]:
        """Shape ``(lx + 2 margin, ly + 2 margin)`` of the flyable region."""
        return (self.lx + 2 * self.margin, self.ly + 2 * self.margin)

    def inside(self, x: NDArray[np.int64], y: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Whether cells are searched cells (inside the area proper)."""
        x, y = np.asarray(x), np.asarray(y)
        return (x >= 0) & (x < self.lx) & (y >= 0) & (y < self.ly)

    @cached_property
    def blocked_mask(self) -> NDArray[np.bool_]:
        """``flyable_shape`` mask of blocked cells, indexed ``[x + m, y + m]``."""
        mask = np.zeros(self.flyable_shape, dtype=bool)
        if self.blocked:
            b = np.array(self.blocked, dtype=np.int64)
            mask[b[:, 0] + self.margin, b[:, 1] + self.margin] = True
        return mask

    def in_region(self, x: NDArray[np.int64], y: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Whether cells lie in the rectangle area-plus-margin (blocked cells included)."""
        x, y, m = np.asarray(x), np.asarray(y), self.margin
        return (x >= -m) & (x < self.lx + m) & (y >= -m) & (y < self.ly + m)

    def flyable(self, x: NDArray[np.int64], y: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Whether cells lie in area-plus-margin and are not blocked."""
        x, y, m = np.asarray(x), np.asarray(y), self.margin
        ok = self.in_region(x, y)
        if not self.blocked:
            return ok
        wx, wy = self.flyable_shape
        hit = self.blocked_mask[np.clip(x + m, 0, wx - 1), np.clip(y + m, 0, wy - 1)]
        return ok & ~hit

    @cached_property
    def viable(self) -> NDArray[np.bool_]:
        """Viable-state table, shape ``flyable_shape + (8,)``, indexed ``[x + m, y + m, o]``."""
        return viable_states(self)

    def is_viable(
        self, x: NDArray[np.int64], y: NDArray[np.int64], o: NDArray[np.int64]
    ) -> NDArray[np.bool_]:
        """Whether states are viable; states outside area-plus-margin are not."""
        x, y, o = np.broadcast_arrays(np.asarray(x), np.asarray(y), np.asarray(o))
        ok = self.flyable(x, y)
        m = self.margin
        out = np.zeros(x.shape, dtype=bool)
        out[ok] = self.viable[x[ok] + m, y[ok] + m, o[ok] % N_HEADINGS]
        return out

    def allowed_moves(
        self, x: NDArray[np.int64], y: NDArray[np.int64], o: NDArray[np.int64]
    ) -> NDArray[np.bool_]:
        """``x.shape + (3,)`` mask of moves l, f, r that lead into a viable state."""
        sx, sy, so = successors(x, y, o)
        return self.is_viable(sx, sy, so)


def viable_states(area: Area) -> NDArray[np.bool_]:
    """Greatest set of states inside area-plus-margin from which a viable successor exists."""
    wx, wy = area.flyable_shape
    m = area.margin
    gx, gy, go = np.meshgrid(
        np.arange(wx) - m, np.arange(wy) - m, np.arange(N_HEADINGS), indexing="ij"
    )
    sx, sy, so = successors(gx, gy, go)
    in_region = area.flyable(sx, sy)
    ix = np.clip(sx + m, 0, wx - 1)
    iy = np.clip(sy + m, 0, wy - 1)
    viable = np.repeat(~area.blocked_mask[..., None], N_HEADINGS, axis=-1)
    while True:
        succ_ok = in_region & viable[ix, iy, so]
        new = viable & succ_ok.any(axis=-1)
        if np.array_equal(new, viable):
            return viable
        viable = new
