"""``uavsearch export``: write the ``mission/`` folder of an existing flown run from its files."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from bridge.config.errors import InputError
from bridge.config.places import PlacedGrid
from bridge.config.scenario import Scenario, load_scenario
from bridge.loop.flight_record import TRACK_COLUMNS, FlightRecord
from bridge.loop.setup import grid_frame
from bridge.outputs.flight_files import FLIGHT_FILES
from bridge.outputs.mission import MISSION_DIR, Table, write_mission
from bridge.outputs.run_folder import RESOLVED_NAME, SUMMARY_NAME


def lost_points(flown: Table, lost: dict[int, float]) -> dict[int, tuple[float, float, float,
                                                                            float]]:
    """``{vehicle id: (time s, lat, lon, alt)}`` of the last flown sample of each lost aircraft."""
    out = {}
    for vid, t in lost.items():
        rows = np.flatnonzero(flown["vehicle_id"] == vid)
        if rows.size:
            k = rows[-1]
            out[vid] = (float(t), float(flown["lat"][k]), float(flown["lon"][k]),
                        float(flown["alt"][k]))
    return out


def place_polygons(place: PlacedGrid | None) -> tuple[Any, tuple[Any, ...]]:
    """Return the area and keep-out polygons (lon/lat) of a place, or ``(None, ())``."""
    return (None, ()) if place is None else (place.area_ll, place.keep_outs_ll)


def mission_of_record(
    record: FlightRecord, scenario: Scenario, out: Path
) -> dict[str, Path]:
    """Write ``out/mission/`` from a flown run's record (what ``uavsearch run`` does)."""
    ids = [int(i) for i in record.ids]
    lost = lost_points(record.flown, {x.vehicle_id: x.time_s for x in record.losses})
    area, keep_outs = place_polygons(scenario.area.placed)
    return write_mission(
        out / MISSION_DIR, record.frame, record.planned, record.flown, ids,
        dict(zip(ids, record.models, strict=True)), record.dt_step_s,
        record.frame.cell_size_m / record.dt_step_s, lost, area, keep_outs, scenario.name)


def export_run(run_dir: str | Path) -> dict[str, Path]:
    """Write ``run_dir/mission/`` from a flown run folder's scenario, summary and track tables."""
    import pyarrow.parquet as pq

    run = Path(run_dir)
    if not (run / FLIGHT_FILES["flown"]).is_file():
        raise InputError(f"{run}: no {FLIGHT_FILES['flown']} here; expected the folder of a "
                         "flown run (uavsearch run SCENARIO with a [flight] section)")
    scenario = load_scenario(run / RESOLVED_NAME)
    summary = json.loads((run / SUMMARY_NAME).read_text(encoding="utf-8"))
    flight = summary.get("flight") or {}
    if "dt_step_s" not in flight:
        raise InputError(f"{run}: summary.json has no flight section to export")
    tables = {k: pq.read_table(run / FLIGHT_FILES[k]).to_pydict() for k in ("planned", "flown")}
    planned, flown = ({c: np.asarray(t[c]) for c in TRACK_COLUMNS} for t in
                      (tables["planned"], tables["flown"]))
    ids = list(range(scenario.team.n_vehicles))
    models = {int(k): v for k, v in flight.get("aircraft", {}).items()}
    lost = lost_points(flown, {int(x["vehicle_id"]): float(x["time_s"])
                               for x in flight.get("lost", [])})
    area, keep_outs = place_polygons(scenario.area.placed)
    dt = float(flight["dt_step_s"])
    frame = grid_frame(scenario)
    return write_mission(run / MISSION_DIR, frame, planned, flown, ids, models, dt,
                         frame.cell_size_m / dt, lost, area, keep_outs, scenario.name)
