"""Timed waypoints in and reference trajectories out: the contract between generator and tracker.

Frame: local ENU, metres, origin where the caller puts it. Heading is radians clockwise from
north (so velocity through the air east = V sin(psi), north = V cos(psi)); bank is radians,
right wing down positive (a positive bank turns right, increasing heading). In wind the ground
track's direction (the course) differs from the heading by the crab angle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class TimedWaypoints:
    """Points to pass, each with its time and a capture half-width.

    ``position``: (k, 2) east, north in m. ``time``: (k,) s, increasing. ``tolerance``: (k,) m,
    the half-width of the square box around each point that the aircraft must be inside at
    that time (half a cell, less a safety margin, for cell visits).
    """

    position: NDArray[np.float64]
    time: NDArray[np.float64]
    tolerance: NDArray[np.float64]

    def __post_init__(self) -> None:
        k = len(self.time)
        if self.position.shape != (k, 2) or self.tolerance.shape != (k,):
            raise ValueError(
                f"waypoint arrays disagree: position {self.position.shape}, time ({k},), "
                f"tolerance {self.tolerance.shape}; expected (k, 2), (k,), (k,)"
            )
        if k > 1 and np.any(np.diff(self.time) <= 0):
            raise ValueError("waypoint times must increase strictly")


@dataclass(frozen=True)
class Reference:
    """A flyable reference trajectory sampled at times ``t`` (n,), s.

    ``east``, ``north``, ``up`` (n,) m; ``heading`` (n,) rad clockwise from north, through
    the air; ``bank`` (n,) rad; ``airspeed`` (n,) m/s true. ``course`` (n,) rad: direction of
    the ground velocity, when it differs from the heading (a reference planned in wind); None
    means still air (course = heading). ``fallback`` is True when this reference is the safe
    fallback rather than an optimizer solution.
    """

    t: NDArray[np.float64]
    east: NDArray[np.float64]
    north: NDArray[np.float64]
    up: NDArray[np.float64]
    heading: NDArray[np.float64]
    bank: NDArray[np.float64]
    airspeed: NDArray[np.float64]
    fallback: bool = False
    course: NDArray[np.float64] | None = None

    @property
    def track(self) -> NDArray[np.float64]:
        """Direction of the ground path (n,), rad clockwise from north: the course, or heading."""
        return self.heading if self.course is None else self.course

    def sample(self, time: float) -> dict[str, float]:
        """Return the reference at ``time`` (s), linearly interpolated, heading unwrapped."""
        psi = np.unwrap(self.heading)
        return {
            "east": float(np.interp(time, self.t, self.east)),
            "north": float(np.interp(time, self.t, self.north)),
            "up": float(np.interp(time, self.t, self.up)),
            "heading": float(np.interp(time, self.t, psi) % (2 * np.pi)),
            "bank": float(np.interp(time, self.t, self.bank)),
            "airspeed": float(np.interp(time, self.t, self.airspeed)),
        }
