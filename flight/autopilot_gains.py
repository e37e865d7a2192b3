"""The autopilot's tuning: control authority measured on the model, gains, and fixed limits.

:func:`measure_authority` steps a trimmed aircraft open loop; :meth:`AutopilotGains.derive`
turns the envelope and those authorities into the loops' gains (the loops are described in
:mod:`flight.guidance`); :class:`AutopilotLimits` holds the loops' fixed saturations.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from flight.aircraft import Aircraft
from flight.envelope import G0, Envelope
from flight.local_frame import LocalFrame


@dataclass(frozen=True)
class Authority:
    """Measured control authority at cruise: roll rate (rad/s) and load factor (g) per unit.

    ``roll_time_constant_s``: time (s) for the roll rate to reach 63 % of its 1 s value after
    an aileron step (roll mode plus actuator lag), which sets the roll loop's bank lead.
    """

    roll_rate_per_aileron: float
    load_factor_per_elevator: float
    roll_time_constant_s: float = 0.2


@functools.lru_cache(maxsize=32)
def measure_authority(model: str, aircraft_dir: str | None = None) -> Authority:
    """Measure roll and pitch authority with open-loop steps on a trimmed aircraft (cached).

    Aileron +0.1 for 1 s gives the roll rate per unit aileron and the roll time constant;
    elevator -0.1 (nose up) gives the peak load-factor increment within 1 s per unit elevator
    (reported positive).
    """
    aircraft = Aircraft(model, LocalFrame(45.0, 8.0, 0.0), aircraft_dir=aircraft_dir)
    v = aircraft.envelope.v_cruise_mps
    aircraft.trim(0.0, 0.0, 1000.0, 0.0, v)
    c = aircraft.trim_controls
    aircraft.set_controls(c.aileron + 0.1, c.elevator, c.rudder, c.throttle)
    rates = []
    for _ in range(round(1.0 / aircraft.dt)):
        aircraft.step(1)
        rates.append(aircraft.sample().p)
    roll = rates[-1] / 0.1
    rise = next((i for i, p in enumerate(rates) if p >= 0.63 * rates[-1]), len(rates) - 1)
    tau = (rise + 1) * aircraft.dt
    aircraft.trim(0.0, 0.0, 1000.0, 0.0, v)
    aircraft.set_controls(c.aileron, c.elevator - 0.1, c.rudder, c.throttle)
    peak = 1.0
    for _ in range(20):
        aircraft.step(max(1, round(0.05 / aircraft.dt)))
        peak = max(peak, aircraft.sample().load_factor)
    return Authority(max(roll, 0.05), max((peak - 1.0) / 0.1, 0.5), min(max(tau, 0.05), 1.0))


@dataclass(frozen=True)
class AutopilotGains:
    """Gains of the guidance and autopilot loops (SI units, rad, per-unit controls).

    Envelope protection: the bank command is capped so that the airspeed stays at least
    ``stall_protect`` times the stall speed of the turn (``v_min sqrt(1 / cos(bank))``); and an
    airspeed ``speed_priority_mps`` below its command stops climbing back to the reference
    altitude (twice that: descends at the flight-path limit), so a slow aircraft trades
    height for speed instead of stalling (light aircraft have little excess power).
    """

    path_omega: float
    path_zeta: float
    lead_s: float
    roll_to_rate: float
    rate_ff: float
    rate_p: float
    roll_i: float
    beta_to_rudder: float
    alt_time_s: float
    gamma_max_rad: float
    gamma_to_n: float
    elev_ff: float
    n_p: float
    n_i: float
    speed_p: float
    speed_i: float
    schedule_gain: float
    bank_share: float = 0.95
    roll_lead_s: float = 0.0
    stall_protect: float = 1.1
    speed_priority_mps: float = 3.0

    @staticmethod
    def derive(envelope: Envelope, authority: Authority, trim_throttle: float) -> AutopilotGains:
        """Derive the gains from the envelope and the measured authorities (see module doc)."""
        v = envelope.v_cruise_mps
        turn_rate = G0 * math.tan(envelope.usable_bank_rad) / v
        return AutopilotGains(
            path_omega=min(0.6, max(0.12, 1.5 * turn_rate)),
            path_zeta=0.8,
            lead_s=1.0 / 3.0,
            roll_to_rate=3.0,
            rate_ff=1.0 / authority.roll_rate_per_aileron,
            rate_p=0.6 / authority.roll_rate_per_aileron,
            roll_i=1.5 / authority.roll_rate_per_aileron,
            beta_to_rudder=2.0,
            alt_time_s=6.0,
            gamma_max_rad=math.radians(8.0),
            gamma_to_n=0.5,
            elev_ff=1.0 / authority.load_factor_per_elevator,
            n_p=0.1 / authority.load_factor_per_elevator,
            n_i=0.8 / authority.load_factor_per_elevator,
            speed_p=10.0 * max(trim_throttle, 0.1) / v,
            speed_i=3.0 * max(trim_throttle, 0.1) / v,
            schedule_gain=0.05,
            roll_lead_s=authority.roll_time_constant_s,
        )


@dataclass(frozen=True)
class AutopilotLimits:
    """Fixed saturations and floors of the autopilot loops (shares, SI units, per-unit controls).

    ``rate_share``: roll-rate command limit as a share of the envelope's bank rate;
    ``v_floor_share``: lowest airspeed command as a share of the stall speed;
    ``intercept_sin``: sine of the largest path-intercept angle (45 degrees);
    ``window_s``: the path projection stays within this much of the schedule point;
    ``airspeed_floor_mps``: airspeed floor of the divisions by airspeed;
    ``cos_bank_floor``: floor of ``cos(bank)`` in the turn compensation;
    ``schedule_band``: ``(low, high)`` airspeed command as shares of the scheduled airspeed;
    ``roll_integral``, ``load_integral``, ``speed_integral``: integrator limits (aileron,
    elevator, throttle).
    """

    rate_share: float = 0.9
    v_floor_share: float = 1.2
    intercept_sin: float = 0.7071
    window_s: float = 20.0
    airspeed_floor_mps: float = 1.0
    cos_bank_floor: float = 0.2
    schedule_band: tuple[float, float] = (0.9, 1.1)
    roll_integral: float = 0.3
    load_integral: float = 0.5
    speed_integral: float = 0.6
