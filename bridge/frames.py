"""Conventions linking the planner's cells to the aircraft's world, declared once.

* **Cells**: ``(x, y)`` int, ``x`` east, ``y`` north; searched cells ``0 <= x < lx``,
  ``0 <= y < ly``, margin cells ``-margin <= x < 0`` or ``lx <= x < lx + margin`` (likewise ``y``).
* **Local ENU** (metres): origin at the south-west corner of the searched area (the corner of
  cell ``(0, 0)``), ``east`` along ``x``, ``north`` along ``y``, ``up`` above the origin's
  altitude. Cell ``(x, y)`` covers ``[x s, (x+1) s) x [y s, (y+1) s)`` and its centre is
  ``((x + 0.5) s, (y + 0.5) s)``, ``s`` the cell size in m. Margin cells have negative or
  beyond-the-area coordinates in the same frame.
* **Altitude layers** (the paper's separation assumption): vehicle ``k`` (its index in the
  team, 0-based) flies at ``up = base_altitude_m + k * layer_spacing_m``.
* **Geodetic**: latitude/longitude in degrees, altitude in m above the ellipsoid, converted by
  :class:`flight.local_frame.LocalFrame` (pymap3d), the only place geodetic maths is written.
* **Headings**: index ``o`` in 0..7 is ``o * 45`` degrees clockwise from north (0 N, 2 E);
  angles are radians clockwise from north (velocity east = V sin(psi), north = V cos(psi)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.headings import N_HEADINGS
from planner.viability import Area

if TYPE_CHECKING:
    from flight.local_frame import LocalFrame

HEADING_STEP_RAD = 2.0 * math.pi / N_HEADINGS
"""Angle between neighbouring heading indices, rad (45 degrees)."""


def heading_to_radians(o: ArrayLike) -> NDArray[np.float64]:
    """Heading index (0..7) -> angle in rad clockwise from north, in ``[0, 2 pi)``."""
    return np.asarray((np.asarray(o, dtype=np.int64) % N_HEADINGS) * HEADING_STEP_RAD)


def radians_to_heading(psi: ArrayLike) -> NDArray[np.int64]:
    """Angle (rad clockwise from north, any range) -> nearest heading index 0..7.

    Exact half-way angles (22.5 degrees off every index) round half to even, a fixed rule.
    """
    k = np.rint(np.asarray(psi, dtype=np.float64) / HEADING_STEP_RAD)
    return np.asarray(k.astype(np.int64) % N_HEADINGS, dtype=np.int64)


def track_heading(d_east: ArrayLike, d_north: ArrayLike) -> NDArray[np.float64]:
    """Course angle (rad clockwise from north, in ``[0, 2 pi)``) of a displacement in m."""
    psi = np.arctan2(np.asarray(d_east, dtype=np.float64), np.asarray(d_north, dtype=np.float64))
    return np.asarray(np.mod(psi, 2.0 * math.pi))


@dataclass(frozen=True)
class GridFrame:
    """The grid placed on the Earth: cell size, origin and altitude layers (SI units, degrees).

    ``cell_size_m``: side of a cell, m. ``origin_lat_deg``/``origin_lon_deg``: south-west
    corner of the searched area; ``origin_alt_m``: its altitude (m, ellipsoid), the zero of
    ``up``. ``base_altitude_m``: ``up`` of layer 0; ``layer_spacing_m``: between layers.
    ``rotation_deg``: bearing of the grid's ``y`` axis clockwise from true north (a place laid
    with ``orientation``; 0 for ``lx x ly`` areas), so cell heading ``o`` flies at true course
    ``o * 45 + rotation_deg`` degrees and ENU ``(e, n)`` is the grid's ``(x, y)`` turned by it.
    """

    area: Area
    cell_size_m: float
    origin_lat_deg: float = 0.0
    origin_lon_deg: float = 0.0
    origin_alt_m: float = 0.0
    base_altitude_m: float = 300.0
    layer_spacing_m: float = 30.0
    rotation_deg: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.cell_size_m) and self.cell_size_m > 0.0):
            raise ValueError(f"cell_size_m must be a positive length in m, got {self.cell_size_m}")
        if not -90.0 < self.origin_lat_deg < 90.0:
            raise ValueError(f"origin_lat_deg must be in (-90, 90), got {self.origin_lat_deg}")
        if not -180.0 <= self.origin_lon_deg <= 180.0:
            raise ValueError(f"origin_lon_deg must be in [-180, 180], got {self.origin_lon_deg}")
        if self.layer_spacing_m < 0.0:
            raise ValueError(f"layer_spacing_m must be >= 0 m, got {self.layer_spacing_m}")

    @cached_property
    def local(self) -> LocalFrame:
        """The ENU <-> geodetic frame anchored at the area's south-west corner."""
        from flight.local_frame import LocalFrame

        return LocalFrame(self.origin_lat_deg, self.origin_lon_deg, self.origin_alt_m)

    def cell_centre(
        self, x: ArrayLike, y: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Centre ``(east, north)`` in m of cells ``(x, y)`` (any shape, margin cells too)."""
        s = self.cell_size_m
        gx = (np.asarray(x, dtype=np.float64) + 0.5) * s
        gy = (np.asarray(y, dtype=np.float64) + 0.5) * s
        if self.rotation_deg == 0.0:
            return gx, gy
        return self._grid_to_enu(gx, gy)

    def _grid_to_enu(
        self, gx: NDArray[np.float64], gy: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Grid metres (along x, y) -> ENU metres (east, north)."""
        c, s = math.cos(math.radians(self.rotation_deg)), math.sin(math.radians(self.rotation_deg))
        return gx * c + gy * s, -gx * s + gy * c

    def _enu_to_grid(
        self, east: NDArray[np.float64], north: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """ENU metres -> grid metres (along x, y)."""
        c, s = math.cos(math.radians(self.rotation_deg)), math.sin(math.radians(self.rotation_deg))
        return east * c - north * s, east * s + north * c

    def course_of_heading(self, o: ArrayLike) -> NDArray[np.float64]:
        """Convert a cell heading index to a true course, rad clockwise from north, in [0, 2 pi)."""
        psi = heading_to_radians(o)
        if self.rotation_deg == 0.0:
            return psi
        return np.asarray(np.mod(psi + math.radians(self.rotation_deg), 2.0 * math.pi))

    def heading_of_course(self, psi: ArrayLike) -> NDArray[np.int64]:
        """Convert a true course (rad clockwise from north) to the nearest cell heading 0..7."""
        if self.rotation_deg == 0.0:
            return radians_to_heading(psi)
        return radians_to_heading(np.asarray(psi, dtype=np.float64) - math.radians(
            self.rotation_deg))

    def cell_of(
        self, east: ArrayLike, north: ArrayLike
    ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Cell ``(x, y)`` containing points ``(east, north)`` in m (floor; may lie off the grid).

        Non-finite positions map to a cell far outside every flyable region.
        """
        s = self.cell_size_m
        e = np.asarray(east, dtype=np.float64)
        n = np.asarray(north, dtype=np.float64)
        if self.rotation_deg != 0.0:
            e, n = self._enu_to_grid(e, n)
        far = np.float64(-(2**40))
        fx = np.where(np.isfinite(e), np.floor(e / s), far)
        fy = np.where(np.isfinite(n), np.floor(n / s), far)
        return fx.astype(np.int64), fy.astype(np.int64)

    def layer_altitude(self, k: ArrayLike) -> NDArray[np.float64]:
        """``up`` (m) of altitude layer ``k``: ``base_altitude_m + k * layer_spacing_m``."""
        return self.base_altitude_m + np.asarray(k, dtype=np.float64) * self.layer_spacing_m

    def flyable_bounds(self) -> tuple[float, float, float, float]:
        """``(east_min, east_max, north_min, north_max)`` in m of area-plus-margin.

        For a rotated grid, the ENU rectangle around the turned area-plus-margin.
        """
        s, m = self.cell_size_m, self.area.margin
        if self.rotation_deg == 0.0:
            return (-m * s, (self.area.lx + m) * s, -m * s, (self.area.ly + m) * s)
        gx = np.array([-m, self.area.lx + m, self.area.lx + m, -m], dtype=np.float64) * s
        gy = np.array([-m, -m, self.area.ly + m, self.area.ly + m], dtype=np.float64) * s
        e, n = self._grid_to_enu(gx, gy)
        return (float(e.min()), float(e.max()), float(n.min()), float(n.max()))

    def in_flyable(self, east: ArrayLike, north: ArrayLike) -> NDArray[np.bool_]:
        """Whether points (m) lie inside area-plus-margin (False for non-finite points).

        Blocked cells count as inside: flying over one is an airspace violation, not a loss.
        """
        x, y = self.cell_of(east, north)
        return np.asarray(self.area.in_region(x, y))

    def to_geodetic(
        self, east: ArrayLike, north: ArrayLike, up: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """ENU (m) -> latitude, longitude (deg), altitude (m)."""
        lat, lon, alt = self.local.to_geodetic(
            np.asarray(east, dtype=np.float64),
            np.asarray(north, dtype=np.float64),
            np.asarray(up, dtype=np.float64),
        )
        return np.asarray(lat), np.asarray(lon), np.asarray(alt)

    def to_enu(
        self, lat: ArrayLike, lon: ArrayLike, alt: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Latitude, longitude (deg), altitude (m) -> ENU (m)."""
        e, n, u = self.local.to_enu(
            np.asarray(lat, dtype=np.float64),
            np.asarray(lon, dtype=np.float64),
            np.asarray(alt, dtype=np.float64),
        )
        return np.asarray(e), np.asarray(n), np.asarray(u)

    def cell_to_geodetic(
        self, x: ArrayLike, y: ArrayLike, layer: ArrayLike = 0
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Cell centre at altitude layer ``layer`` -> latitude, longitude (deg), altitude (m)."""
        e, n = self.cell_centre(x, y)
        return self.to_geodetic(e, n, np.broadcast_to(self.layer_altitude(layer), e.shape))

    def geodetic_to_cell(
        self, lat: ArrayLike, lon: ArrayLike, alt: ArrayLike
    ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Latitude, longitude (deg), altitude (m) -> the cell under that point."""
        e, n, _ = self.to_enu(lat, lon, alt)
        return self.cell_of(e, n)
