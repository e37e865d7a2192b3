"""One JSBSim aircraft: trimmed start, stepping, fast state reads and loss detection.

Each ``Aircraft`` owns one ``FGFDMExec``. Positions are in a ``LocalFrame`` (ENU, m); the
terrain is flat at the frame origin's altitude, so ``up`` is height above ground near the
origin. Heading is radians clockwise from north, bank (roll) positive right wing down.
An aircraft that touches down or sinks below ``floor_m``, stalls or returns NaN is flagged lost
(``lost``); stepping it again raises ``AircraftLost``. Its state reads and records are in
:mod:`flight.aircraft_state`.
"""

from __future__ import annotations

import math
import os

import jsbsim
import numpy as np

from flight.aircraft_state import (
    AircraftLost,
    AircraftState,
    Controls,
    GuidanceSample,
    LostStatus,
    Sample,
)
from flight.envelope import (
    LOSS_FLOOR_M,
    Envelope,
    TrimRange,
    envelope_for,
    measure_trim_range,
)
from flight.local_frame import LocalFrame
from flight.models import FT, engine_count, make_fdm, trim_level

# Properties read by Aircraft.sample(), in this order (unpacked by name in ``sample``).
_SAMPLE_PROPS = (
    "simulation/sim-time-sec",
    "position/lat-geod-deg",
    "position/long-gc-deg",
    "position/geod-alt-ft",
    "velocities/v-east-fps",
    "velocities/v-north-fps",
    "velocities/v-down-fps",
    "attitude/phi-rad",
    "attitude/theta-rad",
    "attitude/psi-rad",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "velocities/vtrue-fps",
    "aero/alpha-rad",
    "aero/beta-rad",
    "accelerations/Nz",
    "position/h-agl-ft",
)


# Order of the values read by Aircraft.guidance_sample() (the guidance loop's one read per tick).
_GUIDANCE_PROPS = (
    "simulation/sim-time-sec",
    "position/lat-geod-deg",
    "position/long-gc-deg",
    "position/geod-alt-ft",
    "velocities/v-east-fps",
    "velocities/v-north-fps",
    "flight-path/gamma-rad",
    "attitude/phi-rad",
    "velocities/phidot-rad_sec",
    "attitude/psi-rad",
    "velocities/vtrue-fps",
    "aero/beta-rad",
    "accelerations/Nz",
)

# What ``Aircraft.tick`` reads after stepping: the guidance read, then what only the loss check
# needs (the check's other values, time, true airspeed, roll and latitude, are in the read).
_TICK_PROPS = (*_GUIDANCE_PROPS, "position/h-agl-ft", "aero/alpha-rad")


def _node(pm: jsbsim.FGPropertyManager, name: str) -> jsbsim.FGPropertyNode:
    """Look up a JSBSim property node once, so reads skip the name lookup."""
    node = pm.get_node(name, False)
    if node is None:
        raise KeyError(f"JSBSim model has no property {name!r}")
    return node




class Aircraft:
    """A JSBSim model flying in a local frame, with loss detection.

    ``model`` is a bundled model name (default ``c172x``) or one in ``aircraft_dir``;
    ``rate_hz`` the integration rate. Loss limits: ``floor_m`` height above ground (m) below
    which the aircraft counts as crashed; stall when alpha exceeds the model's stall angle of attack
    (the angle at its lowest level-trim speed, ``measure_trim_range``) plus
    ``stall_alpha_margin_rad``, or airspeed drops below ``stall_speed_factor * v_min``, for
    ``stall_hold_s`` seconds. ``trim_range``: the model's ``measure_trim_range`` when the
    caller has it (a worker process given the parent's measurement), else measured (cached).
    """

    def __init__(
        self,
        model: str = "c172x",
        frame: LocalFrame | None = None,
        *,
        aircraft_dir: str | os.PathLike[str] | None = None,
        rate_hz: float = 120.0,
        envelope: Envelope | None = None,
        floor_m: float = LOSS_FLOOR_M,
        stall_hold_s: float = 1.0,
        stall_alpha_margin_rad: float = math.radians(2.0),
        stall_speed_factor: float = 0.9,
        trim_range: TrimRange | None = None,
    ) -> None:
        self.model = model
        self.frame = frame if frame is not None else LocalFrame(0.0, 0.0, 0.0)
        folder = str(aircraft_dir) if aircraft_dir is not None else None
        self.aircraft_dir = folder
        self.fdm = make_fdm(model, folder, rate_hz)
        self.envelope = envelope if envelope is not None else envelope_for(model, folder)
        if trim_range is None:
            trim_range = measure_trim_range(model, folder)
        self.dt = 1.0 / rate_hz
        self.floor_m = floor_m
        self.stall_alpha_rad = trim_range.alpha_low_rad + stall_alpha_margin_rad
        self.stall_speed_mps = stall_speed_factor * self.envelope.v_min_mps
        self.stall_hold_s = stall_hold_s
        pm = self.fdm.get_property_manager()
        nodes = {name: _node(pm, name) for name in _SAMPLE_PROPS}
        self._nodes = list(nodes.values())
        self._time_node = nodes["simulation/sim-time-sec"]
        self._lat_node = nodes["position/lat-geod-deg"]
        self._lon_node = nodes["position/long-gc-deg"]
        self._alt_node = nodes["position/geod-alt-ft"]
        self._roll_node = nodes["attitude/phi-rad"]
        self._tas_node = nodes["velocities/vtrue-fps"]
        self._alpha_node = nodes["aero/alpha-rad"]
        self._agl_node = nodes["position/h-agl-ft"]
        self._guidance_reads = [_node(pm, name).get_double_value for name in _GUIDANCE_PROPS]
        self._tick_reads = [_node(pm, name).get_double_value for name in _TICK_PROPS]
        self._aileron = _node(pm, "fcs/aileron-cmd-norm")
        self._elevator = _node(pm, "fcs/elevator-cmd-norm")
        self._rudder = _node(pm, "fcs/rudder-cmd-norm")
        self._throttles = [
            _node(pm, f"fcs/throttle-cmd-norm[{i}]") for i in range(engine_count(self.fdm))
        ]
        self._lost: LostStatus | None = None
        self._stall_time = 0.0
        self._trimmed = False
        self.trim_controls = Controls(0.0, 0.0, 0.0, 0.0)
        self._anchor = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._jac: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)

    @property
    def lost(self) -> LostStatus | None:
        """Why and when the aircraft was lost, or None while it flies."""
        return self._lost

    @property
    def time(self) -> float:
        """Simulation time, s (0 at trim)."""
        return float(self._time_node.get_double_value())

    def trim(
        self, east: float, north: float, up: float, heading_rad: float, airspeed_mps: float
    ) -> AircraftState:
        """Start trimmed in wings-level level flight at an ENU position, heading, true airspeed.

        Resets the simulation clock and the loss status. Raises TrimError when JSBSim cannot
        trim (for example an airspeed outside the model's level-flight range).
        """
        lat, lon, alt = self.frame.to_geodetic(east, north, up)
        trim_level(self.fdm, lat, lon, alt, self.frame.alt0_m, heading_rad, airspeed_mps)
        self.fdm.set_sim_time(0.0)
        self._lost = None
        self._stall_time = 0.0
        self._trimmed = True
        self.trim_controls = Controls(
            self._aileron.get_double_value(),
            self._elevator.get_double_value(),
            self._rudder.get_double_value(),
            self._throttles[0].get_double_value() if self._throttles else 0.0,
        )
        self._set_anchor(lat, lon, alt)
        return self.state

    def set_controls(self, aileron: float, elevator: float, rudder: float, throttle: float) -> None:
        """Command the control surfaces and all throttles (clipped to their ranges)."""
        # each clip is exactly ``-1.0 if x < -1.0 else min(x, 1.0)`` (NaN passes through)
        self._aileron.set_double_value(-1.0 if aileron < -1.0 else
                                       (1.0 if aileron > 1.0 else aileron))  # fmt: skip
        self._elevator.set_double_value(-1.0 if elevator < -1.0 else
                                        (1.0 if elevator > 1.0 else elevator))  # fmt: skip
        self._rudder.set_double_value(-1.0 if rudder < -1.0 else (1.0 if rudder > 1.0 else rudder))
        thr = 0.0 if throttle < 0.0 else (1.0 if throttle > 1.0 else throttle)
        for node in self._throttles:
            node.set_double_value(thr)

    def step(self, n: int = 1) -> LostStatus | None:
        """Advance ``n`` integration steps, then check for loss; returns the loss status.

        Raises AircraftLost if the aircraft was already lost, RuntimeError before ``trim``.
        """
        self._advance(n)
        t = self._time_node.get_double_value()
        agl = self._agl_node.get_double_value() * FT
        tas = self._tas_node.get_double_value() * FT
        alpha = self._alpha_node.get_double_value()
        roll, lat = self._roll_node.get_double_value(), self._lat_node.get_double_value()
        self._check(t, agl, tas, alpha, roll, lat, n * self.dt)
        return self._lost

    def tick(
        self, aileron: float, elevator: float, rudder: float, throttle: float, n: int
    ) -> tuple[GuidanceSample, LostStatus | None]:
        """One guidance tick: ``set_controls``, ``step(n)``, then ``guidance_sample``.

        The same values as those three calls, in one: the loss check takes what it shares
        with the guidance read from that read. Returns the read and the loss status.
        """
        self.set_controls(aileron, elevator, rudder, throttle)
        self._advance(n)
        t, lat, lon, alt_ft, ve, vn, gam, phi, phid, psi, vt, beta, nz, agl_ft, alpha = [
            f() for f in self._tick_reads
        ]
        tas = vt * FT
        self._check(t, agl_ft * FT, tas, alpha, phi, lat, n * self.dt)
        alt = alt_ft * FT
        e, n_, u = self._local_enu(lat, lon, alt)
        return GuidanceSample(
            t, e, n_, u, ve * FT, vn * FT, gam, phi, phid, psi, tas, beta, nz, lat, lon, alt
        ), self._lost

    def _advance(self, n: int) -> None:
        """Run ``n`` JSBSim integration steps (AircraftLost when lost, RuntimeError untrimmed)."""
        if self._lost is not None:
            raise AircraftLost(self._lost)
        if not self._trimmed:
            raise RuntimeError("call trim() before stepping the aircraft")
        run = self.fdm.run
        for _ in range(n):
            run()

    def sample(self) -> Sample:
        """Fast raw read of the full state (:class:`Sample`).

        East/north/up use a local linearisation of the frame, re-anchored (exactly, via
        pymap3d) every ~1 km, good to a few decimetres.
        """
        t, lat, lon, alt_ft, ve, vn, vd, phi, theta, psi, p, q, r, vt, alpha, beta, nz, agl = [
            node.get_double_value() for node in self._nodes
        ]
        alt = alt_ft * FT
        e, n, u = self._local_enu(lat, lon, alt)
        return Sample(
            t, e, n, u, ve * FT, vn * FT, -vd * FT, phi, theta, psi, p, q, r, vt * FT, alpha,
            beta, nz, agl * FT, lat, lon, alt,
        )  # fmt: skip

    def guidance_sample(self) -> GuidanceSample:
        """Read what the guidance loop needs, fewer properties than ``sample`` (floats, SI).

        ENU as in ``sample``.
        """
        t, lat, lon, alt_ft, ve, vn, gam, phi, phid, psi, vt, beta, nz = [
            f() for f in self._guidance_reads
        ]
        alt = alt_ft * FT
        e, n, u = self._local_enu(lat, lon, alt)
        return GuidanceSample(
            t, e, n, u, ve * FT, vn * FT, gam, phi, phid, psi, vt * FT, beta, nz, lat, lon, alt
        )

    def geodetic(self) -> tuple[float, float, float]:
        """Return the current latitude (deg), longitude (deg), ellipsoid height (m)."""
        return (
            self._lat_node.get_double_value(),
            self._lon_node.get_double_value(),
            self._alt_node.get_double_value() * FT,
        )

    @property
    def state(self) -> AircraftState:
        """The current state, ENU position converted exactly with the frame (pymap3d)."""
        s = self.sample()
        e, n, u = self.frame.to_enu(s.lat, s.lon, s.alt)
        return AircraftState(
            time=s.t, east=e, north=n, up=u, lat=s.lat, lon=s.lon, alt=s.alt,
            v_east=s.v_east, v_north=s.v_north, v_up=s.v_up, roll=s.roll, pitch=s.pitch,
            heading=s.heading % (2.0 * math.pi), airspeed=s.airspeed, load_factor=s.load_factor,
            alpha=s.alpha,
        )  # fmt: skip

    def _local_enu(self, lat: float, lon: float, alt: float) -> tuple[float, float, float]:
        """ENU (m) of a geodetic point by the anchor's linearisation, re-anchored past ~1 km.

        The fast conversion of ``sample`` and ``guidance_sample`` (good to a few decimetres);
        ``state`` converts exactly.
        """
        a = self._anchor
        dlat, dlon, dalt = lat - a[0], lon - a[1], alt - a[2]
        if abs(dlat) > 0.01 or abs(dlon) > 0.01:
            self._set_anchor(lat, lon, alt)
            return self._anchor[3], self._anchor[4], self._anchor[5]
        j = self._jac
        return (
            a[3] + j[0] * dlat + j[1] * dlon + j[2] * dalt,
            a[4] + j[3] * dlat + j[4] * dlon + j[5] * dalt,
            a[5] + j[6] * dlat + j[7] * dlon + j[8] * dalt,
        )

    def _set_anchor(self, lat: float, lon: float, alt: float) -> None:
        """Linearise geodetic -> ENU at (lat, lon, alt) by central differences through pymap3d."""
        h_deg, h_m = 1e-4, 1.0
        pts = np.array(
            [[lat, lon, alt], [lat + h_deg, lon, alt], [lat - h_deg, lon, alt],
             [lat, lon + h_deg, alt], [lat, lon - h_deg, alt], [lat, lon, alt + h_m],
             [lat, lon, alt - h_m]]
        )  # fmt: skip
        e, n, u = self.frame.to_enu(pts[:, 0], pts[:, 1], pts[:, 2])
        enu = np.stack([e, n, u])
        d_lat = (enu[:, 1] - enu[:, 2]) / (2 * h_deg)
        d_lon = (enu[:, 3] - enu[:, 4]) / (2 * h_deg)
        d_alt = (enu[:, 5] - enu[:, 6]) / (2 * h_m)
        self._anchor = (lat, lon, alt, float(enu[0, 0]), float(enu[1, 0]), float(enu[2, 0]))
        self._jac = tuple(
            float(x) for row in range(3) for x in (d_lat[row], d_lon[row], d_alt[row])
        )

    def _check(
        self, t: float, agl: float, tas: float, alpha: float, roll: float, lat: float,
        elapsed_s: float,
    ) -> None:
        """Flag loss after a step of ``elapsed_s`` s: NaN, ground/floor, stall (sustained).

        From the state read after it: time s, height above ground m, true airspeed m/s, alpha
        and roll rad, latitude deg.
        """
        if math.isnan(agl + tas + alpha + roll + lat):
            self._lost = LostStatus("nan", t, "JSBSim returned NaN state values")
            return
        if agl < self.floor_m:
            self._lost = LostStatus(
                "ground", t, f"{agl:.1f} m above ground, floor {self.floor_m:.1f} m"
            )
            return
        if alpha > self.stall_alpha_rad or tas < self.stall_speed_mps:
            self._stall_time += elapsed_s
            if self._stall_time >= self.stall_hold_s - 1e-9:
                detail = (
                    f"alpha {math.degrees(alpha):.1f} deg (limit "
                    f"{math.degrees(self.stall_alpha_rad):.1f}), airspeed {tas:.1f} m/s (limit "
                    f"{self.stall_speed_mps:.1f}) for {self._stall_time:.1f} s"
                )
                self._lost = LostStatus("stall", t, detail)
        else:
            self._stall_time = 0.0
