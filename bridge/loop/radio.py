"""Limited communication in the flown loop: radio links from flown positions, local decisions.

A flown run honours ``[communication]`` as the grid's local search does
(:class:`planner.simulation.GridWorld` under limited communication): after each step's flown
scans every vehicle records its own scan (the cell under it at the scan instant) and its state,
the messages are sent, lost and delayed by the planner's :class:`planner.exchange.Exchange`, and
the next decision reads each vehicle's own map and aged picture (``planner.knowledge``). Only
*who is in range* is decided here, in metres from where the aircraft really are:

- between aircraft, the 3D (slant) distance between their flown positions at the scan instant.
  A radio's reach is line of sight between antennas, so slant range is what it is limited by;
  the layers differ by tens of metres, so on the level it is almost the horizontal distance;
- the ground station sits on the ground (``up = 0``) at its cell's centre, and its range is the
  slant range to each aircraft, so a station range below the flying altitude links nobody.

Perfect communication is not handled here: the flown loop then takes its shared-map path
unchanged and these measures are :func:`planner.communication.perfect_stats`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from bridge.build import SearchParts
from bridge.frames import GridFrame
from bridge.loop.sensing import SensedStep
from flight.vehicle import StepResult
from planner.communication import CommStats, CommunicationSettings, Reach, perfect_stats
from planner.decision import DecisionContext, build_context
from planner.exchange import Exchange
from planner.team import TeamState
from planner.team_step import choose


def radio_reach(
    settings: CommunicationSettings, frame: GridFrame, positions: NDArray[np.float64]
) -> Reach:
    """Who is in range of whom and of the station: ``positions`` (n, 3) ENU m (NaN: not flying).

    Slant distances against ``settings.range_m`` and the station's ``range_m``; unlimited
    ranges (None in cells and metres) link every pair, and the station through
    :func:`planner.communication.station_links`. A range in cells only is refused: a flown
    run measures its ranges in metres.
    """
    st = settings.station
    for cells, metres in ((settings.range_cells, settings.range_m),
                          (None, None) if st is None else (st.range_cells, st.range_m)):
        if cells is not None and metres is None:
            raise ValueError(f"a flown run needs its ranges in metres, got {cells} cells")
    gap = np.linalg.norm(positions[:, None, :] - positions[None, :, :], axis=2)
    radio = settings.range_m
    peers = np.isfinite(gap) if radio is None else gap <= radio
    if st is None or st.range_m is None:
        return Reach(peers, None)
    se, sn = frame.cell_centre(st.x, st.y)
    to_station = np.linalg.norm(positions - np.array([float(se), float(sn), 0.0]), axis=1)
    return Reach(peers, to_station <= st.range_m)


class FlownRadio:
    """The flown run's messaging: the planner's exchange fed with flown scans and slant ranges.

    ``net`` is None under perfect communication (the shared-map path, measured by
    :func:`planner.communication.perfect_stats`). ``capacity``: steps the run can reach.
    """

    def __init__(
        self, parts: SearchParts, frame: GridFrame, state: TeamState, capacity: int,
        z0_total: float,
    ) -> None:
        comm = parts.communication
        self.frame = frame
        self.q = state.plan_ahead
        self.net = None if comm is None or comm.settings.perfect else Exchange(
            comm, parts.params.area, parts.z_prior, parts.params.eta, state, capacity, z0_total)

    def start(self, state: TeamState, up: NDArray[np.float64], certainty: float) -> CommStats:
        """Step 0: every aircraft trimmed over its start cell's centre at its layer ``up`` (m)."""
        e0, n0 = self.frame.cell_centre(state.x, state.y)
        return self._step(0, state, (state.x, state.y), np.stack([e0, n0, up], axis=1),
                          certainty)

    def sensed(
        self, step: int, state: TeamState, sensed: SensedStep, results: dict[int, StepResult],
        certainty: float,
    ) -> CommStats:
        """After a flown step: its scans (flown cells) and links from the scan-instant positions."""
        up = np.full(state.n, np.nan)
        for i, vid in enumerate(state.ids):
            if sensed.alive[i] and int(vid) in results:
                up[i] = float(results[int(vid)].flown["up"][-1])
        pos = np.stack([sensed.east, sensed.north, up], axis=1)
        return self._step(step, state, (sensed.x, sensed.y), pos, certainty)

    def decide(
        self, state: TeamState, z: NDArray[np.float64], parts: SearchParts, step: int
    ) -> tuple[NDArray[np.int64], DecisionContext]:
        """Decide at ``step`` from each vehicle's own knowledge, as the grid's local search does."""
        if self.net is None:
            raise ValueError("local decisions need limited communication")
        ctx = self.net.context(build_context(state, z, parts.params.area), step)
        return choose(ctx, state, parts.strategy, parts.rng)

    def _step(
        self, step: int, state: TeamState, cells: tuple[NDArray[np.int64], NDArray[np.int64]],
        positions: NDArray[np.float64], certainty: float,
    ) -> CommStats:
        """Record the scans of ``cells``, exchange by ``positions``; the step's measures."""
        if self.net is None:
            scanned = state.alive & self.frame.area.inside(*cells)
            return perfect_stats(certainty, state.alive, scanned, self.q)
        reach = radio_reach(self.net.comm.settings, self.frame, positions)
        return self.net.step(step, state, cells=cells, reach=reach)
