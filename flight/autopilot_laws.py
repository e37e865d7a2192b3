"""The autopilot's control laws, written once for one aircraft (floats) or n in lockstep.

Every law takes an :class:`Ops` namespace and values that are floats (one aircraft,
:data:`SCALAR`: ``math``'s functions and conditionals, the guidance loop's arithmetic) or
arrays of shape (n,) (n aircraft, :data:`ARRAY`: numpy ufuncs and ``np.where``). Both do the
same IEEE operations in the same order, so they agree to the last bit wherever numpy's
transcendental functions match libm's (they do on x86-64 with glibc; other builds may differ in
the last bit). The constants (:class:`LawConstants`) are floats, or (n,) arrays for n aircraft
with their own gains and envelopes. The laws are described in :mod:`flight.guidance`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from flight.aircraft_state import Controls
from flight.autopilot_gains import AutopilotGains, AutopilotLimits
from flight.envelope import G0, Envelope

Values = Any
"""A float (one aircraft) or an NDArray[np.float64] of shape (n,) (n aircraft)."""


@dataclass(frozen=True)
class Ops:
    """The functions a law needs, for floats or for arrays.

    ``where(c, a, b)``: ``a`` where ``c`` else ``b``; ``clip(x, lo, hi)``: ``hi`` above ``hi``,
    else ``lo`` below ``lo``, else ``x`` (NaN passes); ``at_least(x, lo)``: ``x`` above ``lo``,
    else ``lo``.
    """

    sin: Callable[[Values], Values]
    cos: Callable[[Values], Values]
    tan: Callable[[Values], Values]
    atan: Callable[[Values], Values]
    acos: Callable[[Values], Values]
    sqrt: Callable[[Values], Values]
    where: Callable[[Values, Values, Values], Values]
    clip: Callable[[Values, Values, Values], Values]
    at_least: Callable[[Values, Values], Values]


def _where(c: bool, a: float, b: float) -> float:
    return a if c else b


def _clip(x: float, lo: float, hi: float) -> float:
    return hi if x > hi else (lo if x < lo else x)


def _at_least(x: float, lo: float) -> float:
    return x if x > lo else lo


def _clip_array(x: Values, lo: Values, hi: Values) -> Values:
    return np.where(x > hi, hi, np.where(x < lo, lo, x))


def _at_least_array(x: Values, lo: Values) -> Values:
    return np.where(x > lo, x, lo)


SCALAR = Ops(math.sin, math.cos, math.tan, math.atan, math.acos, math.sqrt, _where, _clip,
             _at_least)  # fmt: skip
"""The laws on floats: one aircraft."""
ARRAY = Ops(np.sin, np.cos, np.tan, np.arctan, np.arccos, np.sqrt, np.where, _clip_array,
            _at_least_array)  # fmt: skip
"""The laws on (n,) arrays: n aircraft in lockstep."""


@dataclass(frozen=True)
class LawConstants:
    """Everything the laws read besides the aircraft's state, precomputed once per flight.

    Limits (rad, rad/s, g, m/s): ``bank_lim`` and ``tan_lim`` (the bank saturation),
    ``rate_lim``, ``n_max``, ``v_lo``/``v_hi`` (airspeed command band), ``v_stall_turn`` and
    ``v_protect`` (envelope protection, :class:`~flight.autopilot_gains.AutopilotGains`),
    ``inv_dv``; path law: ``w2`` (omega squared), ``damp`` (2 zeta omega), ``y_sat``; the
    gains, integral gains times the tick; the trim controls; the fixed limits of
    :class:`~flight.autopilot_gains.AutopilotLimits`.
    """

    bank_lim: Values
    tan_lim: Values
    rate_lim: Values
    n_max: Values
    v_lo: Values
    v_hi: Values
    v_stall_turn: Values
    v_protect: Values
    inv_dv: Values
    w2: Values
    damp: Values
    y_sat: Values
    lead_s: Values
    roll_to_rate: Values
    rate_ff: Values
    rate_p: Values
    roll_i_dt: Values
    roll_lead: Values
    beta_to_rudder: Values
    alt_time_s: Values
    gamma_max: Values
    gamma_to_n_g: Values
    elev_ff: Values
    n_p: Values
    n_i_dt: Values
    speed_p: Values
    speed_i_dt: Values
    schedule_gain: Values
    aileron0: Values
    elevator0: Values
    rudder0: Values
    throttle0: Values
    airspeed_floor: Values
    cos_bank_floor: Values
    band_lo: Values
    band_hi: Values
    roll_integral: Values
    load_integral: Values
    speed_integral: Values

    @classmethod
    def of(
        cls, g: AutopilotGains, lim: AutopilotLimits, env: Envelope, trim: Controls, dt: float
    ) -> LawConstants:
        """Compute one aircraft's constants: gains ``g``, limits ``lim``, a tick of ``dt`` s."""
        bank_lim = g.bank_share * env.usable_bank_rad
        v_stall_turn = g.stall_protect * env.v_min_mps
        w2 = g.path_omega**2
        damp = 2.0 * g.path_zeta * g.path_omega
        return cls(
            bank_lim=bank_lim, tan_lim=math.tan(bank_lim),
            rate_lim=lim.rate_share * env.bank_rate_max_rad_s, n_max=env.load_factor_max,
            v_lo=lim.v_floor_share * env.v_min_mps, v_hi=env.v_max_mps,
            v_stall_turn=v_stall_turn, v_protect=v_stall_turn / math.sqrt(math.cos(bank_lim)),
            inv_dv=1.0 / g.speed_priority_mps, w2=w2, damp=damp,
            y_sat=lim.intercept_sin * damp / w2,  # times ground speed: caps the intercept angle
            lead_s=g.lead_s, roll_to_rate=g.roll_to_rate, rate_ff=g.rate_ff, rate_p=g.rate_p,
            roll_i_dt=g.roll_i * dt, roll_lead=g.roll_lead_s, beta_to_rudder=g.beta_to_rudder,
            alt_time_s=g.alt_time_s, gamma_max=g.gamma_max_rad, gamma_to_n_g=g.gamma_to_n / G0,
            elev_ff=g.elev_ff, n_p=g.n_p, n_i_dt=g.n_i * dt, speed_p=g.speed_p,
            speed_i_dt=g.speed_i * dt, schedule_gain=g.schedule_gain,
            aileron0=trim.aileron, elevator0=trim.elevator, rudder0=trim.rudder,
            throttle0=trim.throttle, airspeed_floor=lim.airspeed_floor_mps,
            cos_bank_floor=lim.cos_bank_floor, band_lo=lim.schedule_band[0],
            band_hi=lim.schedule_band[1], roll_integral=lim.roll_integral,
            load_integral=lim.load_integral, speed_integral=lim.speed_integral,
        )  # fmt: skip

    @classmethod
    def stack(cls, each: list[LawConstants]) -> LawConstants:
        """Stack n aircraft's constants, each field an (n,) array (for :data:`ARRAY`)."""
        names = [f.name for f in dataclasses.fields(cls)]
        return cls(**{k: np.array([getattr(c, k) for c in each], dtype=np.float64) for k in names})


# -- path projection -----------------------------------------------------------------------------


def interpolate(o: Ops, f: Values, x0: Values, dx: Values) -> Values:
    """``x0 + f dx`` with ``f`` clipped to [0, 1]: a point along a segment."""
    return x0 + o.clip(f, 0.0, 1.0) * dx


def path_point(
    o: Ops, f: Values, seg: tuple[Values, ...]
) -> tuple[Values, Values, Values, Values]:
    """Projection onto the path: east, north, course and reference time at fraction ``f``.

    ``seg``: the segment's ``(e, n, psi, t, de, dn, dpsi, dt)`` start values and differences.
    """
    e0, n0, psi0, t0, de, dn, dpsi, dt = seg
    f = o.clip(f, 0.0, 1.0)
    return e0 + f * de, n0 + f * dn, psi0 + f * dpsi, t0 + f * dt


# -- lateral: path following, bank command, roll loop ----------------------------------------------


def lateral_accel(
    o: Ops, c: LawConstants, e: Values, n: Values, ve: Values, vn: Values,
    pe: Values, pn: Values, psi_p: Values,
) -> Values:
    """Path-following lateral acceleration ``-w**2 sat(y) - 2 zeta w V sin(chi_e)`` (m/s^2).

    ``y`` is the cross-track error, ``V sin(chi_e) = ve cos(psi_p) - vn sin(psi_p)``; ``sat``
    caps the intercept angle (``y_sat`` times the ground speed).
    """
    sp, cp = o.sin(psi_p), o.cos(psi_p)
    y = (e - pe) * cp - (n - pn) * sp
    ys = c.y_sat * o.sqrt(ve * ve + vn * vn)
    y = o.clip(y, -ys, ys)
    return -c.w2 * y - c.damp * (ve * cp - vn * sp)


def lead_bank(
    o: Ops, a_lat: Values, t_lead: Values, seg: tuple[Values, ...]
) -> tuple[Values, Values]:
    """Return tan of the bank command, ``tan(phi_ref) + a / g``, and its feed-forward roll rate.

    ``phi_ref`` is the reference's bank at ``t_lead``; ``seg``: the feed-forward segment's
    ``(t, tb, dtb, inv_dt)``. The rate is ``d atan(tb_cmd)/dt`` from the reference's slope.
    """
    t_m, tb_m, dtb_m, inv_dt_m = seg
    fl = o.clip((t_lead - t_m) * inv_dt_m, 0.0, 1.0)
    tb_cmd = tb_m + fl * dtb_m + a_lat / G0
    return tb_cmd, dtb_m * inv_dt_m / (1.0 + tb_cmd * tb_cmd)


def bank_command(
    o: Ops, c: LawConstants, tb_cmd: Values, p_ff: Values, vt: Values
) -> tuple[Values, Values, Values]:
    """Saturated bank command (rad), its feed-forward rate, and the bank limit in force.

    Slow (below ``v_protect``) the limit shrinks so that ``vt >= v_stall_turn sqrt(1 /
    cos(bank))``; at the limit the feed-forward rate toward it is dropped.
    """
    r = c.v_stall_turn / o.at_least(vt, c.airspeed_floor)
    r = r * r
    slow = vt < c.v_protect
    b_lim = o.where(slow, o.acos(o.where(r < 1.0, r, 1.0)), c.bank_lim)
    t_lim = o.where(slow, o.tan(b_lim), c.tan_lim)
    hi = tb_cmd > t_lim
    lo = tb_cmd < -t_lim
    phi_cmd = o.where(hi, b_lim, o.where(lo, -b_lim, o.atan(tb_cmd)))
    p_ff = o.where(hi, o.where(p_ff > 0.0, 0.0, p_ff),
                   o.where(lo, o.where(p_ff < 0.0, 0.0, p_ff), p_ff))  # fmt: skip
    return phi_cmd, p_ff, b_lim


def roll_law(
    o: Ops, c: LawConstants, phi: Values, phi_dot: Values, beta: Values, phi_cmd: Values,
    p_ff: Values, b_lim: Values, i_roll: Values,
) -> tuple[Values, Values, Values]:
    """Aileron, rudder and the roll integrator: a rate command with a bank lead.

    The bank is predicted one roll time constant ahead; the rate toward the bank limit is
    capped on the predicted bank (so it is not overshot), then at ``rate_lim``. Rudder cancels
    sideslip.
    """
    k = c.roll_to_rate
    phi_pred = phi + c.roll_lead * phi_dot
    p_cmd = p_ff + k * (phi_cmd - phi_pred + c.roll_lead * p_ff)
    p_cmd = o.clip(p_cmd, -k * (b_lim + phi_pred), k * (b_lim - phi_pred))
    p_cmd = o.clip(p_cmd, -c.rate_lim, c.rate_lim)
    i_roll = o.clip(i_roll + c.roll_i_dt * (p_cmd - phi_dot), -c.roll_integral, c.roll_integral)
    aileron = c.aileron0 + c.rate_ff * p_cmd + c.rate_p * (p_cmd - phi_dot) + i_roll
    return aileron, c.rudder0 - c.beta_to_rudder * beta, i_roll


# -- vertical and speed --------------------------------------------------------------------------


def speed_command(
    o: Ops, c: LawConstants, v_sched: Values, t_p: Values, t: Values
) -> Values:
    """Airspeed command (m/s): the schedule's, slowed when ahead of it (``t_p - t > 0``)."""
    v_cmd = v_sched * (1.0 - c.schedule_gain * (t_p - t))
    v_cmd = o.clip(v_cmd, c.band_lo * v_sched, c.band_hi * v_sched)
    return o.clip(v_cmd, c.v_lo, c.v_hi)


def vertical_law(
    o: Ops, c: LawConstants, h_cmd: Values, u: Values, vt: Values, v_cmd: Values,
    gamma: Values, phi: Values, nz: Values, i_n: Values,
) -> tuple[Values, Values]:
    """Elevator and the load-factor integrator: altitude to flight path to load factor.

    ``n_cmd = cos(gamma) / cos(phi) + V/g k_gamma (gamma_cmd - gamma)``; short of the airspeed
    command the climb is capped (speed before height: no climb one ``speed_priority_mps``
    below, a dive at the flight-path limit at two).
    """
    gm = c.gamma_max
    gamma_cmd = (h_cmd - u) / (c.alt_time_s * o.at_least(vt, c.airspeed_floor))
    deficit = v_cmd - vt
    cap = gm * (1.0 - deficit * c.inv_dv)
    gamma_cmd = o.where((deficit > 0.0) & (gamma_cmd > cap), cap, gamma_cmd)
    gamma_cmd = o.clip(gamma_cmd, -gm, gm)
    n_cmd = o.cos(gamma) / o.at_least(o.cos(phi), c.cos_bank_floor) + vt * c.gamma_to_n_g * (
        gamma_cmd - gamma
    )
    n_cmd = o.clip(n_cmd, 0.0, c.n_max)
    n_err = n_cmd - nz
    i_n = o.clip(i_n + c.n_i_dt * n_err, -c.load_integral, c.load_integral)
    return c.elevator0 - c.elev_ff * (n_cmd - 1.0) - c.n_p * n_err - i_n, i_n


def throttle_law(
    o: Ops, c: LawConstants, v_cmd: Values, vt: Values, i_speed: Values
) -> tuple[Values, Values]:
    """Throttle and the airspeed integrator: a PI airspeed hold."""
    v_err = v_cmd - vt
    i_speed = o.clip(i_speed + c.speed_i_dt * v_err, -c.speed_integral, c.speed_integral)
    return c.throttle0 + c.speed_p * v_err + i_speed, i_speed
