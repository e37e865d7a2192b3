"""What an aircraft reads and reports: state reads, snapshots, controls and loss.

:class:`Sample` and :class:`GuidanceSample` are :class:`flight.aircraft.Aircraft`'s per-step
reads (the columns of their stacked arrays :data:`SAMPLE_COLUMN` and :data:`GUIDANCE_COLUMN`),
:class:`AircraftState` its snapshot, :class:`Controls` its commands; :class:`LostStatus` says
why and when it was lost, and :class:`AircraftLost` is raised on stepping it again.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

LOST_REASONS = ("nan", "ground", "stall")
"""The reasons an aircraft can be lost, in the order they are checked."""


class Sample(NamedTuple):
    """The full state read by :meth:`Aircraft.sample` (SI, ENU m in the aircraft's frame).

    Angles rad, rates rad/s (``p, q, r`` body rates), ``v_*`` and ``airspeed`` (true) m/s,
    ``load_factor`` g, ``h_agl`` m above ground, ``lat``/``lon`` deg, ``alt`` m (ellipsoid).
    """

    t: float
    east: float
    north: float
    up: float
    v_east: float
    v_north: float
    v_up: float
    roll: float
    pitch: float
    heading: float
    p: float
    q: float
    r: float
    airspeed: float
    alpha: float
    beta: float
    load_factor: float
    h_agl: float
    lat: float
    lon: float
    alt: float


class GuidanceSample(NamedTuple):
    """What the guidance loop reads per tick (:meth:`Aircraft.guidance_sample`), as in Sample.

    ``gamma``: flight-path angle rad; ``roll_rate``: the Euler bank rate (d roll / dt) rad/s.
    """

    t: float
    east: float
    north: float
    up: float
    v_east: float
    v_north: float
    gamma: float
    roll: float
    roll_rate: float
    heading: float
    airspeed: float
    beta: float
    load_factor: float
    lat: float
    lon: float
    alt: float


SAMPLE_COLUMN = {name: k for k, name in enumerate(Sample._fields)}
"""Column of each :class:`Sample` field in an array of stacked samples."""
GUIDANCE_COLUMN = {name: k for k, name in enumerate(GuidanceSample._fields)}
"""Column of each :class:`GuidanceSample` field in an array of stacked guidance samples."""


class AircraftLost(RuntimeError):
    """Raised when stepping an aircraft that has been flagged lost; carries the status."""

    def __init__(self, status: LostStatus) -> None:
        super().__init__(
            f"aircraft lost at t={status.time_s:.2f} s: {status.reason} ({status.detail})"
        )
        self.status = status

    def __reduce__(self) -> tuple[type[AircraftLost], tuple[LostStatus]]:
        """Pickle by the status (the message is derived), so it can cross to another process."""
        return (AircraftLost, (self.status,))


@dataclass(frozen=True)
class LostStatus:
    """Why and when an aircraft was lost: ``reason`` one of ``LOST_REASONS``, ``time_s`` s."""

    reason: str
    time_s: float
    detail: str


@dataclass(frozen=True)
class AircraftState:
    """A snapshot of the aircraft: SI units, ENU in the aircraft's frame, angles in rad."""

    time: float
    east: float
    north: float
    up: float
    lat: float
    lon: float
    alt: float
    v_east: float
    v_north: float
    v_up: float
    roll: float
    pitch: float
    heading: float
    airspeed: float
    load_factor: float
    alpha: float


@dataclass(frozen=True)
class Controls:
    """Normalised JSBSim commands: aileron, elevator, rudder in [-1, 1], throttle in [0, 1]."""

    aileron: float
    elevator: float
    rudder: float
    throttle: float
