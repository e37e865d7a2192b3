"""After-flight checks: what an aircraft really flew against its envelope and its reference.

Used by the bridge's ``validate`` command and by the tracking tests and benchmarks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.envelope import Envelope
from flight.guidance import FlownTrack
from flight.reference import Reference


@dataclass(frozen=True)
class TrackReport:
    """Realised flight figures (rad, g, rad/s, m/s, m, s); NaN where there was no reference.

    Cross-track error is the distance from each flown point to the reference path (nearest
    point among the reference samples within ``window_s`` of its time); timing error is the
    reference time of that nearest point minus the flown time (positive: ahead of schedule).
    """

    max_bank_rad: float
    bank_limit_rad: float
    max_load_factor: float
    load_factor_limit: float
    max_turn_rate_rad_s: float
    min_airspeed_margin_mps: float
    cross_track_p50_m: float
    cross_track_p95_m: float
    cross_track_max_m: float
    timing_p95_s: float
    timing_max_s: float
    samples: int

    @property
    def within_envelope(self) -> bool:
        """True when bank, load factor and the stall margin all stayed within limits."""
        return (
            self.max_bank_rad <= self.bank_limit_rad
            and self.max_load_factor <= self.load_factor_limit
            and self.min_airspeed_margin_mps > 0.0
        )


def cross_track(
    flown: FlownTrack, reference: Reference, window_s: float = 20.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Cross-track distance (m) and timing error (s) of each flown sample inside the reference.

    Flown samples outside the reference's time span are dropped. Distances are to the nearest
    point on the reference polyline among segments within ``window_s`` of the sample's time.
    """
    inside = (flown.t >= reference.t[0]) & (flown.t <= reference.t[-1])
    t = flown.t[inside]
    qe, qn = flown.east[inside], flown.north[inside]
    p0e, p0n = reference.east[:-1], reference.north[:-1]
    se, sn = np.diff(reference.east), np.diff(reference.north)
    inv2 = 1.0 / np.maximum(se * se + sn * sn, 1e-12)
    t0, dt = reference.t[:-1], np.diff(reference.t)
    dist = np.empty(len(t))
    timing = np.empty(len(t))
    for lo in range(0, len(t), 256):  # (samples, segments) blocks
        de = qe[lo : lo + 256, None] - p0e
        dn = qn[lo : lo + 256, None] - p0n
        f = np.clip((de * se + dn * sn) * inv2, 0.0, 1.0)
        ex = de - f * se
        nx = dn - f * sn
        d = np.sqrt(ex * ex + nx * nx)
        tt = t[lo : lo + 256, None]
        seg_t = t0 + f * dt
        d[np.abs(seg_t - tt) > window_s] = np.inf
        best = np.argmin(d, axis=1)
        rows = np.arange(len(best))
        dist[lo : lo + 256] = d[rows, best]
        timing[lo : lo + 256] = seg_t[rows, best] - tt[:, 0]
    return dist, timing


def track_report(flown: FlownTrack, reference: Reference | None, envelope: Envelope) -> TrackReport:
    """Summarise a flown track against the envelope and, if given, the reference it tracked."""
    if len(flown.t) < 2:
        raise ValueError(f"a flown track needs at least 2 samples, got {len(flown.t)}")
    psi = np.unwrap(flown.heading)
    turn_rate = np.abs(np.gradient(psi, flown.t))
    nan = math.nan
    p50 = p95 = dmax = tp95 = tmax = nan
    if reference is not None:
        dist, timing = cross_track(flown, reference)
        if dist.size:
            # both rows in one call: each row's percentiles are those of a call of its own
            err = np.stack([dist, np.abs(timing)])
            (p50, _), (p95, tp95) = np.percentile(err, [50, 95], axis=1).tolist()
            dmax, tmax = err.max(axis=1).tolist()
    return TrackReport(
        max_bank_rad=float(np.abs(flown.bank).max()),
        bank_limit_rad=envelope.usable_bank_rad,
        max_load_factor=float(flown.load_factor.max()),
        load_factor_limit=envelope.load_factor_max,
        max_turn_rate_rad_s=float(turn_rate.max()),
        min_airspeed_margin_mps=float(flown.airspeed.min() - envelope.v_min_mps),
        cross_track_p50_m=p50,
        cross_track_p95_m=p95,
        cross_track_max_m=dmax,
        timing_p95_s=tp95,
        timing_max_s=tmax,
        samples=len(flown.t),
    )
