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
JSBSim at the aircraft's rate (default 120 Hz). The laws are :mod:`flight.autopilot_laws`,
written once for floats and for (n,) arrays: :class:`GuidanceLoop` runs them on floats for one
aircraft (plain lists, one call to the aircraft per tick, ``Aircraft.tick``: command, step,
check for loss, read; loss is checked once per tick, after the tick's integration steps), and
:func:`lockstep_commands` on arrays for n aircraft in lockstep.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.aircraft import Aircraft
from flight.aircraft_state import GUIDANCE_COLUMN, GuidanceSample, LostStatus
from flight.autopilot_gains import AutopilotGains, AutopilotLimits, measure_authority
from flight.autopilot_laws import (
    ARRAY,
    SCALAR,
    LawConstants,
    Ops,
    Values,
    bank_command,
    interpolate,
    lateral_accel,
    lead_bank,
    path_point,
    roll_law,
    speed_command,
    throttle_law,
    vertical_law,
)
from flight.envelope import Envelope
from flight.local_frame import LocalFrame
from flight.path_segments import (
    ReferenceSegments,
    StackedSegments,
    lead_segment,
    lead_segments,
    project,
    project_many,
)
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
        limits: AutopilotLimits | None = None,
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
        self.limits = limits if limits is not None else AutopilotLimits()
        self.reset()

    def reset(self) -> None:
        """Clear the loops' integrators (call after re-trimming the aircraft)."""
        self._trim = self.aircraft.trim_controls
        self._i_roll = 0.0
        self._i_n = 0.0
        self._i_speed = 0.0

    def fly(self, reference: Reference, until_s: float) -> FlownTrack:
        """Follow ``reference`` until aircraft time ``until_s`` (s) or loss; return the track.

        Past the reference's end the target continues straight along its last heading at its
        last airspeed and altitude, wings level.
        """
        ac = self.aircraft
        loop = GuidanceLoop(self, reference, until_s)
        rec: list[float] = []  # the reads' values one after another (GUIDANCE_COLUMN order)
        record, tick, commands = rec.extend, ac.tick, loop.commands
        steps = self.steps_per_tick
        s = ac.guidance_sample()
        lost = ac.lost
        while True:
            record(s)
            if lost is not None or s[0] >= until_s - 1e-9:
                break
            s, lost = tick(*commands(s), steps)
        self._i_roll, self._i_n, self._i_speed = loop.i_roll, loop.i_n, loop.i_speed
        return _track(rec, ac.lost, ac.frame)


class GuidanceLoop:
    """The guidance of one aircraft along one reference: cursors, integrators, constants.

    ``commands`` turns each tick's :class:`~flight.aircraft_state.GuidanceSample` into the controls
    (aileron, elevator, rudder, throttle), the laws of :mod:`flight.autopilot_laws` on floats.
    The integrators start from, and :meth:`Autopilot.fly` hands them back to, the autopilot.
    """

    def __init__(self, autopilot: Autopilot, reference: Reference, until_s: float) -> None:
        a = autopilot
        self.c = LawConstants.of(a.gains, a.limits, a.envelope, a._trim, a.dt)
        self.seg = ReferenceSegments(reference, until_s, self.c.rate_lim)
        self.window = a.limits.window_s
        self.j = self.k = self.m = 0  # path segment, schedule and feed-forward (lead) cursors
        self.i_roll, self.i_n, self.i_speed = a._i_roll, a._i_n, a._i_speed

    def commands(self, s: GuidanceSample) -> tuple[float, float, float, float]:
        """Return the controls for the read ``s``; moves the cursors and the integrators."""
        o, c, r = SCALAR, self.c, self.seg
        t, e, n, u, ve, vn, gamma, phi, phi_dot, _, vt, beta, nz, _, _, _ = s
        j, k, f = project(r, t, e, n, self.j, self.k, self.window)
        pe, pn, psi_p, t_p = path_point(o, f, (r.e[j], r.n[j], r.psi[j], r.t[j], r.de[j],
                                               r.dn[j], r.dpsi[j], r.dt[j]))  # fmt: skip
        a_lat = lateral_accel(o, c, e, n, ve, vn, pe, pn, psi_p)
        t_lead = t_p + c.lead_s
        m = lead_segment(r, self.m, j, t_lead)
        tb_cmd, p_ff = lead_bank(o, a_lat, t_lead, (r.t[m], r.tb[m], r.dtb[m], r.inv_dt[m]))
        phi_cmd, p_ff, b_lim = bank_command(o, c, tb_cmd, p_ff, vt)
        aileron, rudder, self.i_roll = roll_law(o, c, phi, phi_dot, beta, phi_cmd, p_ff, b_lim,
                                                self.i_roll)  # fmt: skip
        fs = (t - r.t[k]) * r.inv_dt[k]
        v_cmd = speed_command(o, c, interpolate(o, fs, r.v[k], r.dv[k]), t_p, t)
        elevator, self.i_n = vertical_law(o, c, interpolate(o, fs, r.u[k], r.du[k]), u, vt,
                                          v_cmd, gamma, phi, nz, self.i_n)  # fmt: skip
        throttle, self.i_speed = throttle_law(o, c, v_cmd, vt, self.i_speed)
        self.j, self.k, self.m = j, k, m
        return aileron, elevator, rudder, throttle


@dataclass
class LockstepState:
    """Cursors (``j`` path, ``k`` schedule, ``m`` lead) and integrators of n aircraft, (n,) each."""

    j: NDArray[np.int64]
    k: NDArray[np.int64]
    m: NDArray[np.int64]
    i_roll: NDArray[np.float64]
    i_n: NDArray[np.float64]
    i_speed: NDArray[np.float64]


def lockstep_commands(
    c: LawConstants, r: StackedSegments, s: NDArray[np.float64], st: LockstepState,
    window: float, o: Ops = ARRAY,
) -> tuple[Values, Values, Values, Values]:
    """Run :meth:`GuidanceLoop.commands` for n aircraft in lockstep, on (n,) arrays.

    ``s``: (16, n) reads, rows as :class:`~flight.aircraft_state.GuidanceSample`; ``c`` from
    :meth:`LawConstants.stack`; ``st`` is updated in place. Returns aileron, elevator, rudder,
    throttle, (n,) each.
    """
    t, e, n, u, ve, vn, gamma, phi, phi_dot, _, vt, beta, nz, _, _, _ = s
    rows = np.arange(t.size)
    j, k, f = project_many(r, t, e, n, st.j, st.k, window)
    pe, pn, psi_p, t_p = path_point(o, f, tuple(getattr(r, x)[rows, j] for x in (
        "e", "n", "psi", "t", "de", "dn", "dpsi", "dt")))  # fmt: skip
    a_lat = lateral_accel(o, c, e, n, ve, vn, pe, pn, psi_p)
    t_lead = t_p + c.lead_s
    m = lead_segments(r, st.m, j, t_lead)
    tb_cmd, p_ff = lead_bank(o, a_lat, t_lead, (r.t[rows, m], r.tb[rows, m], r.dtb[rows, m],
                                                r.inv_dt[rows, m]))  # fmt: skip
    phi_cmd, p_ff, b_lim = bank_command(o, c, tb_cmd, p_ff, vt)
    aileron, rudder, st.i_roll = roll_law(o, c, phi, phi_dot, beta, phi_cmd, p_ff, b_lim,
                                          st.i_roll)  # fmt: skip
    fs = (t - r.t[rows, k]) * r.inv_dt[rows, k]
    v_cmd = speed_command(o, c, interpolate(o, fs, r.v[rows, k], r.dv[rows, k]), t_p, t)
    elevator, st.i_n = vertical_law(o, c, interpolate(o, fs, r.u[rows, k], r.du[rows, k]), u,
                                    vt, v_cmd, gamma, phi, nz, st.i_n)  # fmt: skip
    throttle, st.i_speed = throttle_law(o, c, v_cmd, vt, st.i_speed)
    st.j, st.k, st.m = j, k, m
    return aileron, elevator, rudder, throttle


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
