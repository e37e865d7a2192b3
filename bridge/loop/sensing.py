"""Scans from flown positions: which searched cells each aircraft really looked at in a step.

The map is updated only from these counts (Eqs. 2-3, ``z <- z * eta**count``), so a cell the
plan scheduled but no aircraft flew over keeps its uncertainty.

Default sensor (``footprint_radius_m=None``): one look per vehicle per step, at the cell under
the flown position at the step's scan instant (the end of the step, when the plan has the
aircraft over the centre of the cell it entered). This matches the grid-only model, where each
vehicle scans exactly the cell it entered, so flown and grid-only runs are comparable.

Footprint sensor (``footprint_radius_m=r``): one look per vehicle per step at every cell whose
centre lies within ``r`` m of a flown position (horizontal distance), plus the cell under it.
Passing several positions per vehicle (``(n, k)`` samples along the step's track) gives a swept
footprint; a cell counts once per vehicle per step however many samples see it.

Margin cells are never scanned; lost aircraft and non-finite positions scan nothing.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bridge.frames import GridFrame


def scan_counts(
    frame: GridFrame,
    east: ArrayLike,
    north: ArrayLike,
    alive: ArrayLike,
    footprint_radius_m: float | None = None,
) -> NDArray[np.int64]:
    """Count the looks per searched cell, ``(lx, ly)`` int64, from flown positions.

    ``east``, ``north``: ``(n,)`` or ``(n, k)`` m (k samples per vehicle); ``alive``: ``(n,)``
    bool. Each vehicle contributes at most one look to a cell per call.
    """
    e = np.asarray(east, dtype=np.float64)
    nn = np.asarray(north, dtype=np.float64)
    live = np.asarray(alive, dtype=bool)
    if e.ndim == 1:
        e, nn = e[:, None], nn[:, None]
    n = live.shape[0]
    if e.shape != nn.shape or e.shape[0] != n:
        raise ValueError(
            f"positions must be (n,) or (n, k) with n = {n} vehicles, got east {e.shape}, "
            f"north {nn.shape}"
        )
    if footprint_radius_m is not None and not (
        math.isfinite(footprint_radius_m) and footprint_radius_m >= 0.0
    ):
        raise ValueError(f"footprint_radius_m must be >= 0 m, got {footprint_radius_m}")

    area = frame.area
    vehicle = np.broadcast_to(np.arange(n)[:, None], e.shape)
    ok = np.isfinite(e) & np.isfinite(nn) & live[:, None]
    e, nn, vehicle = e[ok], nn[ok], vehicle[ok]
    cx, cy = frame.cell_of(e, nn)
    cells_x, cells_y, who = [cx], [cy], [vehicle]

    if footprint_radius_m:
        s = frame.cell_size_m
        reach = math.ceil(footprint_radius_m / s) + 1
        off = np.arange(-reach, reach + 1)
        ox, oy = (a.ravel() for a in np.meshgrid(off, off, indexing="ij"))
        kx = cx[:, None] + ox[None, :]
        ky = cy[:, None] + oy[None, :]
        ce, cn = frame.cell_centre(kx, ky)
        within = np.hypot(ce - e[:, None], cn - nn[:, None]) <= footprint_radius_m
        cells_x.append(kx[within])
        cells_y.append(ky[within])
        who.append(np.broadcast_to(vehicle[:, None], kx.shape)[within])

    x, y, v = np.concatenate(cells_x), np.concatenate(cells_y), np.concatenate(who)
    inside = area.inside(x, y)
    looked = np.zeros((n, area.lx, area.ly), dtype=bool)
    looked[v[inside], x[inside], y[inside]] = True
    return np.asarray(looked.sum(axis=0, dtype=np.int64))
