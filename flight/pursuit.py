"""The safe fallback reference: a bank- and speed-limited pursuit of the next waypoint.

:func:`pursuit_rollout` is what :class:`flight.trajectory.TrajectoryGenerator` flies when a solve
fails or comes back unusable, and its first guess before any solve: it respects every limit of
:class:`flight.trajectory_settings.FlightLimits` at every step.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from flight.envelope import G0
from flight.trajectory_model import NX
from flight.trajectory_settings import FlightLimits

TWO_PI = 2.0 * math.pi


def pursuit_rollout(
    x0: NDArray[np.float64],
    times: NDArray[np.float64],
    wp: NDArray[np.float64],
    wp_t: NDArray[np.float64],
    limits: FlightLimits,
    *,
    gain_per_s: float = 0.4,
    dt_max: float = 0.1,
    wind: NDArray[np.float64] | tuple[float, float] = (0.0, 0.0),
) -> NDArray[np.float64]:
    """Safe, envelope-respecting rollout steering toward the next waypoint: (NX, len(times)).

    Heading command: bearing to the first waypoint not yet due (by time), crabbed into the
    ``wind`` (east, north m/s) so the ground track points there; turn-rate command
    ``gain * heading error`` converted to bank ``atan(V r / g)``, clipped to the usable bank and
    reached at the bank-rate limit. Speed command: the airspeed that makes good the distance
    over time left along that bearing, clipped to the speed band and reached at the
    acceleration limit. ``x0`` (NX,) must lie within ``limits``; ``wp`` (k, 2) m, ``wp_t`` (k,)
    s. Integrated with explicit Euler at most ``dt_max`` s per step; bank and speed stay within
    their limits at every step.
    """
    out = np.empty((NX, times.size))
    e, n, psi, phi, v = (float(c) for c in x0)
    out[:, 0] = x0
    bank_max, rate_max = limits.bank_max_rad, limits.bank_rate_max_rad_s
    v_lo, v_hi, accel_max = limits.v_lo_mps, limits.v_hi_mps, limits.accel_max_mps2
    t = float(times[0])
    # scalar loop on plain floats; the waypoint due next only moves forward with time
    wp_e, wp_n, wp_tl = wp[:, 0].tolist(), wp[:, 1].tolist(), wp_t.tolist()
    n_wp = len(wp_tl)
    nxt = 0
    rows: list[tuple[float, float, float, float, float]] = []
    atan2, atan, hypot, pi = math.atan2, math.atan, math.hypot, math.pi
    tan, sin, cos = math.tan, math.sin, math.cos
    w_e, w_n = float(wind[0]), float(wind[1])
    calm = w_e == 0.0 and w_n == 0.0
    # clips written as conditionals, each exactly min(max(x, lo), hi) / min(a, b)
    for t_next in times[1:].tolist():
        while t < t_next - 1e-12:
            dt = t_next - t
            dt = dt if dt < dt_max else dt_max
            while nxt < n_wp and wp_tl[nxt] <= t + 1e-9:
                nxt += 1
            due = nxt < n_wp
            j = nxt if due else n_wp - 1
            de, dn = wp_e[j] - e, wp_n[j] - n
            brg = atan2(de, dn)
            left = wp_tl[j] - t
            make_good = hypot(de, dn) / left if due and left > 1e-3 else v
            if not calm:  # crab into the wind; the airspeed that makes good the ground speed
                brg, make_good = _crab(brg, v, w_e, w_n, make_good, due and left > 1e-3)
            err = (brg - psi + pi) % TWO_PI - pi
            phi = _toward(phi, atan(v * gain_per_s * err / G0), -bank_max, bank_max, rate_max * dt)
            v = _toward(v, make_good, v_lo, v_hi, accel_max * dt)
            psi += G0 * tan(phi) / v * dt
            e += (v * sin(psi) + w_e) * dt
            n += (v * cos(psi) + w_n) * dt
            t += dt
        rows.append((e, n, psi, phi, v))
    if rows:
        out[:, 1:] = np.array(rows).T
    return out


def _toward(x: float, cmd: float, lo: float, hi: float, step: float) -> float:
    """Move ``x`` toward ``cmd`` clipped to [lo, hi], by at most ``step``.

    Each clip written as a conditional, exactly ``min(max(c, lo), hi)``.
    """
    c = lo if lo > cmd else cmd
    c = hi if hi < c else c
    d = c - x
    d = -step if -step > d else d
    return x + (step if step < d else d)


def _crab(
    brg: float, v: float, w_e: float, w_n: float, make_good: float, making_good: bool
) -> tuple[float, float]:
    """Heading that tracks bearing ``brg`` (rad) in the wind (east, north m/s) at airspeed ``v``.

    With ``making_good``, also the airspeed that makes good the ground speed ``make_good``.
    """
    sb, cb = math.sin(brg), math.cos(brg)
    w_right = w_e * cb - w_n * sb
    w_fwd = w_e * sb + w_n * cb
    s_crab = w_right / v
    s_crab = -0.95 if s_crab < -0.95 else (0.95 if s_crab > 0.95 else s_crab)
    brg -= math.asin(s_crab)
    if making_good:
        along = make_good - w_fwd
        along = 0.0 if along < 0.0 else along
        make_good = math.sqrt(along * along + w_right * w_right)
    return brg, make_good
