"""Flight envelopes and the geometry of turning through cells.

A coordinated level turn at airspeed ``V`` and bank ``phi`` has radius
``R = V**2 / (g tan(phi))``. Cell paths turn 45 degrees per cell at most, so each corner of the
cell-centre polygon is rounded by an arc whose tangent points lie ``R tan(22.5 deg)`` either
side of the corner; two consecutive turns fit when the edge between them (one cell ``s`` for a
straight edge, ``s sqrt(2)`` for a diagonal one) is at least ``2 R tan(22.5 deg)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

G0 = 9.80665
"""Standard gravity, m/s^2."""


@dataclass(frozen=True)
class Envelope:
    """Manoeuvre limits of one aircraft model, SI units (rad, m/s)."""

    model: str
    bank_max_rad: float
    bank_rate_max_rad_s: float
    v_min_mps: float
    v_max_mps: float
    v_cruise_mps: float
    load_factor_max: float

    def __post_init__(self) -> None:
        if not 0.0 < self.bank_max_rad < math.pi / 2:
            raise ValueError(f"bank_max_rad must be in (0, pi/2), got {self.bank_max_rad}")
        if not 0.0 < self.v_min_mps < self.v_cruise_mps <= self.v_max_mps:
            raise ValueError(
                "speeds must satisfy 0 < v_min < v_cruise <= v_max, got "
                f"{self.v_min_mps}, {self.v_cruise_mps}, {self.v_max_mps}"
            )
        if self.load_factor_max <= 1.0:
            raise ValueError(f"load_factor_max must exceed 1, got {self.load_factor_max}")

    @property
    def bank_for_load_limit_rad(self) -> float:
        """Largest level-turn bank the load-factor limit allows: ``acos(1 / n_max)``."""
        return math.acos(1.0 / self.load_factor_max)

    @property
    def usable_bank_rad(self) -> float:
        """Bank limit respecting both the bank and the load-factor limits."""
        return min(self.bank_max_rad, self.bank_for_load_limit_rad)


def turn_radius(v_mps: float, bank_rad: float) -> float:
    """Radius (m) of a coordinated level turn: ``R = V**2 / (g tan(bank))``."""
    if bank_rad <= 0.0:
        raise ValueError(f"bank must be positive to turn, got {bank_rad} rad")
    return v_mps**2 / (G0 * math.tan(bank_rad))


def min_cell_size(v_mps: float, bank_rad: float, diagonal: bool = False) -> float:
    """Smallest cell size (m) at which a 45-degree turn in every cell is flyable.

    Straight (axis-aligned) edges are one cell long, diagonal edges ``sqrt(2)`` cells; the edge
    must hold two tangent lengths ``R tan(22.5 deg)``.
    """
    edge = 2.0 * turn_radius(v_mps, bank_rad) * math.tan(math.pi / 8.0)
    return edge / math.sqrt(2.0) if diagonal else edge
