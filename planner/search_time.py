"""Search-time bounds of the cellular search (paper Sec. 6): Eq. 11 and Eq. 18 (Prop. 4).

Eq. 11, the strategy-independent lower bound on the search time, and Eq. 18, the upper bound
of Prop. 4, both as whole steps computed exactly in integers (Eq. 18 is astronomically large:
about 1.98e34 for the paper's setting, and beyond any float for big areas); the scans a cell
needs to reach a certainty, and the scan-count bound of a team.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Final

import numpy as np
from numpy.typing import NDArray

from planner.viability import Area

LAMBDA: Final = math.ceil(40 / 3)
"""``lambda = ceil(40/3) = 14`` of Prop. 4 (Eq. 18)."""

PROP3_SLACK: Final = 8
"""The ``+ 8`` of Prop. 3 (Eq. 13): the most extra moves the turn rule is claimed to cost."""


def _check_sensor(eta: float, C: float) -> None:
    if not 0.0 < eta < 1.0:
        raise ValueError(
            f"eta must be in (0, 1) for a finite search time, got {eta!r} "
            "(eta = 1 means a scan never lowers uncertainty)"
        )
    if not 0.0 < C < 1.0:
        raise ValueError(f"C must be in (0, 1), got {C!r}")


def scans_to_full_search(eta: float, C: float, z0: float = 1.0) -> int:
    """Fewest scans ``m`` with ``z0 * eta**m <= C`` (``T_c = ceil(log_eta C)`` for ``z0 = 1``).

    Exact at integer logarithms: the values are taken as the decimals they print as (``0.1``
    is 1/10) and compared in rational arithmetic, so ``eta = 0.5, C = 0.25`` gives 2 and
    ``eta = 0.1, C = 0.001`` gives 3, where a float ``log`` or power can be one off.
    "Fully searched" is ``z <= C`` (docs/model/world.md, "Uncertainty map").
    """
    _check_sensor(eta, C)
    if not C <= z0 <= 1.0:
        raise ValueError(f"initial uncertainty z0 must be in [C, 1] = [{C}, 1], got {z0!r}")
    e, c, z = (Fraction(repr(float(v))) for v in (eta, C, z0))
    if z <= c:
        return 0
    m = max(1, math.ceil(math.log(C / z0) / math.log(eta)) - 1)
    while m > 1 and z * e ** (m - 1) <= c:
        m -= 1
    while z * e**m > c:
        m += 1
    return m


def _check_team(n_vehicles: int) -> None:
    if isinstance(n_vehicles, bool) or not isinstance(n_vehicles, int | np.integer):
        raise TypeError(f"n_vehicles must be an int, got {n_vehicles!r}")
    if n_vehicles < 1:
        raise ValueError(f"n_vehicles must be >= 1, got {n_vehicles}")


def _ceil_div(num: int, den: int) -> int:
    return -(-num // den)


def lower_bound_steps(
    area: Area,
    n_vehicles: int,
    eta: float,
    C: float,
    prior: NDArray[np.float64] | int | None = None,
) -> int:
    """Eq. 11: ``t_s >= (A - I) / N * ceil(log_eta C)``, rounded up to whole steps.

    ``prior`` is either ``I``, the count of cells of no interest (start at ``C``, need no
    scan), or an ``(lx, ly)`` map of start values in ``[C, 1]``; ``None`` means ``I = 0``.
    With a map, each cell needs ``scans_to_full_search(eta, C, z0)`` scans, which is Eq. 11's
    ``T_c`` for cells at 1 and 0 for cells at ``C``; for values in between (not covered by the
    paper) this keeps the bound valid. Rounding: the search time is a whole number of steps,
    so the bound is ``ceil(total scans / N)``; for the paper's setting (400 cells, N = 15,
    ``T_c = 6``) the quotient is exactly 160, so the golden value does not depend on it.
    """
    _check_team(n_vehicles)
    t_c = scans_to_full_search(eta, C)
    if prior is None:
        scans = area.n_cells * t_c
    elif isinstance(prior, int | np.integer) and not isinstance(prior, bool):
        if not 0 <= prior <= area.n_cells:
            raise ValueError(
                f"no-interest cell count I must be in [0, {area.n_cells}], got {prior}"
            )
        scans = (area.n_cells - int(prior)) * t_c
    else:
        z0 = np.asarray(prior, dtype=np.float64)
        if z0.shape != (area.lx, area.ly):
            raise ValueError(
                f"prior map must have shape (lx, ly) = {(area.lx, area.ly)}, got {z0.shape}"
            )
        if not np.all((z0 >= C) & (z0 <= 1.0)):
            raise ValueError(f"prior map values must lie in [C, 1] = [{C}, 1]")
        values, counts = np.unique(z0, return_counts=True)
        scans = sum(
            int(n) * scans_to_full_search(eta, C, float(v))
            for v, n in zip(values, counts, strict=True)
        )
    return _ceil_div(scans, int(n_vehicles))


def upper_bound_steps(area: Area, n_vehicles: int, eta: float, C: float) -> int:
    """Eq. 18 (Prop. 4): ``t_s <= A * lambda**(L+8) / N * ceil(log_eta C)``, whole steps.

    ``lambda = ceil(40/3) = 14``, ``L = max(lx, ly)``, ``A = lx * ly`` (all cells, as in the
    paper). Computed exactly with Python integers, so it never overflows; rounded up.
    ``float()`` of it gives 1.9756e+34 for the paper's setting (20 x 20, N = 15).
    """
    _check_team(n_vehicles)
    t_c = scans_to_full_search(eta, C)
    big_l = max(area.lx, area.ly)
    return _ceil_div(area.n_cells * LAMBDA ** (big_l + PROP3_SLACK) * t_c, int(n_vehicles))


def search_time_bounds(
    area: Area,
    n_vehicles: int,
    eta: float,
    C: float,
    prior: NDArray[np.float64] | int | None = None,
) -> dict[str, int]:
    """Eqs. 11 and 18 for a scenario as ``{"lower_bound_steps", "upper_bound_steps"}`` (steps).

    ``prior`` as in :func:`lower_bound_steps` (count ``I`` or ``(lx, ly)`` start-value map).
    Both values are exact Python ints (the upper one may have hundreds of digits).
    """
    return {
        "lower_bound_steps": lower_bound_steps(area, n_vehicles, eta, C, prior),
        "upper_bound_steps": upper_bound_steps(area, n_vehicles, eta, C),
    }


def scans_to_certainty(z0: NDArray[np.float64], eta: float, level: float) -> int | None:
    """Fewest scans after which certainty ``1 - Z / Z(z0)`` can reach ``level`` (a fraction).

    Each scan multiplies one cell's ``z`` by ``eta``, removing ``(1 - eta) z``; since a cell's
    successive gains shrink, scanning the cell of largest ``z`` each time is optimal, so the
    count is the length of the shortest prefix of all cells' gains ``(1 - eta) z0 eta**k``,
    sorted largest first, whose sum reaches ``level * Z0``. Any strategy needs at least that
    many scans of searched cells. None when ``eta = 1`` (no scan removes anything).
    """
    z = np.asarray(z0, dtype=np.float64).ravel()
    total = float(z.sum())
    if eta >= 1.0 or total <= 0.0:
        return None if level > 0 else 0
    need = level * total * (1.0 - 1e-12)  # the map's own rounding at an exact boundary
    k = np.arange(1, max(2, math.ceil(math.log(1e-15) / math.log(eta))) + 1)
    remaining = z[:, None] * np.power(eta, k)[None, :]
    gains = np.sort(np.concatenate([z[:, None] - remaining[:, :1],
                                    remaining[:, :-1] - remaining[:, 1:]], axis=1).ravel())[::-1]
    reached = np.flatnonzero(np.cumsum(gains) >= need)
    return int(reached[0]) + 1 if reached.size else None


def scan_bound_steps(
    z0: NDArray[np.float64], eta: float, level: float, live: NDArray[np.int64]
) -> int | None:
    """First step ``t`` by which the team could have made :func:`scans_to_certainty` scans.

    ``live`` (steps + 1,): vehicles alive at each step ``0 .. steps`` (the start scan at 0
    included), each scanning at most one cell per step. None if the count is not reachable.
    """
    need = scans_to_certainty(z0, eta, level)
    if need is None:
        return None
    capacity = np.cumsum(np.asarray(live, dtype=np.int64))
    reached = np.flatnonzero(capacity >= need)
    return int(reached[0]) if reached.size else None
