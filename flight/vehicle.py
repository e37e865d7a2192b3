"""One vehicle's flight stack: a JSBSim aircraft, its autopilot and its trajectory generator.

A :class:`VehicleStack` is the stateful lower level of the paper's Fig. 1 for one vehicle: each
planner step it turns timed waypoints into a reference (the CasADi generator, receding horizon,
warm-started) and flies the aircraft along it until the step's end (JSBSim under the
autopilot). Its inputs (:class:`VehicleSetup`, :class:`StepOrder`) and output
(:class:`StepResult`) are picklable, so a worker can own the stack (:mod:`flight.fleet`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from flight.envelope import Envelope, TrimRange
from flight.reference import Reference, TimedWaypoints

if TYPE_CHECKING:
    from flight.autopilot_gains import Authority
    from flight.guidance import FlownTrack
    from flight.trajectory_settings import TrajectorySettings


FT = 0.3048
"""Metres per foot."""

TURBULENCE_SEVERITY = {"light": 3, "moderate": 4, "severe": 6}
"""MIL-F-8785C probability-of-exceedance index JSBSim uses for each turbulence level."""


@dataclass(frozen=True)
class Wind:
    """Steady wind (m/s, direction blown from, rad clockwise from north) and turbulence level.

    ``planned``: whether the trajectory generator knows the steady wind (else it plans in still
    air and only the autopilot's path following absorbs the drift).
    """

    speed_mps: float
    from_rad: float
    turbulence: str = "none"
    planned: bool = True


@dataclass(frozen=True)
class VehicleSetup:
    """What a worker needs to build one vehicle's stack (picklable).

    ``start``: ``(east, north, up)`` m and ``heading`` rad of the trimmed start, at
    ``airspeed_mps``. ``origin``: ``(lat deg, lon deg, alt m)`` of the local frame.
    ``keep_in``: the rectangle (m) the trajectory generator keeps its references in.
    ``trim_range`` and ``authority``: the model's, measured once by the caller (a worker
    process would otherwise measure them again); ``trajectory``: the generator's settings.
    """

    vehicle_id: int
    model: str
    aircraft_dir: str | None
    envelope: Envelope
    origin: tuple[float, float, float]
    start: tuple[float, float, float]
    heading_rad: float
    airspeed_mps: float
    trim_range: TrimRange
    authority: Authority
    trajectory: TrajectorySettings
    wind: Wind | None = None
    rate_hz: float = 120.0
    keep_in: tuple[float, float, float, float] | None = None


Fault = Literal["engine", "guidance"]


@dataclass(frozen=True)
class StepOrder:
    """One vehicle's order for one step: reach ``waypoints`` and fly until ``t_end`` s.

    ``faults``: failures switched on at the start of this step (they stay on).
    """

    vehicle_id: int
    waypoints: TimedWaypoints
    t_end: float
    up: float
    faults: tuple[Fault, ...] = ()


@dataclass(frozen=True)
class StepResult:
    """What one vehicle did in one step (SI units, ENU m, rad).

    ``flown``: samples ``t, east, north, up, heading, bank, airspeed, load_factor`` (k,) of the
    step (first sample at the step's start). ``reference``: the reference used, cut to the step.
    ``report``: the step's ``flight.checks.track_report`` fields (empty for a one-sample step).
    ``lost``: ``(reason, time_s)`` or None; ``lost_detail``: the loss check's figures (e.g. the
    angle of attack against the stall limit), empty if not lost.
    """

    vehicle_id: int
    flown: dict[str, NDArray[np.float64]]
    reference: dict[str, NDArray[np.float64]]
    fallback: bool
    fallback_reason: str
    solve_time_s: float
    fly_time_s: float
    report: dict[str, float]
    lost: tuple[str, float] | None
    lost_detail: str = ""


class VehicleStack:
    """Aircraft + autopilot + trajectory generator of one vehicle."""

    def __init__(self, setup: VehicleSetup) -> None:
        from flight.aircraft import Aircraft
        from flight.autopilot_gains import AutopilotGains
        from flight.guidance import Autopilot
        from flight.local_frame import LocalFrame
        from flight.trajectory import TrajectoryGenerator

        self.setup = setup
        frame = LocalFrame(*setup.origin)
        self.aircraft = Aircraft(
            setup.model, frame, aircraft_dir=setup.aircraft_dir, rate_hz=setup.rate_hz,
            envelope=setup.envelope, trim_range=setup.trim_range,
        )
        e, n, u = setup.start
        self.aircraft.trim(e, n, u, setup.heading_rad, setup.airspeed_mps)
        if setup.wind is not None:
            set_wind(self.aircraft.fdm, setup.wind)
        gains = AutopilotGains.derive(
            setup.envelope, setup.authority, max(self.aircraft.trim_controls.throttle, 0.1)
        )
        self.autopilot = Autopilot(self.aircraft, setup.envelope, gains=gains)
        self.generator = TrajectoryGenerator(
            setup.envelope, setup.trajectory,
            wind_en=(wind_vector(setup.wind) if setup.wind is not None and setup.wind.planned
                     else (0.0, 0.0)),
            keep_in=setup.keep_in,
        )
        self.faults: set[str] = set()
        self.lost: tuple[str, float] | None = None
        self.lost_detail = ""
        self._last = self.aircraft.state

    def step(self, order: StepOrder) -> StepResult:
        """Plan the reference, fly it until ``order.t_end``; a lost aircraft flies no more."""
        for fault in order.faults:
            if fault not in self.faults:
                self.faults.add(fault)
                if fault == "engine":
                    cut_engines(self.aircraft.fdm)
        st = self._last
        t0 = st.time
        bank = float(st.roll)
        solve_start = time.perf_counter()
        if "guidance" in self.faults:
            ref = hold_heading(t0, order.t_end, st.east, st.north, order.up, st.heading,
                               st.airspeed)
            fallback, reason = False, ""
        else:
            ref = self.generator.plan(
                t0, st.east, st.north, st.heading, bank, st.airspeed, order.waypoints,
                up=order.up,
            )
            info = self.generator.last
            fallback = bool(ref.fallback)
            reason = info.reason if info is not None else ""
        solve_s = time.perf_counter() - solve_start
        fly_start = time.perf_counter()
        track = self.autopilot.fly(ref, order.t_end)
        fly_s = time.perf_counter() - fly_start
        status = self.aircraft.lost
        if status is not None:
            self.lost = (status.reason, float(status.time_s))
            self.lost_detail = status.detail
        else:
            self._last = self.aircraft.state
        flown = {k: np.asarray(getattr(track, k), dtype=np.float64)
                 for k in ("t", "east", "north", "up", "heading", "bank", "airspeed",
                           "load_factor")}
        report = _track_report(track, ref, self.setup.envelope) if flown["t"].size > 1 else {}
        return StepResult(
            vehicle_id=self.setup.vehicle_id,
            flown=flown,
            reference=_cut(ref, t0, order.t_end),
            fallback=fallback,
            fallback_reason=reason,
            solve_time_s=solve_s,
            fly_time_s=fly_s,
            report=report,
            lost=self.lost,
            lost_detail=self.lost_detail,
        )

    def solver_stats(self) -> dict[str, float]:
        """Return the generator's counters and solve-time figures."""
        return self.generator.stats.summary()


def _track_report(track: FlownTrack, ref: Reference, envelope: Envelope) -> dict[str, float]:
    """``flight.checks.track_report`` of a flown step as a plain dict of its numeric fields."""
    from flight.checks import track_report

    return {k: float(v) for k, v in vars(track_report(track, ref, envelope)).items()}


def _cut(ref: Reference, t0: float, t1: float) -> dict[str, NDArray[np.float64]]:
    """Cut a reference to its samples with ``t0 <= t <= t1``."""
    keep = (ref.t >= t0 - 1e-9) & (ref.t <= t1 + 1e-9)
    return {k: np.asarray(getattr(ref, k))[keep]
            for k in ("t", "east", "north", "up", "heading", "bank", "airspeed")}


def hold_heading(
    t0: float, t1: float, east: float, north: float, up: float, heading: float, airspeed: float
) -> Reference:
    """Make a straight, level reference along ``heading`` (rad) at ``airspeed`` (m/s), t0 to t1.

    What a vehicle whose guidance has failed flies: it ignores its waypoints.
    """
    t = np.linspace(t0, max(t1, t0 + 1e-3), 21)
    d = airspeed * (t - t0)
    return Reference(
        t=t, east=east + d * math.sin(heading), north=north + d * math.cos(heading),
        up=np.full(t.size, up), heading=np.full(t.size, heading % (2 * math.pi)),
        bank=np.zeros(t.size), airspeed=np.full(t.size, airspeed), fallback=False,
    )


def wind_vector(wind: Wind) -> tuple[float, float]:
    """Velocity ``(east, north)`` m/s of the air mass of a steady wind blowing from ``from_rad``."""
    return (-wind.speed_mps * math.sin(wind.from_rad), -wind.speed_mps * math.cos(wind.from_rad))


def set_wind(fdm: Any, wind: Wind) -> None:
    """Steady wind (and turbulence) through JSBSim's atmosphere properties.

    JSBSim's ``atmosphere/wind-north-fps``/``wind-east-fps`` give the velocity the air moves
    *to*; a wind from ``from_rad`` blows towards ``from_rad + pi``.
    """
    v = wind.speed_mps / FT
    w_e, w_n = wind_vector(wind)
    fdm["atmosphere/wind-north-fps"] = w_n / FT
    fdm["atmosphere/wind-east-fps"] = w_e / FT
    fdm["atmosphere/wind-down-fps"] = 0.0
    if wind.turbulence != "none":
        fdm["atmosphere/turb-type"] = 3  # MIL-F-8785C / Tustin (ttMilspec)
        fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = max(v, 1.0)
        fdm["atmosphere/turbulence/milspec/severity"] = TURBULENCE_SEVERITY[wind.turbulence]


def cut_engines(fdm: Any) -> None:
    """Induced engine failure: empty every fuel tank, so all engines (piston or turbine) starve.

    (The c172x's mixture command is overridden by its own FCS; fuel starvation works for every
    engine type JSBSim models.)
    """
    pm = fdm.get_property_manager()
    i = 0
    while pm.hasNode(f"propulsion/tank[{i}]/contents-lbs"):
        fdm[f"propulsion/tank[{i}]/contents-lbs"] = 0.0
        i += 1
    if pm.hasNode("propulsion/magneto_cmd"):
        fdm["propulsion/magneto_cmd"] = 0
