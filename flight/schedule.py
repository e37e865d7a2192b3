"""Flight-time schedule physics: step speeds, the straight-to-diagonal lag, and cell sizes.

Flight time (decision, docs/model/flight.md): one planner step lasts ``dt`` seconds, by default
``cell / V``, so a straight step is flown at the nominal ground speed ``V``. A diagonal step is
``sqrt(2)`` longer and is kept on schedule by the trajectory generator, which schedules
airspeed up towards ``sqrt(2) V`` and may place the aircraft anywhere inside each cell's
tolerance box at the scan instant (corners are cut). Hence ``V`` must leave room on both sides:
``V >= v_min (1 + stall margin)`` and ``sqrt(2) V <= v_max`` for every aircraft. By default
``V`` sits symmetrically in the band, ``V = (v_low + v_max) / (1 + sqrt(2))``, so the straight
speed is as far above the low limit as the diagonal one is below the high limit, but no faster
than lets the schedule survive a switch from straight to diagonal steps: speeding up from ``V``
to ``sqrt(2) V`` at the generator's acceleration limit ``a`` leaves the aircraft
``((sqrt(2) - 1) V)**2 / (2 a)`` behind schedule, which must fit in the waypoint box (measured:
above that, sustained diagonal runs after straight ones are where scheduled visits are missed).

Wind (decision): steps are timed over the ground, so ``V`` is a ground speed. The trajectory
generator plans in the steady wind (the forecast; turbulence is left to the autopilot), so a
step flown downwind takes ``W`` less airspeed and one flown upwind ``W`` more: the band ``V``
must fit in narrows by the wind speed at both ends (:func:`schedule_band`). The turn geometry
needs no wind term: at a given ground speed and bank a turn's ground radius is
``Vg**2 / (g tan(bank))`` flying up- or downwind, and only about ``(W / V)**2 / 2`` wider across.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from flight.envelope import Envelope, min_cell_size
from flight.trajectory_settings import FlightLimits, TrajectorySettings

STALL_MARGIN = 0.2
"""Airspeed is kept at or above ``v_min * (1 + STALL_MARGIN)`` (the trajectory generator's)."""

ACCEL_MPS2 = 1.0
"""Longitudinal acceleration the trajectory generator may schedule, m/s^2 (about 0.1 g)."""

DIAGONAL = math.sqrt(2.0)
"""Length of a diagonal step in cells."""

FLOWN_TRAJECTORY = TrajectorySettings(
    time_budget_s=2.0, accel_max_mps2=ACCEL_MPS2, max_iter=400, max_box_miss_m=25.0,
    compiled=True,
)
"""Trajectory-generator settings of flown runs.

A generous time budget: a mission is simulated, not flown in real time, and a wall-clock
fallback would make runs depend on machine load (a run must be a function of its seed).
``accel_max_mps2`` 1 m/s^2 (about 0.1 g, a light aircraft's excess thrust at cruise) lets the
speed schedule follow straight/diagonal steps; ``max_box_miss_m`` accepts a solution up to 25 m
outside its box, which with the default box (``tolerance_share`` 0.6 of half a cell: 90 m of
150 m in a 300 m cell) still leaves 35 m of tracking error before the aircraft would be in
another cell; missing by more falls back to the generator's safe pursuit reference.
``compiled``: flown runs solve thousands of times, so the problem is compiled once per machine
(:mod:`flight.solver_cache`).
"""


def planning_bank_rad(
    envelope: Envelope, settings: TrajectorySettings = FLOWN_TRAJECTORY
) -> float:
    """Bank (rad) the trajectory generator plans references to for ``envelope``.

    ``settings.bank_share`` of the usable bank (the rest is the autopilot's room to correct),
    i.e. :meth:`flight.trajectory_settings.FlightLimits.from_envelope`'s ``bank_max_rad``. Cells
    are sized for this bank; realised banks are still checked against the envelope's usable bank.
    """
    return FlightLimits.from_envelope(envelope, settings).bank_max_rad


def speed_band(envelopes: Sequence[Envelope]) -> tuple[float, float]:
    """``(lowest, highest)`` airspeed (m/s) every envelope can hold, the stall margin kept."""
    lo = max(e.v_min_mps * (1.0 + STALL_MARGIN) for e in envelopes)
    hi = min(e.v_max_mps for e in envelopes)
    return lo, hi


def schedule_band(band: tuple[float, float], wind_mps: float) -> tuple[float, float]:
    """``(lowest, highest)`` ground speed (m/s) the step schedule may ask in a steady wind.

    A step is timed over the ground, so in a steady wind ``W`` a step flown downwind needs
    ``W`` less airspeed and one flown upwind ``W`` more: the airspeed ``band`` narrows by ``W``
    at both ends.
    """
    return band[0] + wind_mps, band[1] - wind_mps


def smallest_cell(v_mps: float, bank_rad: float) -> float:
    """Smallest cell (m) for a 45-degree turn per cell, straights at ``V``, diagonals ``sqrt(2) V``.

    The larger of :func:`flight.envelope.min_cell_size` for a straight edge flown at ``V`` and
    for a diagonal edge flown at ``sqrt(2) V`` (the speed the schedule asks for there).
    """
    return max(min_cell_size(v_mps, bank_rad), min_cell_size(DIAGONAL * v_mps, bank_rad, True))


def derived_airspeed(lo: float, hi: float, tolerance_share: float, cell_m: float) -> float:
    """Default nominal airspeed (m/s) in the band ``[lo, hi]`` for a cell of ``cell_m`` m.

    The band-centred ``(lo + hi) / (1 + sqrt(2))``, capped where :func:`schedule_lag` equals
    the box half-width ``tolerance_share * cell_m / 2``, and never below ``lo``.
    """
    centred = (lo + hi) / (1.0 + DIAGONAL)
    box = tolerance_share * 0.5 * cell_m
    lag_cap = math.sqrt(2.0 * ACCEL_MPS2 * box) / (DIAGONAL - 1.0)
    return max(lo, min(centred, lag_cap))


def schedule_lag(v_mps: float) -> float:
    """Distance (m) behind schedule after a switch from straight to diagonal steps.

    Speeding up from ``V`` to ``sqrt(2) V`` at :data:`ACCEL_MPS2`: ``((sqrt(2) - 1) V)**2 / (2 a)``.
    """
    return ((DIAGONAL - 1.0) * v_mps) ** 2 / (2.0 * ACCEL_MPS2)


def schedule_cell(v_mps: float, tolerance_share: float) -> float:
    """Smallest cell (m) whose waypoint box (``tolerance_share`` of half a cell) holds that lag."""
    return 2.0 * schedule_lag(v_mps) / tolerance_share


def smallest_cell_for(
    bank_rad: float, band: tuple[float, float], tolerance_share: float,
    airspeed_mps: float | None,
) -> float:
    """Smallest cell size (m) whose turns at ``bank_rad`` and schedule lag fit.

    ``band``: the schedule band; ``airspeed_mps``: the given nominal speed, or None for the
    derived one, which itself depends on the cell, so this is found by bisection on
    ``cell >= max(turn geometry, schedule lag)`` at ``V(cell)``.
    """
    lo, hi = band

    def fits(cell: float) -> bool:
        v = (airspeed_mps if airspeed_mps is not None
             else derived_airspeed(lo, hi, tolerance_share, cell))
        return cell >= max(smallest_cell(v, bank_rad), schedule_cell(v, tolerance_share)) * (
            1 - 1e-9)

    a, b = 1.0, 1.0e5
    for _ in range(60):
        mid = 0.5 * (a + b)
        a, b = (a, mid) if fits(mid) else (mid, b)
    return b
