"""Sensors in metres: a sweep width or a camera's field of view turned into the planner's eta.

A scan's ``eta`` is one pass's miss probability (docs/model/places.md, "Sensors in metres"). One
pass over a cell of side ``s`` by a sensor of sweep width ``W`` detects a target in the cell with
probability ``1 - exp(-W / s)`` (Koopman's random-search law), so ``eta = exp(-W / s)``. A camera
looking straight down with a full field of view ``fov`` from a height ``h`` above the area sees a
strip ``W = 2 h tan(fov / 2)`` wide, taken as its sweep width.

Vehicle ``k`` flies in layer ``k`` (``bridge.frames``), so a camera's ``W`` and ``eta`` differ
per vehicle. The planner takes one ``eta`` (Eq. 2's ``eta**m`` for ``m`` scans, the rewards of
Eqs. 7-8 and the bounds of Eqs. 11 and 18 all assume one), so it uses the lowest layer's: the
narrowest strip, the largest miss probability, so the map never credits a scan with more than
any aircraft's pass achieves. Each layer's figures are reported beside it
(:func:`camera_layers`).
"""

from __future__ import annotations

import math
from typing import Any, Literal

MAX_SWEEP_WIDTH_M = 100_000.0
"""Widest sweep width the schema takes (as the widest sensor footprint)."""

MAX_FOV_DEG = 179.0
"""Widest camera field of view the schema takes: at 180 degrees the strip is unbounded."""

EtaSource = Literal["sweep_width_m", "fov_deg"]
"""The ``[sensor]`` keys that give ``eta`` in metres instead of ``eta`` itself."""


def eta_of_sweep(width_m: float, cell_size_m: float) -> float:
    """One pass's miss probability ``exp(-W / s)``: sweep width ``W``, cell side ``s`` (m)."""
    return math.exp(-width_m / cell_size_m)


def camera_width(height_m: float, fov_deg: float) -> float:
    """Sweep width (m) of a downward camera, full field of view ``fov_deg``, at ``height_m`` (m)."""
    return 2.0 * height_m * math.tan(math.radians(fov_deg) / 2.0)


def camera_layers(
    fov_deg: float, base_altitude_m: float, layer_spacing_m: float, n: int, cell_size_m: float
) -> list[dict[str, Any]]:
    """Each vehicle's layer height (m), sweep width (m) and ``eta``, in vehicle-id order."""
    out = []
    for k in range(n):
        h = base_altitude_m + k * layer_spacing_m
        w = camera_width(h, fov_deg)
        out.append({"vehicle": k, "altitude_m": h, "sweep_width_m": w,
                    "eta": eta_of_sweep(w, cell_size_m)})
    return out
