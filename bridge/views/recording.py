"""A rerun ``.rrd`` recording of a flown run, written from its :class:`FlightRecord` only.

Entities (local ENU metres, ``up`` as the 3D z axis):

* ``world/area``: outlines of the searched area and of area-plus-margin (static).
* ``world/map``: one flat box per searched cell, coloured by uncertainty on the colour map
  of the PNGs (:mod:`bridge.views.palette`: viridis, log scale ``C**2`` to 1), every step.
* ``world/vehicles/{id}/flown``: the flown track up to the end of each step (line strip).
* ``world/vehicles/{id}/planned``: the reference the trajectory generator gave for each step.
* ``world/vehicles/{id}/aircraft``: the aircraft position at every flown sample.
* ``world/waypoints``: the scheduled cell centres each step was meant to reach.
* ``world/lost/{id}``: a marker where an aircraft was lost, labelled with the reason.
* ``world/separation``: at each listed closest approach (``flight.separation``), a line
  between the two aircraft labelled with the pair and the 3D and horizontal distances (red
  for a breach of the minimum separation).
* Vehicle ``k`` has colour ``vehicle_colours(n)[k]`` here and in every PNG.
* ``metrics/certainty``: ``1 - Z(t)/Z(0)``.

The map view (geodetic, ``[lat, lon]`` degrees, on rerun's map tiles):

* ``map/area``: the area's outline: a place's polygon (holes included), or the corners of the
  ``lx x ly`` rectangle; ``map/margin``: area-plus-margin (static).
* ``map/keep_out/{k}``: each keep-out zone's outline (static).
* ``map/vehicles/{id}/flown``: the whole flown track (static, thinned as the 3D trails);
  ``map/vehicles/{id}/aircraft``: the position at every flown sample (``flight_time``).

A default blueprint shows the 3D view and the map side by side, the certainty below.

Two timelines: ``step`` (planner step, sequence) and ``flight_time`` (seconds of flight).
rerun is imported lazily, so the rest of the package works without it being loaded.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import MultiPolygon, Polygon

from bridge.frames import GridFrame
from bridge.loop.flight_record import FlightRecord
from bridge.outputs.atomic import replacing
from bridge.views.palette import LOST_RGB, uncertainty_colours, vehicle_colours

APPLICATION_ID = "uavsearch"
"""The rerun application id of every recording (the recording id is each run's own)."""

TRAIL_POINTS_PER_STEP = 6
"""Flown samples kept per step in the logged trails (the Parquet table keeps them all)."""


def _rect(e0: float, e1: float, n0: float, n1: float) -> NDArray[np.float64]:
    return np.array([[e0, n0, 0.0], [e1, n0, 0.0], [e1, n1, 0.0], [e0, n1, 0.0], [e0, n0, 0.0]])


def _vehicle_rows(table: dict[str, NDArray[Any]], vid: int) -> dict[str, NDArray[Any]]:
    sel = table["vehicle_id"] == vid
    return {k: v[sel] for k, v in table.items()}


def write_recording(
    record: FlightRecord, path: Path, *, recording_id: str, application_id: str = APPLICATION_ID,
    area_ll: Polygon | MultiPolygon | None = None, keep_outs_ll: tuple[Any, ...] = (),
) -> Path:
    """Write ``record`` to the ``.rrd`` file ``path`` atomically (no viewer); returns the path.

    ``recording_id``: the run's own (rerun merges recordings that share application and
    recording ids, so two runs opened together must differ). ``area_ll``/``keep_outs_ll``: a
    place's lon/lat polygons for the map view (None / empty for an ``lx x ly`` area).
    """
    with replacing(path) as tmp:
        _write(record, tmp, recording_id, application_id, area_ll, keep_outs_ll)
    return path


def check_recording(path: Path) -> str:
    """Read an ``.rrd`` file with rerun's reader; return its recording id, or raise ValueError.

    The whole recording is streamed, so an empty, truncated (no footer: rerun warns) or damaged
    file is found here, not in the viewer.
    """
    from rerun.chunk import RrdReader

    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        try:
            reader = RrdReader(path)
            stores = reader.recordings()
            rows = sum(chunk.num_rows for chunk in reader.stream().to_chunks()) if stores else 0
        except Exception as err:  # rerun's reader raises RuntimeError for unreadable files
            text = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise ValueError(text.removeprefix(f"Failed to read RRD file at {path}: ")) from None
    if seen:
        first = str(seen[0].message).splitlines()[0].split(": it may be")[0]
        raise ValueError(f"truncated or damaged: {first}")
    if not stores:
        raise ValueError("it holds no recording")
    if rows == 0:
        raise ValueError("it holds no logged data")
    return str(stores[0].recording_id)


def _write(
    record: FlightRecord, path: Path, recording_id: str, application_id: str,
    area_ll: Polygon | MultiPolygon | None, keep_outs_ll: tuple[Any, ...],
) -> None:
    """Log ``record`` into a new ``.rrd`` file ``path``."""
    import rerun as rr

    rec = rr.RecordingStream(application_id, recording_id=recording_id)
    rec.save(str(path), default_blueprint=_blueprint())
    _log_map_view(rec, rr, record, area_ll, keep_outs_ll)
    _log_area(rec, rr, record)
    ids = [int(i) for i in record.ids]
    palette = vehicle_colours(max(ids, default=-1) + 1)
    colours = {vid: palette[vid] for vid in ids}
    flown = {vid: _vehicle_rows(record.flown, vid) for vid in ids}
    planned = {vid: _vehicle_rows(record.planned, vid) for vid in ids}
    for vid in ids:
        _log_aircraft(rec, rr, flown[vid], vid, colours[vid], record.frame.cell_size_m)
    _log_steps(rec, rr, record, flown, planned, colours)
    _log_separation(rec, rr, record, flown)
    rec.flush()
    rec.disconnect()


def _log_area(rec: Any, rr: Any, record: FlightRecord) -> None:
    """Log the 3D view's coordinates and the outlines of the area and of area plus margin."""
    frame, area, s = record.frame, record.frame.area, record.frame.cell_size_m
    e0, e1, n0, n1 = frame.flyable_bounds()
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log(
        "world/area",
        rr.LineStrips3D(
            [_rect(0.0, area.lx * s, 0.0, area.ly * s), _rect(e0, e1, n0, n1)],
            colors=[[40, 40, 40], [150, 150, 150]], labels=["area", "area + margin"],
        ),
        static=True,
    )


def _log_aircraft(
    rec: Any, rr: Any, rows: dict[str, NDArray[Any]], vid: int, colour: NDArray[np.uint8],
    s: float,
) -> None:
    """Log vehicle ``vid``'s flown positions as one column over flight time, and its style."""
    if rows["time"].size:
        rr.send_columns(
            f"world/vehicles/{vid}/aircraft",
            indexes=[rr.TimeColumn("flight_time", duration=rows["time"])],
            columns=rr.Points3D.columns(
                positions=np.stack([rows["east"], rows["north"], rows["up"]], axis=1),
            ),
            recording=rec,
        )
    rec.log(f"world/vehicles/{vid}/aircraft",
            rr.Points3D.from_fields(colors=colour, radii=0.08 * s), static=True)


def _log_steps(
    rec: Any, rr: Any, record: FlightRecord, flown: dict[int, dict[str, NDArray[Any]]],
    planned: dict[int, dict[str, NDArray[Any]]], colours: dict[int, NDArray[np.uint8]],
) -> None:
    """Log every step: the map, certainty, the step's waypoints, the tracks and the losses."""
    frame, area, s = record.frame, record.frame.area, record.frame.cell_size_m
    gx, gy = np.meshgrid(np.arange(area.lx), np.arange(area.ly), indexing="ij")
    ce, cn = frame.cell_centre(gx.ravel(), gy.ravel())
    centres = np.stack([ce, cn, np.zeros_like(ce)], axis=1)
    half = np.tile([0.47 * s, 0.47 * s, 0.5], (centres.shape[0], 1))
    dt = record.dt_step_s
    for t in range(record.steps + 1):
        rec.set_time("step", sequence=t)
        rec.set_time("flight_time", duration=t * dt)
        rec.log("world/map", rr.Boxes3D(centers=centres, half_sizes=half,
                                        colors=uncertainty_colours(record.z[t].ravel(), record.C),
                                        fill_mode="solid"))
        rec.log("metrics/certainty", rr.Scalars(float(record.certainty[t])))
        if t == 0:
            continue
        live = record.alive[t - 1]
        wx, wy = frame.cell_centre(record.scheduled_x[t][live], record.scheduled_y[t][live])
        wu = frame.layer_altitude(np.flatnonzero(live))
        rec.log("world/waypoints", rr.Points3D(np.stack([wx, wy, wu], axis=1),
                                               radii=0.06 * s, colors=[255, 255, 255]))
        for vid in flown:
            _log_step_tracks(rec, rr, flown[vid], planned[vid], vid, colours[vid], t, dt, s)
        for loss in record.losses:
            if loss.step == t:
                rec.log(
                    f"world/lost/{loss.vehicle_id}",
                    rr.Points3D([[loss.east, loss.north, loss.up]], radii=0.25 * s,
                                colors=[LOST_RGB],
                                labels=[f"{loss.vehicle_id}: {loss.reason} "
                                        f"at {loss.time_s:.1f} s"]),
                )


def _log_step_tracks(
    rec: Any, rr: Any, flown: dict[str, NDArray[Any]], planned: dict[str, NDArray[Any]],
    vid: int, colour: NDArray[np.uint8], t: int, dt: float, s: float,
) -> None:
    """Log vehicle ``vid``'s trail up to step ``t`` and its reference for step ``t``."""
    end = t * dt + 1e-9
    done = flown["time"] <= end
    if done.any():
        idx = np.flatnonzero(done)
        stride = max(1, round(idx.size / (TRAIL_POINTS_PER_STEP * t)))
        keep = np.unique(np.concatenate([idx[::stride], idx[-1:]]))
        pts = np.stack([flown["east"][keep], flown["north"][keep], flown["up"][keep]], axis=1)
        rec.log(f"world/vehicles/{vid}/flown",
                rr.LineStrips3D([pts], colors=[colour], radii=0.02 * s))
    step = (planned["time"] > end - dt - 1e-9) & (planned["time"] <= end)
    if step.any():
        pts = np.stack([planned["east"][step], planned["north"][step], planned["up"][step]], 1)
        rec.log(f"world/vehicles/{vid}/planned",
                rr.LineStrips3D([pts], colors=[[255, 255, 255]], radii=0.01 * s))


def _log_separation(
    rec: Any, rr: Any, record: FlightRecord, flown: dict[int, dict[str, NDArray[Any]]],
) -> None:
    """Log the closest approaches of ``record.separation`` at their flight times."""
    sep = record.separation
    least = float(sep["min_separation_m"])
    for event in sep["closest_events"]:
        ends = []
        for vid in event["pair"]:
            rows = flown[vid]
            k = int(np.argmin(np.abs(rows["time"] - event["time_s"])))
            ends.append([rows["east"][k], rows["north"][k], rows["up"][k]])
        rec.set_time("step", sequence=int(np.ceil(event["time_s"] / record.dt_step_s - 1e-9)))
        rec.set_time("flight_time", duration=float(event["time_s"]))
        a, b = event["pair"]
        rec.log("world/separation", rr.LineStrips3D(
            [np.array(ends)], radii=0.03 * record.frame.cell_size_m,
            colors=[LOST_RGB if event["distance_3d_m"] < least else (255, 165, 0)],
            labels=[f"{a}-{b}: {event['distance_3d_m']:.1f} m "
                    f"(horizontal {event['horizontal_m']:.1f} m)"],
        ))


# ----- the map view ------------------------------------------------------------------------


def _blueprint() -> Any:
    """Lay out the 3D view and the map side by side, the certainty below them."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(rrb.Vertical(
        rrb.Horizontal(rrb.Spatial3DView(origin="world", name="3D"),
                       rrb.MapView(origin="map", name="map")),
        rrb.TimeSeriesView(origin="metrics", name="certainty"),
        row_shares=[3, 1],
    ))


def rectangle_lat_lon(frame: GridFrame, pad: int) -> NDArray[np.float64]:
    """Ring the area's rectangle grown by ``pad`` cells: closed (5, 2) ``[lat, lon]`` (deg)."""
    a = frame.area
    gx = np.array([-pad, a.lx + pad, a.lx + pad, -pad, -pad], dtype=np.float64) - 0.5
    gy = np.array([-pad, -pad, a.ly + pad, a.ly + pad, -pad], dtype=np.float64) - 0.5
    e, n = frame.cell_centre(gx, gy)  # cell_centre adds half a cell: these are the corners
    lat, lon, _ = frame.to_geodetic(e, n, np.zeros(5))
    return np.column_stack([lat, lon])


def polygon_lat_lon(geom: Polygon | MultiPolygon) -> list[NDArray[np.float64]]:
    """Every ring (exteriors and holes) of a lon/lat polygon as ``[lat, lon]`` arrays (deg)."""
    parts = list(geom.geoms) if isinstance(geom, MultiPolygon) else [geom]
    rings = [r for p in parts for r in (p.exterior, *p.interiors)]
    return [np.asarray(r.coords, dtype=np.float64)[:, 1::-1] for r in rings]


def _log_map_view(
    rec: Any, rr: Any, record: FlightRecord, area_ll: Polygon | MultiPolygon | None,
    keep_outs_ll: tuple[Any, ...],
) -> None:
    """Log the area, margin, keep-outs and flown tracks in lat/lon for the map view."""
    frame = record.frame
    area = polygon_lat_lon(area_ll) if area_ll is not None else [rectangle_lat_lon(frame, 0)]
    rec.log("map/area", rr.GeoLineStrings(lat_lon=area, colors=[[40, 40, 40]]), static=True)
    rec.log("map/margin", rr.GeoLineStrings(
        lat_lon=[rectangle_lat_lon(frame, frame.area.margin)], colors=[[150, 150, 150]]),
        static=True)
    for k, zone in enumerate(keep_outs_ll):
        rec.log(f"map/keep_out/{k}", rr.GeoLineStrings(
            lat_lon=polygon_lat_lon(zone), colors=[[200, 0, 0]]), static=True)
    steps = max(record.steps, 1)
    ids = [int(i) for i in record.ids]
    palette = vehicle_colours(max(ids, default=-1) + 1)
    for vid in ids:
        rows = _vehicle_rows(record.flown, vid)
        if rows["time"].size == 0:
            continue
        colour = palette[vid]
        stride = max(1, round(rows["time"].size / (TRAIL_POINTS_PER_STEP * steps)))
        keep = np.unique(np.r_[np.arange(0, rows["time"].size, stride), rows["time"].size - 1])
        track = np.column_stack([rows["lat"][keep], rows["lon"][keep]])
        rec.log(f"map/vehicles/{vid}/flown",
                rr.GeoLineStrings(lat_lon=[track], colors=[colour]), static=True)
        rr.send_columns(
            f"map/vehicles/{vid}/aircraft",
            indexes=[rr.TimeColumn("flight_time", duration=rows["time"])],
            columns=rr.GeoPoints.columns(positions=np.column_stack([rows["lat"], rows["lon"]])),
            recording=rec,
        )
        rec.log(f"map/vehicles/{vid}/aircraft", rr.GeoPoints.from_fields(colors=colour),
                static=True)
