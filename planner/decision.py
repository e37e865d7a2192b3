"""What every vehicle knows when it decides (paper Sec. 5.1-5.2), built for the whole team at once.

At step ``t`` with plan-ahead ``q`` each vehicle decides the move out of its state at ``t+q``
(the end of its queue; ``t+1`` for ``q = 1``), into one of three candidate cells ``k`` (l, f, r)
entered at ``t+q+1``. Occupancy and competition are counted with ``np.bincount`` over flat
indices of a padded frame that holds every cell a flyable cell's successor can be in.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
from numpy.typing import NDArray

from planner.headings import N_HEADINGS, successors
from planner.team import TeamState, queued_state
from planner.viability import Area

BETA = 8.0
"""Scaling of the competition input ``c_k`` (Sec. 5.2, beta = 8)."""


@dataclass(frozen=True)
class Frame:
    """Flat indexing of area-plus-margin padded by one more cell, so every successor fits.

    Flat index of cell ``(x, y)`` is ``(x + pad) * height + (y + pad)`` with
    ``pad = margin + 1``; ``size = width * height``.
    """

    area: Area

    @property
    def pad(self) -> int:
        """Offset added to cell coordinates."""
        return self.area.margin + 1

    @property
    def width(self) -> int:
        """Cells along x in the padded frame."""
        return self.area.lx + 2 * self.pad

    @property
    def height(self) -> int:
        """Cells along y in the padded frame."""
        return self.area.ly + 2 * self.pad

    @property
    def size(self) -> int:
        """Number of cells in the padded frame."""
        return self.width * self.height

    def flat(self, x: NDArray[np.int64], y: NDArray[np.int64]) -> NDArray[np.int64]:
        """Flat padded-frame index of cells (any cell within one step of area-plus-margin)."""
        return np.asarray((x + self.pad) * self.height + (y + self.pad), dtype=np.int64)

    @cached_property
    def inside(self) -> NDArray[np.bool_]:
        """(size,) mask of searched cells."""
        m = np.zeros((self.width, self.height), dtype=bool)
        p = self.pad
        m[p : p + self.area.lx, p : p + self.area.ly] = True
        return m.ravel()

    @cached_property
    def allowed_table(self) -> NDArray[np.bool_]:
        """Allowed moves l/f/r of every state, ``(wx, wy, 8, 3)``, indexed ``[x+m, y+m, o]``."""
        wx, wy = self.area.flyable_shape
        m = self.area.margin
        gx, gy, go = np.meshgrid(
            np.arange(wx) - m, np.arange(wy) - m, np.arange(N_HEADINGS), indexing="ij"
        )
        return self.area.allowed_moves(gx, gy, go) & self.area.viable[..., None]

    def pad_map(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """``z`` placed in the padded frame, 0 outside the searched area; shape (size,)."""
        out = np.zeros((self.width, self.height), dtype=np.float64)
        p = self.pad
        out[p : p + self.area.lx, p : p + self.area.ly] = z
        return out.ravel()

    def allowed(
        self, x: NDArray[np.int64], y: NDArray[np.int64], o: NDArray[np.int64]
    ) -> NDArray[np.bool_]:
        """(n, 3) allowed moves of flyable states by table lookup (non-viable states: none)."""
        m = self.area.margin
        wx, wy = self.area.flyable_shape
        ix = np.clip(x + m, 0, wx - 1)
        iy = np.clip(y + m, 0, wy - 1)
        ok = self.area.flyable(x, y)
        return np.asarray(self.allowed_table[ix, iy, o] & ok[:, None])


@lru_cache(maxsize=16)
def frame_of(area: Area) -> Frame:
    """Return the (cached) padded frame of an area."""
    return Frame(area)


@dataclass
class DecisionContext:
    """Inputs of the decision at step ``t`` for the cells entered at ``t+q+1`` (Sec. 5.1-5.2).

    Contract fields (all (n, 3) over candidates l, f, r unless noted):
    ``cand_x, cand_y, cand_o`` int64 candidate states; ``allowed`` bool (viable, live only);
    ``z_k`` float64 ``z(k, t)`` as the decision sees it (0 in margin cells; for ``q > 1`` already
    reduced by the known scans of ``t+1 .. t+q-1``); ``nu1`` int64 live vehicles in ``k`` at
    ``t+q``; ``competitors`` int64 OTHER live vehicles having ``k`` among their allowed
    candidates; ``alive`` (n,) bool.
    Extras: ``x, y, o`` (n,) the state decided from (``t+q``); ``cand_flat`` (n, 3) padded-frame
    indices; ``occupancy`` (frame.size,) live vehicles per cell at ``t+q``; ``z_map``
    (lx, ly) the map ``z_k`` was read from; ``area``.
    Built from each vehicle's own knowledge under limited communication (``planner.knowledge``):
    ``nu1`` and ``competitors`` are expected numbers (float64), ``z_k`` read from the vehicle's
    own map (``z_map`` and ``occupancy`` are then the true ones, for outputs only),
    ``others_share`` (n, 3) the others' expected uniform choice of ``k``, ``linked`` (n,) the
    ground-station links; both None under perfect communication.
    """

    cand_x: NDArray[np.int64]
    cand_y: NDArray[np.int64]
    cand_o: NDArray[np.int64]
    allowed: NDArray[np.bool_]
    z_k: NDArray[np.float64]
    nu1: NDArray[np.int64] | NDArray[np.float64]
    competitors: NDArray[np.int64] | NDArray[np.float64]
    alive: NDArray[np.bool_]
    x: NDArray[np.int64]
    y: NDArray[np.int64]
    o: NDArray[np.int64]
    cand_flat: NDArray[np.int64]
    occupancy: NDArray[np.int64]
    z_map: NDArray[np.float64]
    area: Area
    others_share: NDArray[np.float64] | None = None
    linked: NDArray[np.bool_] | None = None

    @property
    def n(self) -> int:
        """Number of vehicles (live or lost)."""
        return int(self.alive.shape[0])

    @property
    def features(self) -> NDArray[np.float32]:
        """Predictor input ``s_i(t)``, (n, 6) float32: ``[nu1_l, nu1_f, nu1_r, c_l, c_f, c_r]``."""
        return np.concatenate(
            [self.nu1.astype(np.float32), self.competitors.astype(np.float32) / np.float32(BETA)],
            axis=1,
        )


def build_context(
    state: TeamState, z: NDArray[np.float64], area: Area, eta: float | None = None
) -> DecisionContext:
    """Decision context at step ``t`` from the map ``z(t)`` and the queued states (vectorized).

    ``eta`` is needed only for ``q > 1``, to discount ``z`` by the known scans of
    ``t+1 .. t+q-1``; with ``q = 1`` the context is exactly Sec. 5's.
    """
    fr = frame_of(area)
    q = state.plan_ahead
    alive = state.alive
    z_map = z
    if q > 1:
        if eta is None:
            raise ValueError("build_context needs eta when plan_ahead (q) > 1")
        flat_known = []
        for j in range(1, q):
            xj, yj, _ = queued_state(state, j)
            inside = area.inside(xj, yj) & alive
            flat_known.append(xj[inside] * area.ly + yj[inside])
        cnt = np.bincount(np.concatenate(flat_known), minlength=area.n_cells)
        z_map = z * np.power(eta, cnt).reshape(area.lx, area.ly)
    x1, y1, o1 = queued_state(state, q)
    cx, cy, co = successors(x1, y1, o1)
    allowed = fr.allowed(x1, y1, o1) & alive[:, None]
    cflat = fr.flat(cx, cy)
    occ = np.bincount(fr.flat(x1[alive], y1[alive]), minlength=fr.size)
    nu1 = occ[cflat]
    reach = np.bincount(cflat[allowed], minlength=fr.size)
    competitors = reach[cflat] - allowed
    inside = area.inside(cx, cy)
    zi = z_map.reshape(-1)[np.clip(cx, 0, area.lx - 1) * area.ly + np.clip(cy, 0, area.ly - 1)]
    z_k = np.where(inside, zi, 0.0)
    return DecisionContext(
        cand_x=cx,
        cand_y=cy,
        cand_o=co,
        allowed=allowed,
        z_k=z_k,
        nu1=np.where(alive[:, None], nu1, 0),
        competitors=np.where(alive[:, None], competitors, 0),
        alive=alive.copy(),
        x=x1,
        y=y1,
        o=o1,
        cand_flat=cflat,
        occupancy=occ,
        z_map=z_map,
        area=area,
    )
