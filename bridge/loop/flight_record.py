"""What a flown run records while it flies: the flight record, its losses and track buffers.

The closed loop fills one :class:`FlightRecord`; everything shown afterwards (Parquet tracks,
the ``flight`` section of ``summary.json``, the rerun recording, the 3D PNG;
:mod:`bridge.outputs.flight_files`) is computed from it, never from live simulator state.

Track tables have one row per sample and vehicle, columns :data:`TRACK_COLUMNS`: ``time`` s
from the start of the mission, ``vehicle_id``, ``lat``/``lon`` deg, ``alt`` m, ``east``/
``north``/``up`` m (local ENU, origin the area's south-west corner, see :mod:`bridge.frames`),
``heading`` rad clockwise from north, ``bank`` rad (right wing down positive), ``airspeed``
m/s, ``cell_x``/``cell_y`` the cell under the sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bridge.frames import GridFrame
from bridge.loop.separation import separation_summary

TRACK_COLUMNS = (
    "time", "vehicle_id", "lat", "lon", "alt", "east", "north", "up",
    "heading", "bank", "airspeed", "cell_x", "cell_y",
)
"""Columns of ``planned_tracks.parquet`` and ``flown_tracks.parquet``."""


@dataclass(frozen=True)
class LossRecord:
    """An aircraft that left the team: id, the step it was lost in, time (s), reason, place (m).

    ``detail``: the loss check's figures (the angle of attack against the stall limit, say);
    empty when it has none.
    """

    vehicle_id: int
    step: int
    time_s: float
    reason: str
    east: float
    north: float
    up: float
    detail: str = ""


RAW_COLUMNS = ("time", "vehicle_id", "east", "north", "up", "heading", "bank", "airspeed")
"""The columns a :class:`TrackBuffer` keeps per step; geodetic and cell are derived at the end."""


@dataclass
class TrackBuffer:
    """Columns of a track table being filled step by step (lists of arrays, joined at the end).

    Geodetic position and cell are computed once for the whole table in :meth:`table` (one
    vectorised frame conversion instead of one per vehicle and step).
    """

    parts: dict[str, list[NDArray[Any]]] = field(
        default_factory=lambda: {c: [] for c in RAW_COLUMNS}
    )
    frame: GridFrame | None = None

    def add(
        self,
        frame: GridFrame,
        vehicle_id: int,
        t: NDArray[np.float64],
        east: NDArray[np.float64],
        north: NDArray[np.float64],
        up: NDArray[np.float64],
        heading: NDArray[np.float64],
        bank: NDArray[np.float64],
        airspeed: NDArray[np.float64],
    ) -> None:
        """Append samples (all ``(k,)``, SI units) of one vehicle (one ``frame`` per buffer)."""
        self.frame = frame
        cols: dict[str, NDArray[Any]] = {
            "time": t, "vehicle_id": np.full(t.shape, vehicle_id, dtype=np.int64),
            "east": east, "north": north, "up": up,
            "heading": heading, "bank": bank, "airspeed": airspeed,
        }
        for name, values in cols.items():
            self.parts[name].append(np.asarray(values))

    def extend(self, other: TrackBuffer) -> None:
        """Append everything ``other`` holds (same frame)."""
        if other.frame is not None:
            self.frame = other.frame
        for name, chunks in other.parts.items():
            self.parts[name].extend(chunks)

    def table(self) -> dict[str, NDArray[Any]]:
        """Join the columns (:data:`TRACK_COLUMNS`), rows ordered by vehicle then time."""
        raw: dict[str, NDArray[Any]] = {}
        for name, chunks in self.parts.items():
            dtype = np.int64 if name == "vehicle_id" else np.float64
            raw[name] = np.concatenate(chunks).astype(dtype) if chunks else np.zeros(0, dtype)
        if self.frame is not None and raw["time"].size:
            lat, lon, alt = (np.asarray(a, dtype=np.float64) for a in
                             self.frame.to_geodetic(raw["east"], raw["north"], raw["up"]))
            cx, cy = (np.asarray(a, dtype=np.int64) for a in
                      self.frame.cell_of(raw["east"], raw["north"]))
        else:
            lat = lon = alt = np.zeros(0, np.float64)
            cx = cy = np.zeros(0, np.int64)
        out = {**raw, "lat": lat, "lon": lon, "alt": alt, "cell_x": cx, "cell_y": cy}
        order = np.lexsort((out["time"], out["vehicle_id"]))
        return {name: out[name][order] for name in TRACK_COLUMNS}


@dataclass
class FlightRecord:
    """Everything a flown run produced, step by step (``T`` steps, ``n`` vehicles).

    ``z``: (T+1, lx, ly) map after each step's scan (row 0: after the start scan).
    ``certainty``: (T+1,) ``1 - Z(t)/Z(0)``. ``scheduled_x/y/o``: (T+1, n) the planned cells
    and headings each step was meant to end in (row 0: start states). ``flown_x/y/o``:
    (T+1, n) the cells and snapped headings really reached at each step end (scan instant).
    ``alive``: (T+1, n) bool at each step end. ``visit_flown``: (T, n) bool, the scheduled
    cell was the cell flown at the scan instant (only meaningful where ``alive[t]``).
    ``in_box``: (T, n) bool, also inside the waypoint tolerance box. ``planned``/``flown``:
    track tables (see :data:`TRACK_COLUMNS`). ``replans``: (T, n) bool, the next decision
    started from a flown state different from the plan. ``fallback_steps``: (T, n) bool, the
    step was flown on the generator's safe fallback reference. ``ordered``: (T, n) bool, the
    vehicle was ordered to fly the step (alive at its start): the scheduled visits, including
    those of aircraft lost during the step. ``fallbacks``: solves, fallback steps and their
    share, reasons by kind, solve times (s). ``min_separation_m``: the 3D distance (m) whose
    breaches :attr:`separation` counts. ``timing``: how the run was flown, not a function of
    the scenario: wall, solve and fly times (s), ``aircraft_seconds``, and the fleet's ``workers``
    and ``executor`` (``"local"`` processes or ``"ray"`` actors).
    """

    frame: GridFrame
    ids: NDArray[np.int64]
    models: tuple[str, ...]
    dt_step_s: float
    eta: float
    C: float
    z: NDArray[np.float64]
    certainty: NDArray[np.float64]
    scheduled_x: NDArray[np.int64]
    scheduled_y: NDArray[np.int64]
    scheduled_o: NDArray[np.int64]
    flown_x: NDArray[np.int64]
    flown_y: NDArray[np.int64]
    flown_o: NDArray[np.int64]
    alive: NDArray[np.bool_]
    visit_flown: NDArray[np.bool_]
    in_box: NDArray[np.bool_]
    replans: NDArray[np.bool_]
    planned: dict[str, NDArray[Any]]
    flown: dict[str, NDArray[Any]]
    losses: list[LossRecord]
    fallbacks: dict[str, Any]
    envelope: dict[str, dict[str, float]]
    cross_track_m: dict[str, float]
    timing: dict[str, float | str]
    fallback_steps: NDArray[np.bool_] | None = None
    ordered: NDArray[np.bool_] | None = None
    min_separation_m: float = 30.0

    @cached_property
    def separation(self) -> dict[str, Any]:
        """Pairwise separation of the flown tracks against ``min_separation_m`` (computed once)."""
        return separation_summary(self.flown, self.min_separation_m)

    @property
    def steps(self) -> int:
        """Number of steps flown ``T``."""
        return int(self.z.shape[0] - 1)

    @property
    def scheduled(self) -> NDArray[np.bool_]:
        """(T, n) the scheduled visits: the vehicles ordered to fly each step.

        A vehicle lost during a step missed its visit. Without ``ordered``: those alive at the
        step end.
        """
        return self.alive[1:] if self.ordered is None else self.ordered

    @property
    def visit_share(self) -> float:
        """Share of scheduled cell visits whose cell was really flown (losses count as missed)."""
        sched = self.scheduled
        n = int(sched.sum())
        return float(self.visit_flown[sched].sum() / n) if n else 1.0

    @property
    def box_share(self) -> float:
        """Share of scheduled visits whose flown position was also inside the tolerance box."""
        sched = self.scheduled
        n = int(sched.sum())
        return float(self.in_box[sched].sum() / n) if n else 1.0
