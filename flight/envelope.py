"""Flight envelopes and the geometry of turning through cells.

A coordinated level turn at airspeed ``V`` and bank ``phi`` has radius
``R = V**2 / (g tan(phi))``. Cell paths turn 45 degrees per cell at most, so each corner of the
cell-centre polygon is rounded by an arc whose tangent points lie ``R tan(22.5 deg)`` either
side of the corner; two consecutive turns fit when the edge between them (one cell ``s`` for a
straight edge, ``s sqrt(2)`` for a diagonal one) is at least ``2 R tan(22.5 deg)``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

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


@dataclass(frozen=True)
class TrimRange:
    """Level-flight speeds measured by trimming a JSBSim model (true airspeed, m/s).

    ``v_low_mps`` is the lowest airspeed at which level trim succeeds (power on, clean), an
    upper estimate of the stall speed; ``alpha_low_rad`` is the angle of attack there, used as
    the stall angle of attack; ``v_high_mps`` is the highest level-trim speed at full power.
    Measured at ``altitude_m`` above sea level.
    """

    model: str
    v_low_mps: float
    alpha_low_rad: float
    v_high_mps: float
    altitude_m: float


@dataclass(frozen=True)
class _ModelLimits:
    """The documented (not measured) part of a supported model's envelope."""

    bank_max_deg: float
    bank_rate_max_deg_s: float
    load_factor_max: float
    v_cruise_mps: float
    v_cap_mps: float


MEASURE_ALTITUDE_M = 500.0
"""Altitude (m above sea level) of the trim sweeps that measure the speed range."""

_LIMITS: dict[str, _ModelLimits] = {
    # Cessna 172 (normal category, +3.8 g): gentle 45 deg bank for a training aircraft, Vne 158 kt.
    "c172x": _ModelLimits(45.0, 30.0, 3.8, 50.0, 81.0),
    # Beechcraft T-6A Texan II (aerobatic trainer, +7 g), max operating 316 kt.
    "t6texan2": _ModelLimits(60.0, 45.0, 7.0, 90.0, 160.0),
    # Cessna T-37 jet trainer (+6.67 g), cruise ~ 235 kt; speed capped at 180 m/s (Vne ~ 360 kt).
    "T37": _ModelLimits(60.0, 45.0, 6.67, 120.0, 180.0),
}
_GENERIC = _ModelLimits(30.0, 15.0, 2.5, math.nan, math.nan)

SUPPORTED_MODELS: tuple[str, ...] = tuple(_LIMITS)
"""Bundled JSBSim models that trim, fly and track references in this project's tests."""

UNTRIMMED_MODELS: frozenset[str] = frozenset({
    "B17", "C130", "F450", "J246", "L17", "L410", "Pterosaur", "SGS", "Short_S23", "Shuttle",
    "Submarine_Scout", "X15", "ZLT-NT", "ah1s", "ball", "ballx", "blank", "c310", "dr1", "f104",
    "f22", "fokker100", "fokker50", "minisgs", "mk82", "p51d", "paraglider", "pc7",
    "pogo-jsbsim", "sgs126", "sgs233", "weather-balloon", "wrightFlyer1903", "x24b",
})
"""Bundled models (jsbsim 1.3.3) that fail to load or trim level at any speed 15-400 m/s, as
measured by ``benchmarks/model_trims.py``; refused when a scenario is read, since finding out
takes JSBSim up to 2 minutes for some (B17)."""


def _trims(fdm: object, v_mps: float) -> float | None:
    """Angle of attack (rad) of a level trim at ``v_mps``, or None when trim fails."""
    from flight.models import TrimError, trim_level

    try:
        trim_level(fdm, 45.0, 8.0, MEASURE_ALTITUDE_M, 0.0, 0.0, v_mps)  # type: ignore[arg-type]
    except TrimError:
        return None
    return float(fdm["aero/alpha-rad"])  # type: ignore[index]


@functools.lru_cache(maxsize=32)
def measure_trim_range(model: str, aircraft_dir: str | None = None) -> TrimRange:
    """Measure a model's level-trim speed range by bisection on trims (cached per model).

    Scans up from 15 m/s by factors of 1.25 for a first trimmable speed, then bisects the low
    and high edges to 1 %. Takes well under a second for the bundled models.
    """
    from flight.models import make_fdm

    fdm = make_fdm(model, aircraft_dir)
    v, ok_v, ok_alpha = 15.0, None, None
    while v < 400.0:
        alpha = _trims(fdm, v)
        if alpha is not None:
            ok_v, ok_alpha = v, alpha
            break
        v *= 1.25
    if ok_v is None or ok_alpha is None:
        raise RuntimeError(f"model {model!r} trims in level flight at no speed 15-400 m/s")
    lo_fail, lo_ok, lo_alpha = ok_v / 1.25, ok_v, ok_alpha
    while lo_ok - lo_fail > 0.01 * lo_ok:
        mid = 0.5 * (lo_fail + lo_ok)
        alpha = _trims(fdm, mid)
        if alpha is None:
            lo_fail = mid
        else:
            lo_ok, lo_alpha = mid, alpha
    hi_ok, hi_fail = ok_v, ok_v * 1.25
    while hi_fail < 400.0 and _trims(fdm, hi_fail) is not None:
        hi_ok, hi_fail = hi_fail, hi_fail * 1.25
    while hi_fail - hi_ok > 0.01 * hi_ok:
        mid = 0.5 * (hi_ok + hi_fail)
        if _trims(fdm, mid) is None:
            hi_fail = mid
        else:
            hi_ok = mid
    return TrimRange(model, lo_ok, lo_alpha, hi_ok, MEASURE_ALTITUDE_M)


@functools.lru_cache(maxsize=512)
def trims_level_at(
    model: str, aircraft_dir: str | None, altitude_m: float, airspeed_mps: float
) -> bool:
    """Whether ``model`` trims level at ``airspeed_mps`` (true) ``altitude_m`` above sea level.

    The speed range of ``measure_trim_range`` holds at its altitude only: thin air raises the
    stall speed and lowers a piston engine's top speed. Each answer trims a freshly loaded
    model, so it does not depend on what was trimmed before (JSBSim's trim starts from the
    state the previous one left).
    """
    from flight.models import TrimError, make_fdm, trim_level

    fdm = make_fdm(model, aircraft_dir)
    try:
        trim_level(fdm, 45.0, 8.0, altitude_m, 0.0, 0.0, airspeed_mps)
    except TrimError:
        return False
    return True


def flies_level_at(
    models: tuple[str, ...], aircraft_dir: str | None, altitude_m: float,
    airspeeds: tuple[float, ...],
) -> bool:
    """Whether every one of ``models`` trims level at all ``airspeeds`` at ``altitude_m``."""
    return all(trims_level_at(m, aircraft_dir, altitude_m, v) for m in models for v in airspeeds)


LOSS_FLOOR_M = 20.0
"""Height above ground (m) below which an aircraft is lost (:class:`flight.aircraft.Aircraft`)."""

MIN_BASE_M = LOSS_FLOOR_M + 25.0
"""Lowest layer a flight may start in: the loss floor plus room for the altitude hold's
excursions (three c172x at 45 m flew the quickstart's first 25 steps without a loss)."""

LEVEL_FLOOR_M = 10.0
"""Lowest altitude (m) searched for level flight."""

LEVEL_CEILING_M = 12000.0
"""Highest altitude (m) searched for level flight."""


def level_band(
    models: tuple[str, ...], aircraft_dir: str | None, airspeeds: tuple[float, ...],
    near_m: float, step_m: float = 100.0,
) -> tuple[int, int] | None:
    """Altitudes (m, whole metres) near ``near_m`` between which all ``models`` fly level.

    Probes ``near_m``, then ever farther on either side (``step_m`` times 1, 2, 4, ...), then
    :data:`MEASURE_ALTITUDE_M` and every ``step_m`` from the floor up, within
    ``[LEVEL_FLOOR_M, LEVEL_CEILING_M]``, for an altitude where :func:`flies_level_at` holds;
    then bisects each edge of that band to 1 m. Both edges returned fly; None when no probe does.
    """
    def flies(alt: float) -> bool:
        return flies_level_at(models, aircraft_dir, float(alt), airspeeds)

    probes = [near_m] + [near_m + s * step_m * 2.0**k for k in range(8) for s in (-1, 1)]
    probes += [MEASURE_ALTITUDE_M, *np.arange(LEVEL_FLOOR_M, LEVEL_CEILING_M, step_m)]
    found = next((round(a) for a in probes
                  if LEVEL_FLOOR_M <= a <= LEVEL_CEILING_M and flies(round(a))), None)
    if found is None:
        return None
    return _edge(flies, found, -step_m), _edge(flies, found, step_m)


def _edge(flies: Callable[[float], bool], ok: int, step_m: float) -> int:
    """Last altitude (m, whole metres) that flies going from ``ok`` in ``step_m``'s direction."""
    bound = LEVEL_CEILING_M if step_m > 0 else LEVEL_FLOOR_M
    bad: int | None = None
    k = 0
    while bad is None:
        nxt = round(ok + step_m * 2.0**k)
        if (nxt - bound) * step_m >= 0:
            nxt = round(bound)
            if nxt == ok or flies(nxt):
                return nxt
            bad = nxt
        elif flies(nxt):
            ok, k = nxt, k + 1
        else:
            bad = nxt
    while abs(bad - ok) > 1:
        mid = (ok + bad) // 2
        ok, bad = (mid, bad) if flies(mid) else (ok, mid)
    return ok


@functools.lru_cache(maxsize=32)
def envelope_for(model: str, aircraft_dir: str | None = None) -> Envelope:
    """Envelope of a JSBSim model: speeds measured by trimming, limits from a documented table.

    ``v_min`` is the lowest level-trim speed (see ``measure_trim_range``), ``v_max`` the lower
    of the highest level-trim speed and the table's cap. Bank, bank-rate and load-factor limits
    and the cruise speed come from the table for ``SUPPORTED_MODELS``; any other loadable model
    gets conservative generic limits (30 deg, 15 deg/s, 2.5 g) and a cruise speed 40 % of the
    way from ``v_min`` to ``v_max``.
    """
    measured = measure_trim_range(model, aircraft_dir)
    limits = _LIMITS.get(model, _GENERIC) if aircraft_dir is None else _GENERIC
    v_max = measured.v_high_mps
    if not math.isnan(limits.v_cap_mps):
        v_max = min(v_max, limits.v_cap_mps)
    v_cruise = limits.v_cruise_mps
    if math.isnan(v_cruise):
        v_cruise = measured.v_low_mps + 0.4 * (v_max - measured.v_low_mps)
    return Envelope(
        model=model,
        bank_max_rad=math.radians(limits.bank_max_deg),
        bank_rate_max_rad_s=math.radians(limits.bank_rate_max_deg_s),
        v_min_mps=measured.v_low_mps,
        v_max_mps=v_max,
        v_cruise_mps=v_cruise,
        load_factor_max=limits.load_factor_max,
    )
