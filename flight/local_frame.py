"""Local east-north-up frame anchored at a geodetic origin (WGS84), via pymap3d.

The one place geodetic conversion is written; the bridge reuses it. East, north, up are
metres from the origin ``(lat0_deg, lon0_deg, alt0_m)`` (alt0 is height above the WGS84
ellipsoid); latitude and longitude are degrees.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeVar

import numpy as np
import pymap3d
from numpy.typing import NDArray

Coord = TypeVar("Coord", float, NDArray[np.float64])


@dataclass(frozen=True)
class LocalFrame:
    """ENU frame at ``lat0_deg``, ``lon0_deg`` (degrees), ``alt0_m`` (m, ellipsoid height)."""

    lat0_deg: float
    lon0_deg: float
    alt0_m: float = 0.0

    def __post_init__(self) -> None:
        if not -90.0 < self.lat0_deg < 90.0:
            raise ValueError(f"lat0_deg must be in (-90, 90), got {self.lat0_deg}")
        if not -180.0 <= self.lon0_deg <= 180.0:
            raise ValueError(f"lon0_deg must be in [-180, 180], got {self.lon0_deg}")

    def to_enu(self, lat: Coord, lon: Coord, alt: Coord) -> tuple[Coord, Coord, Coord]:
        """Geodetic (deg, deg, m) to local (east, north, up) in m; scalars or equal-shape arrays."""
        e, n, u = pymap3d.geodetic2enu(
            lat, lon, alt, self.lat0_deg, self.lon0_deg, self.alt0_m, deg=True
        )
        return _like(lat, e), _like(lat, n), _like(lat, u)

    def to_geodetic(self, east: Coord, north: Coord, up: Coord) -> tuple[Coord, Coord, Coord]:
        """Local (east, north, up) in m to geodetic (lat deg, lon deg, alt m)."""
        lat, lon, alt = pymap3d.enu2geodetic(
            east, north, up, self.lat0_deg, self.lon0_deg, self.alt0_m, deg=True
        )
        return _like(east, lat), _like(east, lon), _like(east, alt)


def _like(template: Coord, value: object) -> Coord:
    """Return ``value`` as a float when ``template`` is a scalar, else as a float64 array."""
    if np.ndim(template) == 0:
        return float(value)  # type: ignore[arg-type,return-value]
    return np.asarray(value, dtype=np.float64)  # type: ignore[return-value]
