"""Guidance and autopilot that make a JSBSim aircraft follow a ``Reference``.

Lateral: the aircraft is projected onto the reference path; a nonlinear path-following law
turns cross-track error ``y`` (m, positive right of the path) and track-angle error
``chi_e`` into a lateral acceleration ``a = -w**2 sat(y) - 2 zeta w V sin(chi_e)`` added to
the reference's own bank (feed-forward, sampled ``lead_s`` ahead so the roll-in is centred on
the reference's bank step): ``tan(phi_cmd) = tan(phi_ref) + a / g``. ``sat`` caps the
intercept angle at 45 degrees. The bank command saturates at ``bank_share`` (0.95) of the
envelope's usable bank; references plan to a smaller share (the trajectory generator's
``TrajectorySettings.bank_share``, 0.85), which leaves the guidance room to correct.
A roll loop turns the bank command into a roll-rate command: the reference's bank rate as
feed-forward plus ``roll_to_rate`` times the bank error, the bank predicted one roll time
constant ahead (``roll_lead_s``, measured) so the loop brakes before the command instead of
overshooting it, and the rate toward the bank saturation capped by the same predicted
bank; the rate command is limited to 0.9 of the envelope's bank rate. Aileron is the
feed-forward from the measured roll authority, proportional and integral feedback on the
roll-rate error. Rudder cancels sideslip.

Longitudinal (a PID design): altitude error gives a flight-path-angle command; the elevator
loop tracks the load factor ``n_cmd = cos(gamma) / cos(phi) + V/g * k_gamma (gamma_cmd -
gamma)`` (so turns are compensated), with feed-forward from the measured elevator authority
and integral action; throttle holds airspeed (PI), the airspeed command being the
reference's speed corrected by the schedule error (ahead of schedule: slow down).

Gains come from the envelope (turn rate at usable bank and cruise speed sets the path
bandwidth ``w``) and from the control authorities measured on the model at cruise
(``measure_authority``: roll rate per unit aileron, load factor per unit elevator, roll time
constant). Guidance runs at ``guidance_hz`` (default 10 Hz: on the tracking benchmark it
tracks as well as 20 Hz, p95 cross-track within 0.1 % of a cell, at half the Python cost),
JSBSim at the aircraft's rate (default 120 Hz). The loop body does scalar arithmetic on plain
lists and makes one call to the aircraft per tick (``Aircraft.tick``: command, step, check
for loss, read); loss is checked once per tick, after the tick's integration steps.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.aircraft import GUIDANCE_COLUMN, Aircraft, GuidanceSample, LostStatus
from flight.envelope import G0, Envelope
from flight.local_frame import LocalFrame
from flight.reference import Reference


@dataclass(frozen=True)
class FlownTrack:
    """What an aircraft flew, sampled at the guidance rate (arrays of one length n).

    ``t`` s; ``east``, ``north``, ``up`` m in the aircraft's frame; ``heading`` rad clockwise
    from north; ``bank`` rad right wing down; ``airspeed`` m/s true; ``load_factor`` g;
    ``lat``, ``lon`` deg; ``alt`` m (ellipsoid). ``lost`` is the loss status if the aircraft
    was lost during the flight (the track then ends there).
    """

    t: NDArray[np.float64]
    east: NDArray[np.float64]
    north: NDArray[np.float64]
    up: NDArray[np.float64]
    heading: NDArray[np.float64]
    bank: NDArray[np.float64]
    airspeed: NDArray[np.float64]
    load_factor: NDArray[np.float64]
    lat: NDArray[np.float64]
    lon: NDArray[np.float64]
    alt: NDArray[np.float64]
    lost: LostStatus | None = None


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


class Autopilot:
    """Path guidance plus roll, load-factor and airspeed loops for one ``Aircraft``.

    Call ``fly`` repeatedly with fresh references (the loops keep their state); the aircraft
    must be trimmed first. ``guidance_hz`` must divide the aircraft's integration rate.
    """

    def __init__(
        self,
        aircraft: Aircraft,
        envelope: Envelope | None = None,
        *,
        guidance_hz: float = 10.0,
        gains: AutopilotGains | None = None,
    ) -> None:
        self.aircraft = aircraft
        self.envelope = envelope if envelope is not None else aircraft.envelope
        steps = (1.0 / aircraft.dt) / guidance_hz
        if guidance_hz <= 0 or abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise ValueError(
                f"guidance_hz {guidance_hz} must divide the aircraft rate {1.0 / aircraft.dt} Hz"
            )
        self.steps_per_tick = round(steps)
        self.dt = self.steps_per_tick * aircraft.dt
        if gains is None:
            authority = measure_authority(aircraft.model, aircraft.aircraft_dir)
            gains = AutopilotGains.derive(
                self.envelope, authority, max(aircraft.trim_controls.throttle, 0.1)
            )
        self.gains = gains
        self.reset()

    def reset(self) -> None:
        """Clear the loops' integrators (call after re-trimming the aircraft)."""
        c = self.aircraft.trim_controls
        self._trim = c
        self._i_roll = 0.0
        self._i_n = 0.0
        self._i_speed = 0.0

    def fly(self, reference: Reference, until_s: float) -> FlownTrack:
        """Follow ``reference`` until aircraft time ``until_s`` (s) or loss; return the track.

        Past the reference's end the target continues straight along its last heading at its
        last airspeed and altitude, wings level.
        """
        g = self.gains
        env = self.envelope
        ac = self.aircraft
        c0 = self._trim
        bank_lim = g.bank_share * env.usable_bank_rad
        tan_lim = math.tan(bank_lim)
        rate_lim = 0.9 * env.bank_rate_max_rad_s
        n_max = env.load_factor_max
        v_lo = 1.2 * env.v_min_mps
        v_hi = env.v_max_mps
        # envelope protection (AutopilotGains doc): below v_protect the bank limit shrinks
        v_stall_turn = g.stall_protect * env.v_min_mps
        v_protect = v_stall_turn / math.sqrt(math.cos(bank_lim))
        inv_dv = 1.0 / g.speed_priority_mps
        acos = math.acos
        dt = self.dt
        steps = self.steps_per_tick
        w2 = g.path_omega**2
        damp = 2.0 * g.path_zeta * g.path_omega
        y_sat = 0.7071 * damp / w2  # times ground speed: caps the intercept angle at 45 deg

        # The reference as per-sample and per-segment lists (the loop does scalar arithmetic
        # only: no numpy, no attribute look-ups). Bank feed-forward is kept as tan(bank).
        ref = _Segments(reference, until_s, rate_lim)
        t_ref, e_ref, n_ref, u_ref, psi_ref, tb_ref, v_ref = (
            ref.t, ref.e, ref.n, ref.u, ref.psi, ref.tb, ref.v
        )  # fmt: skip
        d_e, d_n, inv_seg2, d_psi, d_t, inv_dt, d_tb, d_u, d_v = (
            ref.de, ref.dn, ref.inv_seg2, ref.dpsi, ref.dt, ref.inv_dt, ref.dtb, ref.du, ref.dv
        )  # fmt: skip
        last = len(t_ref) - 2
        window = 20.0  # s: the path projection stays within this much of the schedule

        rec: list[float] = []  # the reads' values one after another (GUIDANCE_COLUMN order)
        record = rec.extend
        tick = ac.tick
        s = ac.guidance_sample()
        lost = ac.lost
        j = 0  # path segment cursor
        k = 0  # schedule cursor
        m = 0  # feed-forward (lead) cursor
        sin, cos, tan, atan, sqrt = math.sin, math.cos, math.tan, math.atan, math.sqrt
        k_lead_s = g.lead_s
        k_roll_to_rate = g.roll_to_rate
        k_rate_ff = g.rate_ff
        k_rate_p = g.rate_p
        k_roll_i_dt = g.roll_i * dt
        k_roll_lead = g.roll_lead_s
        k_beta_to_rudder = g.beta_to_rudder
        k_alt_time_s = g.alt_time_s
        gm = g.gamma_max_rad
        k_gamma_to_n_g = g.gamma_to_n / G0
        k_elev_ff = g.elev_ff
        k_n_p = g.n_p
        k_n_i_dt = g.n_i * dt
        k_speed_p = g.speed_p
        k_speed_i_dt = g.speed_i * dt
        k_schedule_gain = g.schedule_gain
        ail0, elev0, rud0, thr0 = c0.aileron, c0.elevator, c0.rudder, c0.throttle
        i_roll, i_n, i_speed = self._i_roll, self._i_n, self._i_speed
        while True:
            record(s)
            t, e, n, u, ve, vn, gamma, phi, phi_dot, _, vt, beta, nz, _, _, _ = s
            if lost is not None or t >= until_s - 1e-9:
                break
            # schedule point: reference at the current time
            while k < last and t_ref[k + 1] <= t:
                k += 1
            # project onto the path near the schedule point
            while j < last and t_ref[j + 1] < t - window:
                j += 1
            if j > 0 and t_ref[j] > t + window:
                j = k
            while True:
                f = ((e - e_ref[j]) * d_e[j] + (n - n_ref[j]) * d_n[j]) * inv_seg2[j]
                if f > 1.0 and j < last and t_ref[j + 1] < t + window:
                    j += 1
                    continue
                if f < 0.0 and j > 0 and t_ref[j] > t - window:
                    b = j - 1
                    fb = ((e - e_ref[b]) * d_e[b] + (n - n_ref[b]) * d_n[b]) * inv_seg2[b]
                    if fb <= 1.0:
                        j = b
                        continue
                break
            f = 0.0 if f < 0.0 else (1.0 if f > 1.0 else f)
            pe = e_ref[j] + f * d_e[j]
            pn = n_ref[j] + f * d_n[j]
            psi_p = psi_ref[j] + f * d_psi[j]
            t_p = t_ref[j] + f * d_t[j]
            # lateral guidance; sin(chi_e) = (ve cos psi_p - vn sin psi_p) / vg
            sp, cp = sin(psi_p), cos(psi_p)
            y = (e - pe) * cp - (n - pn) * sp
            ys = y_sat * sqrt(ve * ve + vn * vn)
            y = ys if y > ys else (-ys if y < -ys else y)
            a_lat = -w2 * y - damp * (ve * cp - vn * sp)
            t_lead = t_p + k_lead_s
            if m < j or t_ref[m] > t_lead:
                m = j
            while m < last and t_ref[m + 1] < t_lead:
                m += 1
            fl = (t_lead - t_ref[m]) * inv_dt[m]
            fl = 0.0 if fl < 0.0 else (1.0 if fl > 1.0 else fl)
            tb_cmd = tb_ref[m] + fl * d_tb[m] + a_lat / G0
            # feed-forward roll rate: d atan(tb_cmd)/dt from the reference's tan(bank) slope
            p_ff = d_tb[m] * inv_dt[m] / (1.0 + tb_cmd * tb_cmd)
            b_lim, t_lim = bank_lim, tan_lim
            if vt < v_protect:  # slow: keep v >= stall_protect * v_min sqrt(1 / cos(bank))
                r = v_stall_turn / (vt if vt > 1.0 else 1.0)
                r *= r
                b_lim = acos(r) if r < 1.0 else 0.0
                t_lim = tan(b_lim)
            if tb_cmd > t_lim:
                phi_cmd = b_lim
                p_ff = 0.0 if p_ff > 0.0 else p_ff
            elif tb_cmd < -t_lim:
                phi_cmd = -b_lim
                p_ff = 0.0 if p_ff < 0.0 else p_ff
            else:
                phi_cmd = atan(tb_cmd)
            # roll loop: rate command with a bank lead of one roll time constant
            phi_pred = phi + k_roll_lead * phi_dot
            p_cmd = p_ff + k_roll_to_rate * (phi_cmd - phi_pred + k_roll_lead * p_ff)
            # brake toward the bank limit on the predicted bank, so it is not overshot
            p_hi = k_roll_to_rate * (b_lim - phi_pred)
            p_lo = -k_roll_to_rate * (b_lim + phi_pred)
            p_cmd = p_hi if p_cmd > p_hi else (p_lo if p_cmd < p_lo else p_cmd)
            p_cmd = rate_lim if p_cmd > rate_lim else (-rate_lim if p_cmd < -rate_lim else p_cmd)
            i_roll += k_roll_i_dt * (p_cmd - phi_dot)
            i_roll = 0.3 if i_roll > 0.3 else (-0.3 if i_roll < -0.3 else i_roll)
            aileron = ail0 + k_rate_ff * p_cmd + k_rate_p * (p_cmd - phi_dot) + i_roll
            rudder = rud0 - k_beta_to_rudder * beta
            # vertical: flight-path command from altitude error
            fs = (t - t_ref[k]) * inv_dt[k]
            fs = 0.0 if fs < 0.0 else (1.0 if fs > 1.0 else fs)
            h_cmd = u_ref[k] + fs * d_u[k]
            v_sched = v_ref[k] + fs * d_v[k]
            # speed: schedule error (t_p - t > 0: ahead of schedule) slows the aircraft
            v_cmd = v_sched * (1.0 - k_schedule_gain * (t_p - t))
            hi, lo = 1.1 * v_sched, 0.9 * v_sched
            v_cmd = hi if v_cmd > hi else (lo if v_cmd < lo else v_cmd)
            v_cmd = v_hi if v_cmd > v_hi else (v_lo if v_cmd < v_lo else v_cmd)
            vt_safe = vt if vt > 1.0 else 1.0
            gamma_cmd = (h_cmd - u) / (k_alt_time_s * vt_safe)
            deficit = v_cmd - vt
            if deficit > 0.0:  # slow: speed before height (no climb 1 band below, dive at 2)
                cap = gm * (1.0 - deficit * inv_dv)
                gamma_cmd = cap if gamma_cmd > cap else gamma_cmd
            gamma_cmd = gm if gamma_cmd > gm else (-gm if gamma_cmd < -gm else gamma_cmd)
            cphi = cos(phi)
            n_cmd = cos(gamma) / (cphi if cphi > 0.2 else 0.2) + vt * k_gamma_to_n_g * (
                gamma_cmd - gamma
            )
            n_cmd = 0.0 if n_cmd < 0.0 else (n_max if n_cmd > n_max else n_cmd)
            n_err = n_cmd - nz
            i_n += k_n_i_dt * n_err
            i_n = 0.5 if i_n > 0.5 else (-0.5 if i_n < -0.5 else i_n)
            elevator = elev0 - k_elev_ff * (n_cmd - 1.0) - k_n_p * n_err - i_n
            v_err = v_cmd - vt
            i_speed += k_speed_i_dt * v_err
            i_speed = 0.6 if i_speed > 0.6 else (-0.6 if i_speed < -0.6 else i_speed)
            throttle = thr0 + k_speed_p * v_err + i_speed
            s, lost = tick(aileron, elevator, rudder, throttle, steps)
        self._i_roll, self._i_n, self._i_speed = i_roll, i_n, i_speed
        return _track(rec, ac.lost, ac.frame)


class _Segments:
    """A reference as plain lists for the guidance loop: samples plus per-segment differences.

    One extra sample is appended past the end (and past ``until_s``), continuing straight along
    the last course at the last ground speed and altitude, wings level. The path direction
    ``psi`` is the reference's ground course (:attr:`Reference.track`). ``tb`` is tan of the bank
    feed-forward (the reference bank rate-limited by ``_centred_rate_limit``).
    """

    def __init__(self, reference: Reference, until_s: float, rate_lim: float) -> None:
        t = np.asarray(reference.t, dtype=np.float64)
        # the path's direction is the ground course (the heading in still air)
        psi = np.unwrap(np.asarray(reference.track, dtype=np.float64))
        v = np.asarray(reference.airspeed, dtype=np.float64)
        phi = _centred_rate_limit(t.tolist(), np.asarray(reference.bank, np.float64).tolist(),
                                  rate_lim)  # fmt: skip
        extra = max(until_s - float(t[-1]), 0.0) + 60.0
        go = _end_ground_speed(reference) * extra
        k = t.size
        # rows t, e, n, u, psi, v, tb, each with the extra sample; differences in one call
        rows = np.empty((7, k + 1))
        rows[:6, :k] = t, reference.east, reference.north, reference.up, psi, v
        rows[:6, k] = (t[-1] + extra, reference.east[-1] + go * math.sin(psi[-1]),
                       reference.north[-1] + go * math.cos(psi[-1]), reference.up[-1], psi[-1],
                       v[-1])  # fmt: skip
        rows[6] = np.tan(np.append(phi, 0.0))
        d = np.diff(rows, axis=1)
        de, dn, dt = d[1], d[2], d[0]
        seg2 = de * de + dn * dn
        inv_dt = np.divide(1.0, dt, out=np.zeros_like(dt), where=dt > 0.0)
        inv_seg2 = np.divide(1.0, seg2, out=np.zeros_like(seg2), where=seg2 > 0.0)
        self.t, self.e, self.n, self.u, self.psi, self.v, self.tb = rows.tolist()
        self.dt, self.de, self.dn, self.du, self.dpsi, self.dv, self.dtb = d.tolist()
        self.inv_dt, self.inv_seg2 = inv_dt.tolist(), inv_seg2.tolist()


def _end_ground_speed(reference: Reference) -> float:
    """Ground speed (m/s) at the reference's end: its airspeed in still air, else the last leg's."""
    if reference.course is None or len(reference.t) < 2:
        return float(reference.airspeed[-1])
    dt = float(reference.t[-1] - reference.t[-2])
    if dt <= 0.0:
        return float(reference.airspeed[-1])
    return math.hypot(float(reference.east[-1] - reference.east[-2]),
                      float(reference.north[-1] - reference.north[-2])) / dt  # fmt: skip


def _centred_rate_limit(t: list[float], bank: list[float], rate: float) -> list[float]:
    """Bank feed-forward (rad) the roll loop can follow: steps become ramps of slope ``rate``.

    The mean of a forward and a backward pass, each limited to ``2 * rate``, turns a step at
    ``t0`` into a ramp of slope ``rate`` centred on ``t0`` (so the path error of the roll-in is
    symmetric about the reference's corner); an already flyable profile passes unchanged.
    """
    n = len(t)
    fwd = bank[:]
    bwd = bank[:]
    two = 2.0 * rate
    for i in range(1, n):
        step = two * (t[i] - t[i - 1])
        prev = fwd[i - 1]
        if fwd[i] > prev + step:
            fwd[i] = prev + step
        elif fwd[i] < prev - step:
            fwd[i] = prev - step
    for i in range(n - 2, -1, -1):
        step = two * (t[i + 1] - t[i])
        nxt = bwd[i + 1]
        if bwd[i] > nxt + step:
            bwd[i] = nxt + step
        elif bwd[i] < nxt - step:
            bwd[i] = nxt - step
    return [0.5 * (a + b) for a, b in zip(fwd, bwd, strict=True)]


def _track(rec: list[float], lost: LostStatus | None, frame: LocalFrame) -> FlownTrack:
    """Build a FlownTrack from ``Aircraft.guidance_sample`` reads laid end to end (pymap3d ENU)."""
    a = np.asarray(rec, dtype=np.float64).reshape(-1, len(GuidanceSample._fields))
    col = {name: a[:, k] for name, k in GUIDANCE_COLUMN.items()}
    east, north, up = frame.to_enu(col["lat"], col["lon"], col["alt"])
    return FlownTrack(
        t=col["t"], east=east, north=north, up=up,
        heading=np.mod(col["heading"], 2.0 * np.pi), bank=col["roll"], airspeed=col["airspeed"],
        load_factor=col["load_factor"], lat=col["lat"], lon=col["lon"], alt=col["alt"], lost=lost,
    )  # fmt: skip
