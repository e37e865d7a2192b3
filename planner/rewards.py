"""Two-step rewards of a candidate cell (paper Sec. 5.1, Eqs. 7-8), vectorized over any shape."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def greedy_reward(z_k: ArrayLike, eta: float) -> NDArray[np.float64]:
    """Greedy estimate ``(1 - eta) z(k, t)``: the whole first-scan gain, ignoring others."""
    return np.asarray((1.0 - eta) * np.asarray(z_k, dtype=np.float64))


def cooperative_reward(
    z_k: ArrayLike, nu1: ArrayLike, nu2: ArrayLike, eta: float
) -> NDArray[np.float64]:
    """Eq. 7 (true ``nu2``) / Eq. 8 (predicted): ``eta**nu1 (1 - eta**nu2) / nu2 * z(k, t)``.

    ``nu1``: vehicles in ``k`` at ``t+1``; ``nu2`` (>= 1, may be fractional when predicted):
    vehicles in ``k`` at ``t+2`` including this one.
    """
    z = np.asarray(z_k, dtype=np.float64)
    n1 = np.asarray(nu1, dtype=np.float64)
    n2 = np.asarray(nu2, dtype=np.float64)
    return np.asarray(np.power(eta, n1) * (1.0 - np.power(eta, n2)) / n2 * z)
