"""Limited communication (docs/model/communication.md, beyond the paper's Sec. 4.3): who hears whom.

Every step, after the scans, each live vehicle broadcasts one message to every live vehicle
within ``range_cells`` (Chebyshev distance between cells, so ``range_cells = 1`` is the
paper's "neighbouring cells"; None: unlimited). Each message is lost independently with
probability ``loss`` and otherwise arrives ``delay_steps`` steps later. With ``relay`` a message
carries everything its sender knows (store and forward: news travels one hop per step);
without, only the sender's own scans and state. A ground station at cell ``(x, y)`` links the
vehicles within its range (its uplink lost with probability ``loss`` too; with ``relay``, also
through a chain of vehicles whose messages got through this step): centralised learning
(CL) needs that link. Draws come from the generator given, one uniform number per message
sent (row-major, sender then receiver) and then one per station uplink, and only when
``loss > 0``; perfect communication draws nothing.

A caller that knows where the vehicles really are (the flown loop, ranges in metres from the
flown positions) decides who is in range itself and passes it as a :class:`Reach`; the
messages, losses, relaying and station links are then drawn exactly as above.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

HEADER_BYTES = 8
"""Bytes of a message's header (sender id, step)."""
CLOCK_BYTES = 4
"""Bytes per vehicle of the summary vector a message carries (last step known of each)."""
RECORD_BYTES = 10
"""Bytes of a scan record: cell x, y (2 x uint16), step (uint32), scanning vehicle (uint16)."""
PICTURE_BYTES = 11
"""Bytes of a vehicle's state: id (uint16), step (uint32), x, y (2 x int16), heading (uint8)."""
MOVE_BYTES = 1
"""Bytes per decided move carried with a vehicle's state."""


@dataclass(frozen=True)
class GroundStation:
    """Where centralised learning's network lives: cell ``(x, y)`` and range (None: unlimited).

    ``range_m``: the range in metres a caller deciding links from positions uses (flown runs);
    ``range_cells`` is then its stand-in on the grid.
    """

    x: float
    y: float
    range_cells: float | None = None
    range_m: float | None = None

    def __post_init__(self) -> None:
        if self.range_cells is not None and not self.range_cells >= 0:
            raise ValueError(f"station range must be >= 0 cells or None, got {self.range_cells}")
        _check_metres(self.range_m, self.range_cells, "station range_m")


@dataclass(frozen=True)
class CommunicationSettings:
    """Radio range (cells, None unlimited), loss probability, delay, relaying, ground station.

    ``forget_after``: a vehicle drops its picture of another once it is this many steps old.
    ``range_m``: the radio range in metres a caller deciding links from positions uses (flown
    runs, :class:`Reach`); ``range_cells`` is then its stand-in for grid phases. The defaults
    are perfect communication (:attr:`perfect`).
    """

    range_cells: float | None = None
    range_m: float | None = None
    loss: float = 0.0
    delay_steps: int = 0
    relay: bool = True
    station: GroundStation | None = None
    forget_after: int = 5

    def __post_init__(self) -> None:
        if self.range_cells is not None and not self.range_cells >= 0:
            raise ValueError(f"range_cells must be >= 0 or None, got {self.range_cells}")
        _check_metres(self.range_m, self.range_cells, "range_m")
        if not 0.0 <= self.loss <= 1.0:
            raise ValueError(f"loss must be a probability in [0, 1], got {self.loss}")
        if self.delay_steps < 0:
            raise ValueError(f"delay_steps must be >= 0, got {self.delay_steps}")
        if self.forget_after < 0:
            raise ValueError(f"forget_after must be >= 0 steps, got {self.forget_after}")

    @property
    def perfect(self) -> bool:
        """Whether every vehicle knows everything at once: the paper's assumption (Sec. 4.3)."""
        station_ok = self.station is None or self.station.range_cells is None
        unlimited = self.range_cells is None and station_ok
        return unlimited and self.loss == 0.0 and self.delay_steps == 0

    @property
    def silence_means_lost(self) -> bool:
        """Whether a vehicle not heard from for longer than the delay must be lost.

        True when every message gets through (unlimited range, no loss): then a picture older
        than ``delay_steps`` is dropped at once, as the shared map drops a lost vehicle.
        """
        return self.range_cells is None and self.loss == 0.0


def _check_metres(range_m: float | None, range_cells: float | None, name: str) -> None:
    """Refuse a range in metres that is not finite and >= 0, or has no grid stand-in."""
    if range_m is None:
        return
    if not (np.isfinite(range_m) and range_m >= 0):
        raise ValueError(f"{name} must be a finite range >= 0 m or None, got {range_m}")
    if range_cells is None:
        raise ValueError(f"{name} needs its grid stand-in range_cells, got None")


@dataclass(frozen=True)
class Reach:
    """Who is within radio range this step, decided by the caller from real positions.

    ``peers`` (n, n) ``[sender, receiver]``; ``station`` (n,) within the station's range
    (None: no station). Liveness and the diagonal are applied by :meth:`Exchange.step`.
    """

    peers: NDArray[np.bool_]
    station: NDArray[np.bool_] | None


def in_range(
    x: NDArray[np.int64], y: NDArray[np.int64], alive: NDArray[np.bool_], range_cells: float | None
) -> NDArray[np.bool_]:
    """Return (n, n) ``[sender, receiver]``: both live, distinct, within range (Chebyshev)."""
    both = alive[:, None] & alive[None, :]
    np.fill_diagonal(both, False)
    if range_cells is None:
        return both
    dist = np.maximum(np.abs(x[:, None] - x[None, :]), np.abs(y[:, None] - y[None, :]))
    return both & (dist <= range_cells)


def survive(sent: NDArray[np.bool_], loss: float, rng: np.random.Generator) -> NDArray[np.bool_]:
    """Return which ``sent`` messages (any shape) get through; one draw each if ``loss > 0``."""
    if loss <= 0.0:
        return sent.copy()
    out = np.zeros_like(sent)
    idx = np.flatnonzero(sent)
    out.reshape(-1)[idx] = rng.random(idx.size) >= loss
    return out


def station_links(
    x: NDArray[np.int64],
    y: NDArray[np.int64],
    alive: NDArray[np.bool_],
    settings: CommunicationSettings,
    delivered: NDArray[np.bool_],
    rng: np.random.Generator,
    near: NDArray[np.bool_] | None = None,
) -> NDArray[np.bool_]:
    """(n,) bool: live vehicles linked to the ground station this step (all, without a station).

    Direct: within the station's range (Chebyshev from its cell, or ``near`` (n,) when the
    caller decided it) and the uplink not lost. With ``relay``, also every vehicle with a
    chain of this step's ``delivered`` messages (``[sender, receiver]``) to a directly linked one.
    """
    st = settings.station
    if st is None or st.range_cells is None:
        return alive.copy()
    if near is None:
        near = np.maximum(np.abs(x - st.x), np.abs(y - st.y)) <= st.range_cells
    linked = survive(alive & near, settings.loss, rng)
    if settings.relay:
        while True:  # a vehicle reaches the station if it delivered to one that does
            grown = linked | (delivered & linked[None, :]).any(axis=1)
            if np.array_equal(grown, linked):
                break
            linked = grown
    return linked


@dataclass
class Communication:
    """Communication settings with the generator that draws the messages (a stream of its own)."""

    settings: CommunicationSettings
    rng: np.random.Generator


@dataclass(frozen=True)
class CommStats:
    """One step's communication measures.

    ``believed`` (n,) each vehicle's certainty by its own map (nan for lost ones);
    ``disagreement`` mean ``|z^i - z^j|`` over live pairs and cells; messages ``sent``,
    ``delivered`` (arrived this step), ``lost``; ``bytes`` of the delivered messages;
    ``records`` scan records new to their receivers; ``linked`` vehicles linked to the station.
    """

    believed: NDArray[np.float64]
    disagreement: float
    sent: int
    delivered: int
    lost: int
    bytes: int
    records: int
    linked: int


def perfect_stats(
    certainty: float, alive: NDArray[np.bool_], scanned: NDArray[np.bool_], q: int
) -> CommStats:
    """Measures of a step under perfect communication: every live vehicle tells every other.

    ``scanned`` (n,): live vehicles that scanned a searched cell this step; each message
    carries its sender's one new record (if any) and its own state.
    """
    n = int(alive.shape[0])
    live = int(np.count_nonzero(alive))
    per = live - 1 if live > 1 else 0
    sent = live * per
    records = int(np.count_nonzero(scanned & alive)) * per
    size = HEADER_BYTES + CLOCK_BYTES * n + PICTURE_BYTES + MOVE_BYTES * q
    return CommStats(
        believed=np.where(alive, certainty, np.nan),
        disagreement=0.0,
        sent=sent,
        delivered=sent,
        lost=0,
        bytes=sent * size + RECORD_BYTES * records,
        records=records,
        linked=live,
    )
