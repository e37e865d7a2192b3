"""A flown run's ``mission/`` folder: the plan and the flight in the formats other tools read.

Written from the run folder's track tables (never from live state), so ``uavsearch export``
writes the same files for an existing run:

- ``uav_<id>.plan``: QGroundControl plan (JSON, ``fileType "Plan"``, mission version 2), one
  ``MAV_CMD_NAV_WAYPOINT`` (16) per planned cell centre at the aircraft's layer altitude
  (``MAV_FRAME_GLOBAL_RELATIVE_ALT``, 3: m above the area's origin), and a geofence: the
  area-plus-margin the aircraft may fly in (inclusion) and each keep-out (exclusion);
- ``uav_<id>.waypoints``: the same mission as MAVLink WPL 110 text (item 0 the home point);
- ``mission.kml`` and ``mission.geojson``: area, keep-outs, area-plus-margin, each aircraft's
  planned and flown 3D tracks (lon, lat, m above the ellipsoid) and lost-aircraft points;
- ``tracks.acmi``: Tacview ACMI 2.2 of the flown tracks, one object per aircraft, with roll,
  pitch (the flight-path angle, as pitch is not recorded) and heading in degrees.

Planned cells are read from the planned track at each step's end (the scan instant), where the
reference sits in the waypoint box of the cell it was scheduled to reach.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import MultiPolygon, Polygon, mapping

from bridge.frames import GridFrame

MAV_CMD_NAV_WAYPOINT = 16
MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_TYPE_FIXED_WING = 1
MAV_AUTOPILOT_GENERIC = 0
KML_NS = "http://www.opengis.net/kml/2.2"
MISSION_DIR = "mission"

Table = dict[str, NDArray[Any]]


def planned_cells(planned: Table, vehicle_id: int, dt_step_s: float) -> NDArray[np.int64]:
    """(k, 2) cells of one aircraft's planned track at each step's end (step 0 the start)."""
    rows = planned["vehicle_id"] == vehicle_id
    t, cx, cy = planned["time"][rows], planned["cell_x"][rows], planned["cell_y"][rows]
    if t.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    steps = np.arange(0, math.floor(t[-1] / dt_step_s + 1e-6) + 1)
    idx = np.clip(np.searchsorted(t, steps * dt_step_s - 1e-6), 0, t.size - 1)
    return np.column_stack([cx[idx], cy[idx]]).astype(np.int64)


def waypoints(
    frame: GridFrame, planned: Table, vehicle_id: int, layer: int, dt_step_s: float
) -> NDArray[np.float64]:
    """(k, 3) ``lat, lon`` (deg) and height above the origin's (m) of one aircraft's mission.

    The height is geodetic (as an autopilot holds it), not ENU ``up``: they part by the Earth's
    curvature, about 0.3 m at 2 km from the origin.
    """
    cells = planned_cells(planned, vehicle_id, dt_step_s)
    e, n = frame.cell_centre(cells[:, 0], cells[:, 1])
    up = np.full(e.shape, float(frame.layer_altitude(layer)))
    lat, lon, alt = frame.to_geodetic(e, n, up)
    return np.column_stack([lat, lon, alt - frame.origin_alt_m])


def flyable_polygon(frame: GridFrame) -> Polygon:
    """Area-plus-margin as a lon/lat polygon (its corners; the sides are straight in ENU)."""
    m, a = frame.area.margin, frame.area
    gx = np.array([-m, a.lx + m, a.lx + m, -m], dtype=np.float64) - 0.5
    gy = np.array([-m, -m, a.ly + m, a.ly + m], dtype=np.float64) - 0.5
    e, n = frame.cell_centre(gx, gy)  # cell_centre adds half a cell: these are the corners
    lat, lon, _ = frame.to_geodetic(e, n, np.zeros(4))
    return Polygon(np.column_stack([lon, lat]))


def _rings(geom: Polygon | MultiPolygon) -> list[Polygon]:
    return list(geom.geoms) if isinstance(geom, MultiPolygon) else [geom]


def qgc_plan(
    wps: NDArray[np.float64], flyable: Polygon, keep_outs: tuple[Any, ...], cruise_mps: float
) -> dict[str, Any]:
    """QGroundControl ``.plan`` JSON of one aircraft (QGC's documented plan file fields)."""
    items = [
        {
            "type": "SimpleItem", "autoContinue": True, "command": MAV_CMD_NAV_WAYPOINT,
            "doJumpId": k + 1, "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
            "params": [0, 0, 0, None, float(lat), float(lon), float(alt)],
            "Altitude": float(alt), "AltitudeMode": 1, "AMSLAltAboveTerrain": None,
        }
        for k, (lat, lon, alt) in enumerate(wps)
    ]

    def fence(poly: Polygon, inclusion: bool) -> dict[str, Any]:
        return {"inclusion": inclusion, "version": 1,
                "polygon": [[float(y), float(x)] for x, y in list(poly.exterior.coords)[:-1]]}

    polygons = [fence(flyable, True)] + [
        fence(p, False) for k in keep_outs for p in _rings(k)]
    home = [float(wps[0, 0]), float(wps[0, 1]), 0.0] if len(wps) else [0.0, 0.0, 0.0]
    return {
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "mission": {
            "version": 2, "firmwareType": MAV_AUTOPILOT_GENERIC, "vehicleType": MAV_TYPE_FIXED_WING,
            "cruiseSpeed": cruise_mps, "hoverSpeed": cruise_mps, "globalPlanAltitudeMode": 1,
            "plannedHomePosition": home, "items": items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": polygons},
        "rallyPoints": {"version": 2, "points": []},
    }


def wpl_text(wps: NDArray[np.float64]) -> str:
    """MAVLink ``QGC WPL 110`` text: home (item 0, absolute) then one waypoint per cell."""
    lines = ["QGC WPL 110"]
    if len(wps):
        lines.append(f"0\t1\t{MAV_FRAME_GLOBAL}\t{MAV_CMD_NAV_WAYPOINT}\t0\t0\t0\t0\t"
                     f"{wps[0, 0]:.9f}\t{wps[0, 1]:.9f}\t0.000\t1")
    for k, (lat, lon, alt) in enumerate(wps, start=1):
        lines.append(f"{k}\t0\t{MAV_FRAME_GLOBAL_RELATIVE_ALT}\t{MAV_CMD_NAV_WAYPOINT}\t0\t0\t0\t0"
                     f"\t{lat:.9f}\t{lon:.9f}\t{alt:.3f}\t1")
    return "\n".join(lines) + "\n"


def _track(table: Table, vid: int) -> Table:
    rows = table["vehicle_id"] == vid
    return {k: v[rows] for k, v in table.items()}


def geojson_doc(
    area: Any, keep_outs: tuple[Any, ...], flyable: Polygon, planned: Table, flown: Table,
    ids: list[int], lost: dict[int, tuple[float, float, float, float]],
) -> dict[str, Any]:
    """GeoJSON FeatureCollection (lon, lat, alt m) of the places and the tracks."""
    feats: list[dict[str, Any]] = []

    def add(geom: Any, **props: Any) -> None:
        feats.append({"type": "Feature", "properties": props, "geometry": mapping(geom)})

    if area is not None:
        add(area, kind="area")
    for k in keep_outs:
        add(k, kind="keep_out")
    add(flyable, kind="area_plus_margin")
    for vid in ids:
        for kind, table in (("planned", planned), ("flown", flown)):
            tr = _track(table, vid)
            if tr["time"].size >= 2:
                feats.append({"type": "Feature",
                              "properties": {"kind": f"{kind}_track", "vehicle_id": vid},
                              "geometry": {"type": "LineString", "coordinates": np.column_stack(
                                  [tr["lon"], tr["lat"], tr["alt"]]).tolist()}})
    for vid, (t, lat, lon, alt) in lost.items():
        add(shapely.Point(lon, lat, alt), kind="lost", vehicle_id=vid, time_s=t)
    return {"type": "FeatureCollection", "features": feats}


def kml_doc(geo: dict[str, Any], name: str) -> bytes:
    """KML 2.2 of the same features as :func:`geojson_doc` (tracks absolute altitude)."""
    ET.register_namespace("", KML_NS)
    q = f"{{{KML_NS}}}"
    root = ET.Element(q + "kml")
    doc = ET.SubElement(root, q + "Document")
    ET.SubElement(doc, q + "name").text = name

    def coords(parent: ET.Element, pts: list[list[float]]) -> None:
        ET.SubElement(parent, q + "coordinates").text = " ".join(
            ",".join(f"{c:.9f}" if j < 2 else f"{c:.3f}" for j, c in enumerate(p)) for p in pts)

    def ring(parent: ET.Element, tag: str, pts: list[list[float]]) -> None:
        lr = ET.SubElement(ET.SubElement(parent, q + tag), q + "LinearRing")
        coords(lr, pts)

    for f in geo["features"]:
        props, g = f["properties"], f["geometry"]
        pm = ET.SubElement(doc, q + "Placemark")
        label = props["kind"] + (f" uav_{props['vehicle_id']}" if "vehicle_id" in props else "")
        ET.SubElement(pm, q + "name").text = label
        polys = [g["coordinates"]] if g["type"] == "Polygon" else (
            g["coordinates"] if g["type"] == "MultiPolygon" else [])
        if polys:
            parent = ET.SubElement(pm, q + "MultiGeometry") if len(polys) > 1 else pm
            for rings in polys:
                poly = ET.SubElement(parent, q + "Polygon")
                ring(poly, "outerBoundaryIs", rings[0])
                for hole in rings[1:]:
                    ring(poly, "innerBoundaryIs", hole)
        elif g["type"] == "LineString":
            ls = ET.SubElement(pm, q + "LineString")
            ET.SubElement(ls, q + "altitudeMode").text = "absolute"
            coords(ls, g["coordinates"])
        elif g["type"] == "Point":
            pt = ET.SubElement(pm, q + "Point")
            ET.SubElement(pt, q + "altitudeMode").text = "absolute"
            coords(pt, [list(g["coordinates"])])
    return bytes(ET.tostring(root, encoding="utf-8", xml_declaration=True))


def acmi_text(flown: Table, ids: list[int], models: dict[int, str], lat0: float,
              lon0: float) -> str:
    """Tacview ACMI 2.2 text: ``T=lon|lat|alt|roll|pitch|yaw`` relative to the reference point."""
    lines = ["FileType=text/acmi/tacview", "FileVersion=2.2",
             "0,ReferenceTime=2000-01-01T00:00:00Z", "0,Title=uavsearch flown tracks",
             f"0,ReferenceLongitude={lon0:.9f}", f"0,ReferenceLatitude={lat0:.9f}"]
    per: dict[float, list[str]] = {}
    for vid in ids:
        tr = _track(flown, vid)
        if tr["time"].size == 0:
            continue
        dist = np.hypot(np.gradient(tr["east"]), np.gradient(tr["north"]))
        pitch = np.degrees(np.arctan2(np.gradient(tr["up"]), np.maximum(dist, 1e-6)))
        obj = f"{vid + 1:x}"
        for k in range(tr["time"].size):
            t = round(float(tr["time"][k]), 2)
            fields = (f"{obj},T={tr['lon'][k] - lon0:.9f}|{tr['lat'][k] - lat0:.9f}|"
                      f"{tr['alt'][k]:.3f}|{math.degrees(tr['bank'][k]):.2f}|{pitch[k]:.2f}|"
                      f"{math.degrees(tr['heading'][k]) % 360.0:.2f}")
            if k == 0:
                fields += (f",Type=Air+FixedWing,Name={models.get(vid, 'aircraft')},"
                           f"CallSign=uav_{vid}")
            per.setdefault(t, []).append(fields)
    for t in sorted(per):
        lines.append(f"#{t:.2f}")
        lines.extend(per[t])
    return "\n".join(lines) + "\n"


def write_mission(
    out: Path, frame: GridFrame, planned: Table, flown: Table, ids: list[int],
    models: dict[int, str], dt_step_s: float, cruise_mps: float,
    lost: dict[int, tuple[float, float, float, float]],
    area: Any = None, keep_outs: tuple[Any, ...] = (), name: str = "uavsearch",
) -> dict[str, Path]:
    """Write the ``mission/`` folder (see the module docstring); returns the files by name.

    ``lost``: ``{vehicle id: (time s, lat, lon, alt)}``; ``area``/``keep_outs``: lon/lat
    polygons of a place (None / empty for an ``lx x ly`` area).
    """
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {}
    flyable = flyable_polygon(frame)
    for layer, vid in enumerate(ids):
        wps = waypoints(frame, planned, vid, layer, dt_step_s)
        plan = out / f"uav_{vid}.plan"
        plan.write_text(json.dumps(qgc_plan(wps, flyable, keep_outs, cruise_mps), indent=1),
                        encoding="utf-8")
        wpl = out / f"uav_{vid}.waypoints"
        wpl.write_text(wpl_text(wps), encoding="utf-8")
        files[plan.name], files[wpl.name] = plan, wpl
    geo = geojson_doc(area, keep_outs, flyable, planned, flown, ids, lost)
    files["mission.geojson"] = out / "mission.geojson"
    files["mission.geojson"].write_text(json.dumps(geo), encoding="utf-8")
    files["mission.kml"] = out / "mission.kml"
    files["mission.kml"].write_bytes(kml_doc(geo, name))
    files["tracks.acmi"] = out / "tracks.acmi"
    files["tracks.acmi"].write_text(
        acmi_text(flown, ids, models, frame.origin_lat_deg, frame.origin_lon_deg),
        encoding="utf-8")
    return files


def airspace_violations(flown: Table, keep_outs: tuple[Any, ...]) -> dict[str, Any]:
    """Flown samples inside a keep-out: count, and each entry with aircraft and times (s)."""
    if not keep_outs or flown["time"].size == 0:
        return {"samples": 0, "entries": []}
    zone = shapely.union_all(list(keep_outs))
    shapely.prepare(zone)
    inside = shapely.contains_xy(zone, flown["lon"], flown["lat"])
    entries = []
    for vid in np.unique(flown["vehicle_id"][inside]).tolist():
        rows = flown["vehicle_id"] == vid
        t, hit = flown["time"][rows], inside[rows]
        edges = np.flatnonzero(np.diff(np.concatenate([[0], hit.astype(np.int8), [0]])))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            entries.append({"vehicle_id": int(vid), "time_in_s": float(t[a]),
                            "time_out_s": float(t[b - 1]), "samples": int(b - a)})
    return {"samples": int(inside.sum()), "entries": entries}
