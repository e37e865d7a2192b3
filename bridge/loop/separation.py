"""Airspace separation of a flown run: distances between every pair of aircraft over time.

Computed from the flown track table only (``time``, ``vehicle_id``, ``east``/``north``/``up``
m, see :data:`bridge.loop.flight_record.TRACK_COLUMNS`), on the samples the aircraft share
(the guidance ticks, common to the team), vectorised over all pairs in blocks of time so that
100 aircraft stay in bounded memory. Each aircraft flies its own altitude layer, so the
horizontal separation can be nearly zero while the 3D one stays near the layer spacing: both
are reported.

* a **closest approach** (an *event*) is one contiguous time interval in which a pair is within
  the encounter radius (:data:`ENCOUNTER_FACTOR` x the minimum separation) in 3D, reported at
  its closest sample;
* a **breach** is one contiguous interval in which a pair is closer than the minimum
  separation in 3D.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

ENCOUNTER_FACTOR = 3.0
"""Closest approaches are reported within this many minimum separations (3D)."""

EVENTS_LISTED = 20
"""Closest-approach events listed in the summary (the closest first); all are counted."""

BLOCK_ELEMENTS = 2_000_000
"""Pair-samples computed at once (pairs x time samples), bounding the memory used."""


def _positions(flown: dict[str, NDArray[Any]]) -> tuple[NDArray[np.int64], NDArray[np.float64],
                                                         NDArray[np.float64]]:
    """Vehicle ids (n,), common sample times (T,) s and positions (n, T, 3) m (NaN: no sample)."""
    ids = np.unique(flown["vehicle_id"]).astype(np.int64)
    times, where = np.unique(np.round(flown["time"], 6), return_inverse=True)
    pos = np.full((ids.size, times.size, 3), np.nan)
    row = np.searchsorted(ids, flown["vehicle_id"])
    pos[row, where] = np.stack([flown["east"], flown["north"], flown["up"]], axis=1)
    return ids, times, pos


def _intervals(pair: NDArray[np.int64], tick: NDArray[np.int64], d3: NDArray[np.float64]
               ) -> NDArray[np.int64]:
    """Index of the closest sample of each contiguous (pair, tick) run; input sorted by both."""
    if pair.size == 0:
        return np.zeros(0, np.int64)
    new = np.ones(pair.size, bool)
    new[1:] = (pair[1:] != pair[:-1]) | (tick[1:] != tick[:-1] + 1)
    group = np.cumsum(new) - 1
    order = np.lexsort((d3, group))
    first = np.ones(order.size, bool)
    first[1:] = group[order[1:]] != group[order[:-1]]
    return np.asarray(order[first], np.int64)


def _pair_scan(
    pos: NDArray[np.float64], ia: NDArray[np.int64], ib: NDArray[np.int64], radius: float
) -> tuple[NDArray[Any], ...]:
    """Scan every pair ``(ia, ib)`` over time in blocks: closest 3D and horizontal approach.

    Returns each pair's smallest 3D distance and its sample, the same horizontally, and every
    sample closer than ``radius`` in 3D (pair, sample, distance).
    """
    p = ia.size
    times_n = pos.shape[1]
    best3 = np.full(p, np.inf)
    best3_t = np.zeros(p, np.int64)
    besth = np.full(p, np.inf)
    besth_t = np.zeros(p, np.int64)
    near_p: list[NDArray[np.int64]] = []
    near_t: list[NDArray[np.int64]] = []
    near_d: list[NDArray[np.float64]] = []
    block = max(1, BLOCK_ELEMENTS // max(p, 1))
    for t0 in range(0, times_n if p else 0, block):
        d = pos[ia, t0:t0 + block] - pos[ib, t0:t0 + block]  # (p, B, 3)
        dh = np.hypot(d[..., 0], d[..., 1])
        d3 = np.hypot(dh, d[..., 2])
        for dist, best, when in ((d3, best3, best3_t), (dh, besth, besth_t)):
            filled = np.where(np.isnan(dist), np.inf, dist)
            k = np.argmin(filled, axis=1)
            low = filled[np.arange(p), k]
            better = low < best
            best[better], when[better] = low[better], k[better] + t0
        pi, ti = np.nonzero(np.nan_to_num(d3, nan=np.inf) < radius)
        near_p.append(pi)
        near_t.append(ti + t0)
        near_d.append(d3[pi, ti])
    pair = np.concatenate([np.zeros(0, np.int64), *near_p]).astype(np.int64)
    tick = np.concatenate([np.zeros(0, np.int64), *near_t]).astype(np.int64)
    d3n = np.concatenate([np.zeros(0), *near_d]).astype(np.float64)
    return best3, best3_t, besth, besth_t, pair, tick, d3n


def separation_summary(flown: dict[str, NDArray[Any]], min_separation_m: float
                       ) -> dict[str, Any]:
    """Build the ``flight.separation`` section of ``summary.json`` (JSON-ready; m, s).

    Minimum 3D and horizontal separation over all pairs (where and when) and per pair
    (``"a-b"``), breaches of ``min_separation_m`` and the closest-approach events.
    """
    radius = ENCOUNTER_FACTOR * min_separation_m
    ids, times, pos = _positions(flown)
    ia, ib = np.triu_indices(ids.size, 1)
    p = ia.size
    best3, best3_t, besth, besth_t, pair, tick, d3n = _pair_scan(pos, ia, ib, radius)
    order = np.lexsort((tick, pair))
    pair, tick, d3n = pair[order], tick[order], d3n[order]
    events = _intervals(pair, tick, d3n)
    inside = d3n < min_separation_m
    breach_at = np.flatnonzero(inside)[_intervals(pair[inside], tick[inside], d3n[inside])]
    breaches = np.bincount(pair[breach_at], minlength=p)

    def name(k: int) -> str:
        return f"{int(ids[ia[k]])}-{int(ids[ib[k]])}"

    def at(k: int, t: int) -> dict[str, Any]:
        dd = pos[ia[k], t] - pos[ib[k], t]
        return {"time_s": round(float(times[t]), 3), "pair": [int(ids[ia[k]]), int(ids[ib[k]])],
                "distance_3d_m": round(float(np.linalg.norm(dd)), 3),
                "horizontal_m": round(float(np.hypot(dd[0], dd[1])), 3),
                "vertical_m": round(float(abs(dd[2])), 3)}

    seen = np.isfinite(best3)
    closest = events[np.argsort(d3n[events], kind="stable")][:EVENTS_LISTED]
    k3 = int(np.argmin(best3)) if seen.any() else None
    kh = int(np.argmin(besth)) if seen.any() else None
    return {
        "min_separation_m": float(min_separation_m),
        "encounter_radius_m": float(radius),
        "min_3d_m": None if k3 is None else round(float(best3[k3]), 3),
        "min_horizontal_m": None if kh is None else round(float(besth[kh]), 3),
        "min_3d_at": None if k3 is None else at(k3, int(best3_t[k3])),
        "min_horizontal_at": None if kh is None else at(kh, int(besth_t[kh])),
        "breaches": int(breaches.sum()),
        "pairs_breaching": int(np.count_nonzero(breaches)),
        "events": int(events.size),
        "closest_events": [at(int(pair[e]), int(tick[e])) for e in closest],
        "pairs": {
            name(k): {"min_3d_m": round(float(best3[k]), 3),
                      "min_3d_time_s": round(float(times[best3_t[k]]), 3),
                      "min_horizontal_m": round(float(besth[k]), 3),
                      "min_horizontal_time_s": round(float(times[besth_t[k]]), 3),
                      "breaches": int(breaches[k])}
            for k in range(p) if seen[k]
        },
    }
