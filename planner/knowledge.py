"""Each vehicle's own knowledge (the paper's ``z^i``, ``v^i``, Sec. 4.3): scan records and picture.

*Scan records* ``(cell, step, vehicle)`` are facts, so merging is a set union: exact,
idempotent and order-free. Every message carries its sender's whole knowledge of the vehicles
it passes on, so what vehicle ``i`` knows of vehicle ``j``'s scans is always all of them up to
some step (a union of such prefixes is one): the set is held exactly as ``clock[i, j]``, the
last step of ``j``'s scans ``i`` knows (-1: none), and merging is an elementwise maximum.
``counts[i, c]`` is the number of distinct scans of cell ``c`` known to ``i`` since the cell's
last reset, kept incrementally from the scan log, and ``z^i = eta**counts[i] * z_prior``
(docs/model/communication.md, "Knowledge"; a training-phase reset makes ``z_prior`` 1 there and
ignores older scans).

*Picture* ``v^i``: for each other vehicle its cell, heading and decided moves as of some step
``pic_step[i, j]`` (-1: never heard of). Deciding at step ``t``, a picture of step ``s``
gives ``j``'s state at ``s + q`` exactly; the ``t - s`` moves since are *aged*: ``j`` is spread
over the states it can reach, taking each allowed move with equal chance, so it counts in
``nu1`` and ``c_k`` (Sec. 5.2) by its probability of being there. Pictures older than
``forget_after`` steps are dropped (and, when every message gets through, any older than the
delay: that vehicle is lost). With every picture fresh this is exactly the shared context.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from planner.communication import (
    CLOCK_BYTES,
    HEADER_BYTES,
    MOVE_BYTES,
    PICTURE_BYTES,
    RECORD_BYTES,
    CommunicationSettings,
)
from planner.decision import DecisionContext, frame_of
from planner.headings import successors
from planner.team import TeamState, queued_state
from planner.viability import Area


@dataclass(frozen=True)
class Snapshot:
    """What every vehicle knew when it sent its message: clocks and pictures, copied."""

    clock: NDArray[np.int64]
    pic_step: NDArray[np.int64]
    pic_x: NDArray[np.int64]
    pic_y: NDArray[np.int64]
    pic_o: NDArray[np.int64]
    pic_plan: NDArray[np.int64]


@dataclass(frozen=True)
class Delivery:
    """What a batch of delivered messages carried: messages, new scan records, bytes."""

    messages: int
    records: int
    bytes: int


class TeamKnowledge:
    """Every vehicle's scan records, map and picture of the team, as ``(n, ...)`` arrays.

    ``capacity``: the number of steps (0..capacity-1) the scan log can hold.
    """

    def __init__(
        self, area: Area, z_prior: NDArray[np.float64], eta: float, n: int, q: int, capacity: int
    ) -> None:
        self.area = area
        self.eta = eta
        cells = area.n_cells
        self.base = np.asarray(z_prior, dtype=np.float64).reshape(-1).copy()
        self.counts = np.zeros((n, cells), dtype=np.int64)
        self.reset_step = np.full(cells, -1, dtype=np.int64)
        self.log = np.full((n, capacity), -1, dtype=np.int64)
        self.cum = np.zeros((n, capacity + 1), dtype=np.int64)
        self.clock = np.full((n, n), -1, dtype=np.int64)
        self.pic_step = np.full((n, n), -1, dtype=np.int64)
        self.pic_x = np.zeros((n, n), dtype=np.int64)
        self.pic_y = np.zeros((n, n), dtype=np.int64)
        self.pic_o = np.zeros((n, n), dtype=np.int64)
        self.pic_plan = np.ones((n, n, q), dtype=np.int64)

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return int(self.clock.shape[0])

    def scan(
        self, step: int, state: TeamState,
        cells: tuple[NDArray[np.int64], NDArray[np.int64]] | None = None,
    ) -> None:
        """Record the live vehicles' own scans at ``step`` and their own state (known at once).

        ``cells`` (x, y), each (n,): the cells scanned, when they are not the state's (a flown
        scan under an aircraft re-planned from a nearby viable state); one per vehicle.
        """
        area, live = self.area, state.alive
        sx, sy = (state.x, state.y) if cells is None else cells
        inside = area.inside(sx, sy) & live
        flat = np.where(inside, sx * area.ly + sy, -1)
        self.log[:, step] = flat
        self.cum[:, step + 1] = self.cum[:, step] + inside
        rows = np.flatnonzero(live)
        self.clock[rows, rows] = step
        own = np.flatnonzero(inside)
        self.counts[own, flat[own]] += 1
        self.pic_step[rows, rows] = step
        self.pic_x[rows, rows] = state.x[rows]
        self.pic_y[rows, rows] = state.y[rows]
        self.pic_o[rows, rows] = state.o[rows]
        self.pic_plan[rows, rows] = state.planned[rows]

    def snapshot(self) -> Snapshot:
        """Copy of what everyone knows now (a message's content is fixed when it is sent)."""
        return Snapshot(self.clock.copy(), self.pic_step.copy(), self.pic_x.copy(),
                        self.pic_y.copy(), self.pic_o.copy(), self.pic_plan.copy())

    def merge(
        self,
        senders: NDArray[np.int64],
        receivers: NDArray[np.int64],
        snap: Snapshot,
        relay: bool,
    ) -> Delivery:
        """Deliver messages ``senders[k] -> receivers[k]`` sent with ``snap``: union of records.

        With ``relay`` a message carries all its sender knew, otherwise only its own scans
        and state. Bytes count the header, the sender's summary vector, and the records and
        states new to the receiver (an ideal delta; duplicates between messages count).
        """
        p, n = senders.size, self.n
        if p == 0:
            return Delivery(0, 0, 0)
        rows = np.arange(p)
        if relay:
            sent_clock = snap.clock[senders]
            sent_pic = snap.pic_step[senders]
        else:
            sent_clock = np.full((p, n), -1, dtype=np.int64)
            sent_clock[rows, senders] = snap.clock[senders, senders]
            sent_pic = np.full((p, n), -1, dtype=np.int64)
            sent_pic[rows, senders] = snap.pic_step[senders, senders]
        old_clock = self.clock[receivers]
        j = np.broadcast_to(np.arange(n), (p, n))
        fresh = np.maximum(sent_clock, old_clock)
        records = int((self.cum[j, fresh + 1] - self.cum[j, old_clock + 1]).sum())
        old_pic = self.pic_step[receivers]
        states = int(np.count_nonzero(sent_pic > old_pic))
        size = HEADER_BYTES + CLOCK_BYTES * n
        nbytes = p * size + RECORD_BYTES * records + (
            PICTURE_BYTES + MOVE_BYTES * self.pic_plan.shape[2]) * states
        before = self.clock.copy()
        np.maximum.at(self.clock, (receivers,), sent_clock)
        self._count_new(before)
        pic_before = self.pic_step.copy()
        np.maximum.at(self.pic_step, (receivers,), sent_pic)
        upd = (sent_pic == self.pic_step[receivers]) & (sent_pic > pic_before[receivers])
        kk, jj = np.nonzero(upd)
        rr, ss = receivers[kk], senders[kk]
        self.pic_x[rr, jj] = snap.pic_x[ss, jj]
        self.pic_y[rr, jj] = snap.pic_y[ss, jj]
        self.pic_o[rr, jj] = snap.pic_o[ss, jj]
        self.pic_plan[rr, jj] = snap.pic_plan[ss, jj]
        return Delivery(p, records, int(nbytes))

    def _count_new(self, before: NDArray[np.int64]) -> None:
        """Add to ``counts`` the scans each vehicle learnt since ``before`` (vectorized ranges)."""
        ii, jj = np.nonzero(self.clock > before)
        if ii.size == 0:
            return
        first = before[ii, jj] + 1
        lengths = self.clock[ii, jj] - first + 1
        pair = np.repeat(np.arange(ii.size), lengths)
        offset = np.arange(int(lengths.sum())) - np.repeat(np.cumsum(lengths) - lengths, lengths)
        steps = first[pair] + offset
        cells = self.log[jj[pair], steps]
        keep = cells >= 0
        keep[keep] = steps[keep] > self.reset_step[cells[keep]]
        flat = ii[pair][keep] * self.area.n_cells + cells[keep]
        self.counts += np.bincount(flat, minlength=self.counts.size).reshape(self.counts.shape)

    def reset(self, cells: NDArray[np.bool_], step: int) -> None:
        """Training-phase reset (Sec. 8) of the (lx, ly) ``cells`` at ``step``: ``z`` 1 for all."""
        idx = np.flatnonzero(cells)
        self.counts[:, idx] = 0
        self.base[idx] = 1.0
        self.reset_step[idx] = step

    def beliefs(self) -> NDArray[np.float64]:
        """Every vehicle's map ``z^i = eta**counts * z_prior``, (n, lx * ly)."""
        return np.asarray(self.base[None, :] * np.power(self.eta, self.counts))

    def local_context(
        self,
        ctx: DecisionContext,
        step: int,
        settings: CommunicationSettings,
        linked: NDArray[np.bool_] | None,
    ) -> DecisionContext:
        """Re-read the team context ``ctx`` (own states) from each vehicle's knowledge at ``step``.

        ``z_k`` from the vehicle's own map; ``nu1``, ``competitors`` and ``others_share`` from
        its aged picture of the others (module docstring); ``linked`` the ground-station links.
        """
        area = self.area
        cx, cy = ctx.cand_x, ctx.cand_y
        inside = area.inside(cx, cy)
        cell = np.clip(cx, 0, area.lx - 1) * area.ly + np.clip(cy, 0, area.ly - 1)
        rows = np.arange(ctx.n)[:, None]
        z_k = np.where(inside, self.base[cell] * np.power(self.eta, self.counts[rows, cell]), 0.0)
        nu1, comp, share = self._picture_counts(ctx, step, settings)
        alive = ctx.alive[:, None]
        return replace(
            ctx,
            z_k=z_k,
            nu1=np.where(alive, nu1, 0.0),
            competitors=np.where(alive, comp, 0.0),
            others_share=np.where(alive, share, 0.0),
            linked=linked,
        )

    def _picture_counts(
        self, ctx: DecisionContext, step: int, settings: CommunicationSettings
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Count expected others in, able to reach, uniformly choosing each candidate, (n, 3)."""
        n, fr = self.n, frame_of(self.area)
        age = step - self.pic_step
        known = (self.pic_step >= 0) & ~np.eye(n, dtype=bool) & ctx.alive[:, None]
        known &= age <= (settings.delay_steps if settings.silence_means_lost
                         else settings.forget_after)
        ii, jj = np.nonzero(known)
        out = [np.zeros((n, 3)) for _ in range(3)]
        if ii.size == 0:
            return out[0], out[1], out[2]
        key = jj * (step + 1) + self.pic_step[ii, jj]
        _, first, inv = np.unique(key, return_index=True, return_inverse=True)
        si, sj = ii[first], jj[first]
        dist = _aged_states(self, si, sj, step)
        u, x, y, o, p = dist
        allowed = fr.allowed(x, y, o)
        n_allowed = np.maximum(allowed.sum(axis=1), 1)
        sx, sy, _ = successors(x, y, o)
        occ_key = u * fr.size + fr.flat(x, y)
        succ_key = u[:, None] * fr.size + fr.flat(sx, sy)
        tables = (
            _table(occ_key, p),
            _table(succ_key[allowed], np.broadcast_to(p[:, None], allowed.shape)[allowed]),
            _table(succ_key[allowed], (p[:, None] / n_allowed[:, None] * allowed)[allowed]),
        )
        query = inv.reshape(-1)[:, None] * fr.size + ctx.cand_flat[ii]
        for k, (keys, values) in enumerate(tables):
            pos = np.clip(np.searchsorted(keys, query), 0, max(keys.size - 1, 0))
            hit = keys[pos] == query if keys.size else np.zeros(query.shape, dtype=bool)
            vals = np.where(hit, values[pos] if keys.size else 0.0, 0.0)
            np.add.at(out[k], ii, vals)
        return out[0], out[1], out[2]


def _aged_states(
    kn: TeamKnowledge, si: NDArray[np.int64], sj: NDArray[np.int64], step: int
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64],
           NDArray[np.float64]]:
    """Distribution of each picture's vehicle at ``step + q``: rows ``(entry, x, y, o, p)``.

    The picture ``kn``'s ``[si, sj]`` gives the state at its step ``s`` and the queue to
    ``s + q``; each of the ``step - s`` moves since is spread over the allowed ones equally.
    """
    fr = frame_of(kn.area)
    m = si.size
    team = TeamState(kn.pic_x[si, sj], kn.pic_y[si, sj], kn.pic_o[si, sj], kn.pic_plan[si, sj],
                     np.ones(m, dtype=bool), np.arange(m, dtype=np.int64))
    x, y, o = queued_state(team, team.plan_ahead)
    u = np.arange(m, dtype=np.int64)
    rem = step - kn.pic_step[si, sj]
    p = np.ones(m)
    top = int(rem.max()) if m else 0
    while np.any(rem > 0):
        go = rem > 0
        allowed = fr.allowed(x[go], y[go], o[go])
        n_allowed = allowed.sum(axis=1)
        allowed[n_allowed == 0, 1] = True  # no allowed move (cannot happen from viable states)
        n_allowed = np.maximum(n_allowed, 1)
        sx, sy, so = successors(x[go], y[go], o[go])
        pick = allowed.reshape(-1)
        rep = np.repeat(np.arange(int(go.sum())), 3)[pick]
        x = np.concatenate([x[~go], sx.reshape(-1)[pick]])
        y = np.concatenate([y[~go], sy.reshape(-1)[pick]])
        o = np.concatenate([o[~go], so.reshape(-1)[pick]])
        p = np.concatenate([p[~go], (p[go] / n_allowed)[rep]])
        u = np.concatenate([u[~go], u[go][rep]])
        rem = np.concatenate([rem[~go], rem[go][rep] - 1])
        flat = fr.flat(x, y)
        keys = ((u * fr.size + flat) * 8 + o) * (top + 1) + rem
        uniq, inv = np.unique(keys, return_inverse=True)
        p = np.asarray(np.bincount(inv.reshape(-1), weights=p, minlength=uniq.size), np.float64)
        rem, rest = uniq % (top + 1), uniq // (top + 1)
        o, rest = rest % 8, rest // 8
        flat, u = rest % fr.size, rest // fr.size
        x, y = flat // fr.height - fr.pad, flat % fr.height - fr.pad
    return u, x, y, o, p


def _table(keys: NDArray[np.int64], values: NDArray[np.float64]) -> tuple[NDArray[np.int64],
                                                                        NDArray[np.float64]]:
    """Sorted distinct ``keys`` with their summed ``values`` (a sparse lookup table)."""
    uniq, inv = np.unique(keys, return_inverse=True)
    return uniq, np.asarray(np.bincount(inv.reshape(-1), weights=values, minlength=uniq.size),
                            dtype=np.float64)


def disagreement(maps: NDArray[np.float64], alive: NDArray[np.bool_]) -> float:
    """Mean ``|z^i - z^j|`` over pairs of live vehicles and cells, O(n log n) per cell."""
    live = np.sort(maps[alive], axis=0)
    m = live.shape[0]
    if m < 2:
        return 0.0
    k = np.arange(1, m, dtype=np.float64)  # a gap between sorted neighbours splits k | m - k
    total = float(((k * (m - k))[:, None] * np.diff(live, axis=0)).sum())
    return total / (m * (m - 1) / 2 * maps.shape[1])
