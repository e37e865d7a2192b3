"""The colours every view shares: one per vehicle id, and one uncertainty colour map.

``paths.png``, ``tracks3d.png`` and the rerun recording all colour vehicle ``k`` with
``vehicle_colours(...)[k]`` and the map with :func:`uncertainty_colours`, so a vehicle (or a
cell) looks the same in every output.

Vehicle colours are picked greedily, farthest first in CIELAB (as Glasbey et al.'s palettes),
from an RGB grid kept to mid lightness (readable on white and on the map), away from white
(references, waypoints) and red (lost aircraft): the first 30 stay at least 30 CIELAB units
apart and the first 40 at least 25, where a 10-colour palette repeats. The sequence is
prefix-stable, so a vehicle's colour does not depend on the team size.
"""

from __future__ import annotations

from functools import cache

import numpy as np
from numpy.typing import NDArray

UNCERTAINTY_CMAP = "viridis"
"""The matplotlib colour map of uncertainty ``z`` in every view (:func:`uncertainty_range`)."""

LOST_RGB = (255, 0, 0)
"""Lost-aircraft markers (kept out of the vehicle palette)."""


def uncertainty_range(C: float) -> tuple[float, float]:
    """Return the ``z`` range (log scale) of the map colours: ``C**2`` to 1, around ``C``."""
    return C * C, 1.0


def uncertainty_colours(z: NDArray[np.float64], C: float) -> NDArray[np.uint8]:
    """Colour uncertainty ``z``: RGB (..., 3) uint8 on :data:`UNCERTAINTY_CMAP`, log ``C**2..1``."""
    from matplotlib import colormaps

    lo, hi = uncertainty_range(C)
    share = np.log(np.clip(z, lo, hi) / lo) / np.log(hi / lo)
    rgba = colormaps[UNCERTAINTY_CMAP](share)
    return np.asarray(np.round(255.0 * rgba[..., :3]), dtype=np.uint8)


def _lab(rgb: NDArray[np.float64]) -> NDArray[np.float64]:
    """CIELAB (k, 3) of sRGB (k, 3) in [0, 1] (D65 white)."""
    lin = np.where(rgb > 0.04045, ((rgb + 0.055) / 1.055) ** 2.4, rgb / 12.92)
    m = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
    xyz = lin @ m.T / np.array([0.9505, 1.0, 1.089])
    f = np.where(xyz > 0.008856, np.cbrt(xyz), 7.787 * xyz + 16.0 / 116.0)
    return np.stack([116.0 * f[:, 1] - 16.0, 500.0 * (f[:, 0] - f[:, 1]),
                     200.0 * (f[:, 1] - f[:, 2])], axis=1)


@cache
def _palette(n: int) -> NDArray[np.uint8]:
    """Pick the first ``n`` colours of the farthest-first sequence, RGB (n, 3) uint8."""
    g = np.linspace(0.0, 1.0, 16)
    grid = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    lab = _lab(grid)
    keep = (lab[:, 0] > 30.0) & (lab[:, 0] < 80.0)
    grid, lab = grid[keep], lab[keep]
    avoid = _lab(np.array([[1.0, 1.0, 1.0], np.array(LOST_RGB) / 255.0, [0.0, 0.0, 0.0]]))
    dist = np.min(np.linalg.norm(lab[:, None] - avoid[None], axis=2), axis=1)
    chosen = []
    for _ in range(n):
        i = int(np.argmax(dist))
        chosen.append(i)
        dist = np.minimum(dist, np.linalg.norm(lab - lab[i], axis=1))
    out = np.asarray(np.round(255.0 * grid[chosen]), dtype=np.uint8)
    out.setflags(write=False)
    return out


def vehicle_colours(n: int) -> NDArray[np.uint8]:
    """RGB (n, 3) uint8 colours of vehicle ids ``0 .. n-1`` (the same id, the same colour)."""
    return _palette(max(int(n), 0))
