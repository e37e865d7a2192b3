"""A reference as path segments for the guidance loop, and the projection onto them.

:class:`ReferenceSegments` holds one reference as plain lists (samples plus per-segment
differences); :func:`project` and :func:`lead_segment` move the guidance's cursors along it for
one aircraft. :class:`StackedSegments`, :func:`project_many` and :func:`lead_segments` do the
same for n aircraft in lockstep, on (n, k) arrays, with the same arithmetic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.reference import Reference

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


class ReferenceSegments:
    """A reference as plain lists for the guidance loop: samples plus per-segment differences.

    One extra sample is appended past the end (and past ``until_s``), continuing straight along
    the last course at the last ground speed and altitude, wings level. The path direction
    ``psi`` is the reference's ground course (:attr:`Reference.track`). ``tb`` is tan of the bank
    feed-forward (the reference bank rate-limited by ``centred_rate_limit``).
    """

    def __init__(self, reference: Reference, until_s: float, rate_lim: float) -> None:
        t = np.asarray(reference.t, dtype=np.float64)
        # the path's direction is the ground course (the heading in still air)
        psi = np.unwrap(np.asarray(reference.track, dtype=np.float64))
        v = np.asarray(reference.airspeed, dtype=np.float64)
        phi = centred_rate_limit(t.tolist(), np.asarray(reference.bank, np.float64).tolist(),
                                  rate_lim)  # fmt: skip
        extra = max(until_s - float(t[-1]), 0.0) + 60.0
        go = end_ground_speed(reference) * extra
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
        self.last = k - 1
        """Index of the last segment (the one into the extra sample)."""


def end_ground_speed(reference: Reference) -> float:
    """Ground speed (m/s) at the reference's end: its airspeed in still air, else the last leg's."""
    if reference.course is None or len(reference.t) < 2:
        return float(reference.airspeed[-1])
    dt = float(reference.t[-1] - reference.t[-2])
    if dt <= 0.0:
        return float(reference.airspeed[-1])
    return math.hypot(float(reference.east[-1] - reference.east[-2]),
                      float(reference.north[-1] - reference.north[-2])) / dt  # fmt: skip


def centred_rate_limit(t: list[float], bank: list[float], rate: float) -> list[float]:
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


def project(
    seg: ReferenceSegments, t: float, e: float, n: float, j: int, k: int, window: float
) -> tuple[int, int, float]:
    """Move the schedule cursor ``k`` to time ``t`` and the path cursor ``j`` onto (e, n).

    ``j`` moves to the segment that (e, n) projects onto, within ``window`` s of ``t``; returns
    ``j``, ``k`` and the fraction along segment ``j`` (unclipped).
    """
    t_ref, e_ref, n_ref, d_e, d_n, inv_seg2 = seg.t, seg.e, seg.n, seg.de, seg.dn, seg.inv_seg2
    last = seg.last
    while k < last and t_ref[k + 1] <= t:
        k += 1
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
        return j, k, f


def lead_segment(seg: ReferenceSegments, m: int, j: int, t_lead: float) -> int:
    """Move the feed-forward cursor ``m`` (not behind path segment ``j``) to time ``t_lead``."""
    t_ref, last = seg.t, seg.last
    if m < j or t_ref[m] > t_lead:
        m = j
    while m < last and t_ref[m + 1] < t_lead:
        m += 1
    return m


@dataclass(frozen=True)
class StackedSegments:
    """The segments of n references as (n, k) arrays (short ones padded with their last sample).

    Fields as in :class:`ReferenceSegments`; ``last`` (n,) is each reference's last segment.
    """

    t: FloatArray
    e: FloatArray
    n: FloatArray
    u: FloatArray
    psi: FloatArray
    v: FloatArray
    tb: FloatArray
    dt: FloatArray
    de: FloatArray
    dn: FloatArray
    du: FloatArray
    dpsi: FloatArray
    dv: FloatArray
    dtb: FloatArray
    inv_dt: FloatArray
    inv_seg2: FloatArray
    last: IntArray

    @classmethod
    def of(cls, segments: list[ReferenceSegments]) -> StackedSegments:
        """Stack ``segments`` (one per aircraft) row by row."""
        width = max(len(s.t) for s in segments)

        def rows(name: str) -> FloatArray:
            out = np.empty((len(segments), width))
            for i, s in enumerate(segments):
                vals = getattr(s, name)
                out[i, : len(vals)] = vals
                out[i, len(vals) :] = vals[-1]
            return out

        names = ("t", "e", "n", "u", "psi", "v", "tb", "dt", "de", "dn", "du", "dpsi", "dv",
                 "dtb", "inv_dt", "inv_seg2")  # fmt: skip
        last = np.array([s.last for s in segments], dtype=np.int64)
        return cls(**{name: rows(name) for name in names}, last=last)


def _frac(s: StackedSegments, rows: IntArray, j: IntArray, e: FloatArray, n: FloatArray
          ) -> FloatArray:  # fmt: skip
    """Fraction along segment ``j`` of each row that (e, n) projects to."""
    return ((e - s.e[rows, j]) * s.de[rows, j] + (n - s.n[rows, j]) * s.dn[rows, j]) * (
        s.inv_seg2[rows, j]
    )


def project_many(
    s: StackedSegments, t: FloatArray, e: FloatArray, n: FloatArray, j: IntArray, k: IntArray,
    window: float,
) -> tuple[IntArray, IntArray, FloatArray]:
    """:func:`project` for n aircraft at once: every argument and result has shape (n,)."""
    rows = np.arange(t.size)
    last = s.last
    while (adv := (k < last) & (s.t[rows, k + 1] <= t)).any():
        k = k + adv
    while (adv := (j < last) & (s.t[rows, j + 1] < t - window)).any():
        j = j + adv
    j = np.where((j > 0) & (s.t[rows, j] > t + window), k, j)
    while True:
        f = _frac(s, rows, j, e, n)
        fwd = (f > 1.0) & (j < last) & (s.t[rows, j + 1] < t + window)
        back = ~fwd & (f < 0.0) & (j > 0) & (s.t[rows, j] > t - window)
        back &= _frac(s, rows, np.maximum(j - 1, 0), e, n) <= 1.0
        if not (fwd | back).any():
            return j, k, f
        j = j + fwd - back


def lead_segments(s: StackedSegments, m: IntArray, j: IntArray, t_lead: FloatArray) -> IntArray:
    """:func:`lead_segment` for n aircraft at once (shape (n,))."""
    rows = np.arange(m.size)
    m = np.where((m < j) | (s.t[rows, m] > t_lead), j, m)
    while (adv := (m < s.last) & (s.t[rows, m + 1] < t_lead)).any():
        m = m + adv
    return m
