"""Named start layouts of a team (the paper's Sec. 8 start and others the scenarios use)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from planner.viability import Area


def south_edge_layout(
    area: Area, n: int
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """``n`` vehicles spread evenly along the southern edge (row 0), all heading north.

    Vehicle ``i`` starts in column ``floor((i + 1/2) lx / n)``: the centres of ``n`` equal
    strips of the area's width (several vehicles share a cell when ``n > lx``).
    Returns ``(x, y, o)``, each (n,) int64.
    """
    if n < 1:
        raise ValueError(f"a layout needs at least one vehicle, got n = {n}")
    x = np.floor((np.arange(n) + 0.5) * area.lx / n).astype(np.int64)
    return x, np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
