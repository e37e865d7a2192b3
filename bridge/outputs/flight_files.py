"""The files a flown run writes from its :class:`~bridge.loop.flight_record.FlightRecord`.

Track tables (Parquet, columns :data:`~bridge.loop.flight_record.TRACK_COLUMNS`), the
scheduled cells (``scheduled.csv``) and the ``flight`` section of ``summary.json``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bridge.loop.flight_record import TRACK_COLUMNS, FlightRecord
from bridge.outputs.atomic import replacing
from planner.certainty import CERTAINTY_LEVELS, steps_to

FLIGHT_FILES = {
    "planned": "planned_tracks.parquet",
    "flown": "flown_tracks.parquet",
    "recording": "run.rrd",
    "tracks_png": "tracks3d.png",
    "scheduled": "scheduled.csv",
}
"""File names a flown run adds to its run folder."""


def write_tracks(record: FlightRecord, run_dir: Path) -> dict[str, Path]:
    """Write ``planned_tracks.parquet`` and ``flown_tracks.parquet`` (atomically); return paths."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out: dict[str, Path] = {}
    for kind in ("planned", "flown"):
        table = getattr(record, kind)
        path = run_dir / FLIGHT_FILES[kind]
        with replacing(path) as tmp:
            pq.write_table(pa.table({c: table[c] for c in TRACK_COLUMNS}), tmp)
        out[kind] = path
    return out


SCHEDULED_COLUMNS = (
    "step", "vehicle_id", "x", "y", "heading", "flown_x", "flown_y", "flown_heading",
    "ordered", "visit_flown", "in_box", "replanned", "fallback",
)
"""Columns of ``scheduled.csv``: per step ``1..T`` and vehicle, the cell and heading the planner
scheduled for the step's end, the cell and snapped heading flown there, and 0/1 flags: ordered
to fly the step, scheduled cell flown, inside its waypoint box, re-planned from the flown
state, flown on the generator's fallback reference."""


def write_scheduled(record: FlightRecord, run_dir: Path) -> Path:
    """Write ``scheduled.csv`` (:data:`SCHEDULED_COLUMNS`, rows by step then vehicle) atomically."""
    t, n = record.steps, record.ids.size
    blank = np.zeros((t, n), bool)
    cols = [
        np.repeat(np.arange(1, t + 1), n), np.tile(record.ids, t),
        record.scheduled_x[1:], record.scheduled_y[1:], record.scheduled_o[1:],
        record.flown_x[1:], record.flown_y[1:], record.flown_o[1:],
        record.scheduled, record.visit_flown, record.in_box, record.replans,
        blank if record.fallback_steps is None else record.fallback_steps,
    ]
    table = np.stack([np.asarray(c).reshape(-1).astype(np.int64) for c in cols], axis=1)
    path = run_dir / FLIGHT_FILES["scheduled"]
    with replacing(path) as tmp:
        np.savetxt(tmp, table, fmt="%d", delimiter=",", header=",".join(SCHEDULED_COLUMNS),
                   comments="")
    return path


def flight_summary(
    record: FlightRecord, grid_only_certainty: NDArray[np.float64] | None = None
) -> dict[str, Any]:
    """Build the ``flight`` section of ``summary.json`` (JSON-ready).

    ``grid_only_certainty``: the certainty curve of the grid-only run of the same scenario,
    strategy and seed, to compare steps to 98 % flown vs on the grid alone.
    """
    flown98 = steps_to(record.certainty, 98)
    grid98 = steps_to(grid_only_certainty, 98) if grid_only_certainty is not None else None
    ratio = flown98 / grid98 if flown98 is not None and grid98 else None
    return {
        "aircraft": {str(int(i)): m for i, m in zip(record.ids, record.models, strict=True)},
        "cell_size_m": record.frame.cell_size_m,
        "dt_step_s": record.dt_step_s,
        "flight_time_s": record.steps * record.dt_step_s,
        "scheduled_visits": int(record.scheduled.sum()),
        "visit_share_flown": record.visit_share,
        "visit_share_in_box": record.box_share,
        "replans_off_plan": int(record.replans.sum()),
        "envelope": record.envelope,
        "cross_track_m": record.cross_track_m,
        "fallbacks": record.fallbacks,
        "separation": record.separation,
        "lost": [
            {"vehicle_id": x.vehicle_id, "step": x.step, "time_s": round(x.time_s, 3),
             "reason": x.reason} | ({"detail": x.detail} if x.detail else {})
            for x in record.losses
        ],
        "steps_to_98_flown": flown98,
        "steps_to_98_grid_only": grid98,
        "steps_to_98_ratio": ratio,
        "steps_to_certainty_grid_only": None if grid_only_certainty is None else {
            str(p): steps_to(grid_only_certainty, p) for p in CERTAINTY_LEVELS
        },
        "timing": record.timing,
    }
