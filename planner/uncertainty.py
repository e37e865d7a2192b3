"""The uncertainty map (paper Sec. 4.1, Eqs. 2-3): one ``(lx, ly)`` float64 array of searched cells.

``z[x, y]`` in ``[0, 1]`` is the ignorance about cell ``(x, y)``; ``m`` simultaneous scans
multiply it by ``eta**m``. Margin cells carry no uncertainty and are never scanned.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from planner.viability import Area


def check_eta(eta: float) -> float:
    """Validate the uncertainty reduction rate ``eta`` in (0, 1] and return it as float."""
    if not 0.0 < eta <= 1.0:
        raise ValueError(f"eta must lie in (0, 1], got {eta}")
    return float(eta)


def check_threshold(C: float) -> float:
    """Validate the full-search threshold ``C`` in (0, 1) and return it as float."""
    if not 0.0 < C < 1.0:
        raise ValueError(f"C must lie in (0, 1), got {C}")
    return float(C)


def initial_map(
    area: Area, C: float, prior: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """Build the a priori map ``z(0)``, ``(lx, ly)``: ones, or a copy of ``prior`` (in [C, 1]).

    Cells of no interest are given as ``C`` in ``prior`` (paper Sec. 4.1).
    """
    C = check_threshold(C)
    if prior is None:
        return np.ones((area.lx, area.ly), dtype=np.float64)
    z = np.array(prior, dtype=np.float64)
    if z.shape != (area.lx, area.ly):
        raise ValueError(f"prior must have shape {(area.lx, area.ly)} (lx, ly), got {z.shape}")
    if not np.all(np.isfinite(z)) or z.min() < C or z.max() > 1.0:
        raise ValueError(
            f"prior values must lie in [C, 1] = [{C}, 1], got min {z.min()} and max {z.max()}"
        )
    return z


def visit_counts(
    area: Area,
    x: NDArray[np.int64],
    y: NDArray[np.int64],
    alive: NDArray[np.bool_] | None = None,
) -> NDArray[np.int64]:
    """Count live vehicles in each searched cell, shape ``(lx, ly)``; margin cells ignored."""
    x, y = np.asarray(x, dtype=np.int64).ravel(), np.asarray(y, dtype=np.int64).ravel()
    keep = area.inside(x, y)
    if alive is not None:
        keep &= np.asarray(alive, dtype=bool).ravel()
    flat = x[keep] * area.ly + y[keep]
    return np.bincount(flat, minlength=area.n_cells).reshape(area.lx, area.ly)


def scan(z: NDArray[np.float64], counts: NDArray[np.int64], eta: float) -> NDArray[np.float64]:
    """Return ``z * eta**counts``: the map after ``counts`` simultaneous scans (Eqs. 2-3)."""
    return np.asarray(z * np.power(check_eta(eta), counts), dtype=np.float64)


def scan_cells(z: NDArray[np.float64], flat: NDArray[np.int64], eta: float) -> NDArray[np.float64]:
    """Scan like :func:`scan`, scans given as flat cell indices ``x * ly + y`` (repeats allowed).

    Touches only the scanned cells, which is what the team step uses on large maps.
    """
    out = z.copy()
    cells, m = np.unique(np.asarray(flat, dtype=np.int64), return_counts=True)
    out.ravel()[cells] *= np.power(eta, m)
    return out


def total_uncertainty(z: NDArray[np.float64]) -> float:
    """Total uncertainty ``Z(t) = sum z`` (Eq. 6)."""
    return float(np.sum(z))


def certainty(z: NDArray[np.float64], z0_total: float) -> float:
    """Certainty ``1 - Z(t) / Z(0)`` given the initial total ``z0_total`` (> 0)."""
    if z0_total <= 0.0:
        raise ValueError(f"initial total uncertainty must be > 0, got {z0_total}")
    return 1.0 - total_uncertainty(z) / z0_total


def fully_searched(z: NDArray[np.float64], C: float) -> NDArray[np.bool_]:
    """Mask of fully searched cells, ``z <= C`` (Sec. 6)."""
    return np.asarray(z <= C)


def normalise_poc(
    poc: NDArray[np.float64], of_interest: NDArray[np.bool_]
) -> NDArray[np.float64]:
    """Containment map ``(lx, ly)`` scaled to sum 1 over the cells of interest (0 elsewhere).

    Raises ValueError for negative or non-finite values, or no mass on a cell of interest.
    """
    p = np.asarray(poc, dtype=np.float64)
    if p.shape != of_interest.shape:
        raise ValueError(f"POC map must have shape {of_interest.shape} (lx, ly), got {p.shape}")
    if not np.all(np.isfinite(p)) or p.min() < 0.0:
        raise ValueError("POC values must be finite and >= 0")
    p = np.where(of_interest, p, 0.0)
    total = float(p.sum())
    if total <= 0.0:
        raise ValueError("POC map puts no probability on any cell of interest")
    return np.asarray(p / total, dtype=np.float64)


def probability_of_success(z: NDArray[np.float64], poc: NDArray[np.float64]) -> float:
    """Cumulative ``POS(t) = sum_i POC_i (1 - z_i(t))`` (docs/model/places.md)."""
    return float(np.sum(poc * (1.0 - z)))
