"""Analytic references: cell-centre polygons rounded by constant-bank arcs.

A route of 45-degree turns (``flight.routes`` conventions: headings 0..7 clockwise from north,
turns in {-1, 0, 1}) flown at constant airspeed ``V`` and altitude; each corner is rounded by
an arc of radius ``R = V**2 / (g tan(bank))`` tangent to both edges, flown at constant bank,
and the rest is straight, wings level. Used to test and benchmark tracking independently of
the trajectory generator.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from flight.envelope import turn_radius
from flight.reference import Reference
from flight.routes import DIRS


def arc_reference(
    turns: NDArray[np.int64] | list[int],
    cell_m: float,
    airspeed_mps: float,
    bank_rad: float,
    *,
    up_m: float,
    start: tuple[float, float] = (0.0, 0.0),
    heading_index: int = 0,
    t0: float = 0.0,
    dt_s: float = 0.1,
) -> Reference:
    """Build the reference through the cell-centre polygon of ``turns`` (k,), arcs at corners.

    The polygon starts at ``start`` (m), first edge along ``heading_index`` turned by
    ``turns[0]``; the turn ``turns[i]`` (i >= 1) happens at the end of edge ``i - 1``. Edges
    are one cell (``cell_m``) straight or ``sqrt(2)`` cells diagonal. Raises ValueError if an
    edge is too short for its arcs (cell smaller than ``min_cell_size``). Sampled every
    ``dt_s`` s from ``t0``.
    """
    u = np.asarray(turns, dtype=np.int64)
    if u.ndim != 1 or u.size < 1 or np.any(np.abs(u) > 1):
        raise ValueError(f"turns must be a non-empty 1-D array of -1, 0, 1, got {turns!r}")
    radius = turn_radius(airspeed_mps, bank_rad)
    tangent = radius * math.tan(math.pi / 8.0)
    headings = (heading_index + np.cumsum(u)) % 8
    pieces = _pieces(u, headings, cell_m, radius, tangent, bank_rad, airspeed_mps)
    total = sum(length for length, _ in pieces)
    n = math.floor(total / airspeed_mps / dt_s) + 1
    s_all = np.arange(n, dtype=np.float64) * dt_s * airspeed_mps
    psi0 = math.atan2(DIRS[headings[0], 0], DIRS[headings[0], 1])
    east, north, psi, bank = _sample(pieces, s_all, start, psi0, bank_rad)
    return Reference(
        t=t0 + s_all / airspeed_mps,
        east=east,
        north=north,
        up=np.full(n, float(up_m)),
        heading=np.mod(psi, 2.0 * math.pi),
        bank=bank,
        airspeed=np.full(n, float(airspeed_mps)),
    )


def _pieces(
    u: NDArray[np.int64], headings: NDArray[np.int64], cell_m: float, radius: float,
    tangent: float, bank_rad: float, airspeed_mps: float,
) -> list[tuple[float, float]]:
    """Cut the polygon into pieces: (length m, signed curvature 1/m; positive turns right)."""
    pieces: list[tuple[float, float]] = []
    k = u.size
    for i in range(k):
        edge = cell_m * (math.sqrt(2.0) if headings[i] % 2 else 1.0)
        cut_in = tangent if i > 0 and u[i] != 0 else 0.0
        cut_out = tangent if i + 1 < k and u[i + 1] != 0 else 0.0
        straight = edge - cut_in - cut_out
        if straight < -1e-6 * cell_m:
            raise ValueError(
                f"cell {cell_m:.1f} m too small for {math.degrees(bank_rad):.1f} deg bank at "
                f"{airspeed_mps:.1f} m/s (edge {i} short by {-straight:.2f} m)"
            )
        pieces.append((max(straight, 0.0), 0.0))
        if i + 1 < k and u[i + 1] != 0:
            pieces.append((radius * math.pi / 4.0, float(u[i + 1]) / radius))
    return pieces


def _sample(
    pieces: list[tuple[float, float]], s_all: NDArray[np.float64], start: tuple[float, float],
    psi0: float, bank_rad: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """East, north, heading and bank at path lengths ``s_all`` (m) along ``pieces``."""
    n = s_all.size
    east = np.empty(n)
    north = np.empty(n)
    psi = np.empty(n)
    bank = np.zeros(n)
    e0, n0 = float(start[0]), float(start[1])
    s0 = 0.0
    for length, kappa in pieces:
        sel = (s_all >= s0) & (s_all <= s0 + length)
        ds = s_all[sel] - s0
        if kappa == 0.0:
            east[sel] = e0 + ds * math.sin(psi0)
            north[sel] = n0 + ds * math.cos(psi0)
            psi[sel] = psi0
            e1, n1, psi1 = e0 + length * math.sin(psi0), n0 + length * math.cos(psi0), psi0
        else:
            r = 1.0 / kappa  # signed: positive turns right (clockwise)
            ce, cn = e0 + r * math.cos(psi0), n0 - r * math.sin(psi0)
            ang = psi0 + ds * kappa
            east[sel] = ce - r * np.cos(ang)
            north[sel] = cn + r * np.sin(ang)
            psi[sel] = ang
            bank[sel] = math.copysign(bank_rad, kappa)
            psi1 = psi0 + length * kappa
            e1, n1 = ce - r * math.cos(psi1), cn + r * math.sin(psi1)
        e0, n0, psi0, s0 = e1, n1, psi1, s0 + length
    return east, north, psi, bank
