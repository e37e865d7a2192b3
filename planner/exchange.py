"""The messages of one search under limited communication: send, lose, delay, deliver, measure.

:class:`Exchange` holds the team's knowledge (``planner.knowledge``) and the messages in
flight. After each step's scans, :meth:`Exchange.step` records them, sends every vehicle's
message to those in range (``planner.communication``), delivers what is due and returns the
step's measures; :meth:`Exchange.context` gives the next decision's context from each
vehicle's own knowledge.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import NDArray

from planner.communication import (
    CommStats,
    Communication,
    Reach,
    in_range,
    station_links,
    survive,
)
from planner.decision import DecisionContext
from planner.knowledge import Snapshot, TeamKnowledge, disagreement
from planner.team import TeamState
from planner.viability import Area


class Exchange:
    """Per-run messaging state: knowledge, messages in flight, the last links.

    ``capacity``: steps the run can reach (0..capacity-1); ``z0_total`` the a priori map's
    total, for the vehicles' believed certainty.
    """

    def __init__(
        self,
        comm: Communication,
        area: Area,
        z_prior: NDArray[np.float64],
        eta: float,
        team: TeamState,
        capacity: int,
        z0_total: float,
    ) -> None:
        self.comm = comm
        self.knowledge = TeamKnowledge(area, z_prior, eta, team.n, team.plan_ahead, capacity)
        self.z0_total = z0_total
        self._flight: deque[tuple[int, NDArray[np.bool_], Snapshot]] = deque()
        self.linked = team.alive.copy()
        self.links = np.zeros((team.n, team.n), dtype=bool)

    def step(
        self, step: int, state: TeamState, *,
        cells: tuple[NDArray[np.int64], NDArray[np.int64]] | None = None,
        reach: Reach | None = None,
    ) -> CommStats:
        """Record ``step``'s scans, send, deliver what is due; the step's measures.

        ``cells``: the scanned cells when they are not the state's (see
        :meth:`TeamKnowledge.scan`); ``reach``: who is in range, when the caller decides it
        from real positions (else Chebyshev ``range_cells`` between the state's cells).
        """
        s = self.comm.settings
        kn = self.knowledge
        kn.scan(step, state, cells)
        if reach is None:
            sent = in_range(state.x, state.y, state.alive, s.range_cells)
            near = None
        else:
            sent = in_range(state.x, state.y, state.alive, None) & reach.peers
            near = reach.station
        self.links = survive(sent, s.loss, self.comm.rng)
        self.linked = station_links(state.x, state.y, state.alive, s, self.links, self.comm.rng,
                                    near)
        self._flight.append((step + s.delay_steps, self.links, kn.snapshot()))
        delivered = records = nbytes = 0
        while self._flight and self._flight[0][0] <= step:
            _, links, snap = self._flight.popleft()
            links = links & state.alive[None, :]  # a receiver lost meanwhile hears nothing
            senders, receivers = np.nonzero(links)
            got = kn.merge(senders, receivers, snap, s.relay)
            delivered += got.messages
            records += got.records
            nbytes += got.bytes
        maps = kn.beliefs()
        believed = np.where(state.alive, 1.0 - maps.sum(axis=1) / self.z0_total, np.nan)
        n_sent = int(np.count_nonzero(sent))
        return CommStats(
            believed=believed,
            disagreement=disagreement(maps, state.alive),
            sent=n_sent,
            delivered=delivered,
            lost=n_sent - int(np.count_nonzero(self.links)),
            bytes=nbytes,
            records=records,
            linked=int(np.count_nonzero(self.linked & state.alive)),
        )

    def context(self, ctx: DecisionContext, step: int) -> DecisionContext:
        """Re-read the decision context of ``step`` from every vehicle's own knowledge."""
        return self.knowledge.local_context(ctx, step, self.comm.settings, self.linked)

    def reset(self, cells: NDArray[np.bool_], step: int) -> None:
        """Training-phase reset of ``cells`` (lx, ly) at ``step`` in every vehicle's map."""
        self.knowledge.reset(cells, step)
