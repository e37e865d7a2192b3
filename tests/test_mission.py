"""Exports of a flown run read back with independent readers, matching the tracks within 1 m."""

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest
import shapely
from scaffold import cli
from shapely.geometry import shape

from bridge.config.scenario import load_scenario
from bridge.loop.setup import grid_frame
from bridge.outputs.mission import planned_cells

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "place-flight.toml"
QGC_PLAN_KEYS = {"fileType", "version", "groundStation", "mission", "geoFence", "rallyPoints"}
QGC_MISSION_KEYS = {"version", "firmwareType", "vehicleType", "cruiseSpeed", "hoverSpeed",
                    "plannedHomePosition", "items"}
QGC_ITEM_KEYS = {"type", "autoContinue", "command", "doJumpId", "frame", "params"}


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("place") / "run"
    cli(["run", str(SCENARIO), "--steps", "8", "--quiet", "--no-plots", "--out", str(out)],
        check=True)
    return out


def tracks(run: Path, kind: str) -> dict[str, np.ndarray]:
    t = pq.read_table(run / f"{kind}_tracks.parquet").to_pydict()
    return {k: np.asarray(v) for k, v in t.items()}


def metres_off(run: Path, lat, lon, alt, want: dict[str, np.ndarray]) -> float:
    """Largest 3D distance (m) between read-back points and the table's ENU positions."""
    frame = grid_frame(load_scenario(run / "scenario.resolved.json"))
    e, n, u = frame.to_enu(np.asarray(lat), np.asarray(lon), np.asarray(alt))
    return float(np.max(np.sqrt((e - want["east"]) ** 2 + (n - want["north"]) ** 2
                                + (u - want["up"]) ** 2)))


def vehicle(table: dict[str, np.ndarray], vid: int) -> dict[str, np.ndarray]:
    rows = table["vehicle_id"] == vid
    return {k: v[rows] for k, v in table.items()}


def expected_waypoints(run: Path, vid: int) -> dict[str, np.ndarray]:
    scenario = load_scenario(run / "scenario.resolved.json")
    frame = grid_frame(scenario)
    dt = json.loads((run / "summary.json").read_text())["flight"]["dt_step_s"]
    cells = planned_cells(tracks(run, "planned"), vid, dt)
    e, n = frame.cell_centre(cells[:, 0], cells[:, 1])
    return {"east": e, "north": n, "up": np.full(e.shape, frame.layer_altitude(vid))}


def test_the_flown_place_run_writes_mission_and_no_airspace_violation(run: Path) -> None:
    summary = json.loads((run / "summary.json").read_text())
    assert summary["flight"]["airspace"]["samples"] == 0
    assert "pos" in (run / "metrics.csv").read_text().splitlines()[0]
    assert {p.name for p in (run / "mission").iterdir()} >= {
        "uav_0.plan", "uav_0.waypoints", "mission.kml", "mission.geojson", "tracks.acmi"}


def test_the_recording_maps_the_place_its_hole_and_keep_out(
    run: Path, read_geo: Callable[[Path], dict[str, list[Any]]]
) -> None:
    place = load_scenario(run / "scenario.resolved.json").area.placed
    assert place is not None
    geo = read_geo(run / "run.rrd")
    rings = [np.asarray(r.coords)[:, ::-1] for p in getattr(place.area_ll, "geoms",
             [place.area_ll]) for r in (p.exterior, *p.interiors)]
    assert len(geo["/map/area"]) == len(rings) >= 2  # the shore and its island
    for got, want in zip(geo["/map/area"], rings, strict=True):
        assert np.array_equal(got, want)
    (zone,) = geo["/map/keep_out/0"]
    assert np.array_equal(zone, np.asarray(place.keep_outs_ll[0].exterior.coords)[:, ::-1])
    flown = tracks(run, "flown")
    for vid in (0, 1, 2):
        (track,) = geo[f"/map/vehicles/{vid}/flown"]
        mine = vehicle(flown, vid)
        assert {tuple(p) for p in track} <= set(zip(mine["lat"], mine["lon"], strict=True))


def test_wpl_reads_back_with_pymavlink(run: Path) -> None:
    from pymavlink import mavwp

    for vid in range(3):
        loader = mavwp.MAVWPLoader()
        n = loader.load(str(run / "mission" / f"uav_{vid}.waypoints"))
        wps = [loader.wp(i) for i in range(1, n)]
        assert all(w.command == 16 and w.frame == 3 for w in wps)
        want = expected_waypoints(run, vid)
        assert len(wps) == want["east"].size == 9
        off = metres_off(run, [w.x for w in wps], [w.y for w in wps], [w.z for w in wps], want)
        assert off < 1.0, off


def test_qgc_plan_has_the_documented_fields_and_fences(run: Path) -> None:
    plan = json.loads((run / "mission" / "uav_1.plan").read_text())
    assert QGC_PLAN_KEYS <= plan.keys() and plan["fileType"] == "Plan"
    mission = plan["mission"]
    assert QGC_MISSION_KEYS <= mission.keys() and mission["version"] == 2
    items = mission["items"]
    assert all(QGC_ITEM_KEYS <= it.keys() and it["command"] == 16 for it in items)
    lat, lon, alt = (np.array([it["params"][k] for it in items]) for k in (4, 5, 6))
    assert metres_off(run, lat, lon, alt, expected_waypoints(run, 1)) < 1.0
    fences = plan["geoFence"]["polygons"]
    assert fences[0]["inclusion"] and not any(f["inclusion"] for f in fences[1:])
    corridor = shapely.Polygon([(b, a) for a, b in fences[1]["polygon"]])
    scenario = load_scenario(run / "scenario.resolved.json")
    assert corridor.symmetric_difference(scenario.area.placed.keep_outs_ll[0]).area < 1e-12


def test_kml_reads_back_with_fastkml(run: Path) -> None:
    from fastkml import kml

    doc = kml.KML.parse(str(run / "mission" / "mission.kml"))
    marks = {}

    def walk(node) -> None:
        for f in getattr(node, "features", None) or []:
            if getattr(f, "geometry", None) is not None:
                marks[f.name] = f.geometry
            walk(f)

    walk(doc)
    assert {"area", "keep_out", "area_plus_margin"} <= marks.keys()
    assert len(list(shape(marks["area"].__geo_interface__).interiors)) == 1
    flown = tracks(run, "flown")
    for vid in range(3):
        pts = np.array(marks[f"flown_track uav_{vid}"].__geo_interface__["coordinates"])
        assert metres_off(run, pts[:, 1], pts[:, 0], pts[:, 2], vehicle(flown, vid)) < 1.0


def test_geojson_reads_back_with_shapely(run: Path) -> None:
    geo = json.loads((run / "mission" / "mission.geojson").read_text())
    by_kind = {}
    for f in geo["features"]:
        key = f["properties"]["kind"] + str(f["properties"].get("vehicle_id", ""))
        by_kind[key] = shape(f["geometry"])
    assert by_kind["area"].is_valid and by_kind["keep_out"].intersects(by_kind["area"])
    for kind in ("flown", "planned"):
        table = tracks(run, kind)
        for vid in range(3):
            pts = np.array(by_kind[f"{kind}_track{vid}"].coords)
            assert metres_off(run, pts[:, 1], pts[:, 0], pts[:, 2], vehicle(table, vid)) < 1.0


def parse_acmi(path: Path) -> tuple[dict[str, str], dict[str, list[tuple[float, list[float]]]]]:
    """Read ACMI 2.2 (a small parser): header properties and each object's (time, T fields)."""
    lines = path.read_text().splitlines()
    assert lines[0] == "FileType=text/acmi/tacview" and lines[1] == "FileVersion=2.2"
    header, objects, t = {}, {}, 0.0
    for line in lines[2:]:
        if line.startswith("#"):
            t = float(line[1:])
        elif line.startswith("0,"):
            key, value = line[2:].split("=", 1)
            header[key] = value
        else:
            obj, rest = line.split(",", 1)
            props = dict(p.split("=", 1) for p in rest.split(","))
            objects.setdefault(obj, []).append((t, [float(v) for v in props["T"].split("|")]))
    return header, objects


def test_acmi_reads_back_with_roll_pitch_heading(run: Path) -> None:
    header, objects = parse_acmi(run / "mission" / "tracks.acmi")
    lon0, lat0 = float(header["ReferenceLongitude"]), float(header["ReferenceLatitude"])
    flown = tracks(run, "flown")
    assert len(objects) == 3
    for vid in range(3):
        samples = objects[f"{vid + 1:x}"]
        t = np.array([s[0] for s in samples])
        v = np.array([s[1] for s in samples])
        want = vehicle(flown, vid)
        assert np.allclose(t, want["time"], atol=0.006) and v.shape[1] == 6
        assert metres_off(run, v[:, 1] + lat0, v[:, 0] + lon0, v[:, 2], want) < 1.0
        assert np.allclose(v[:, 3], np.degrees(want["bank"]), atol=0.01)
        assert np.allclose(v[:, 5], np.degrees(want["heading"]) % 360.0, atol=0.01)


def test_export_rewrites_the_same_mission(run: Path) -> None:
    before = {p.name: p.read_bytes() for p in (run / "mission").iterdir()}
    cli(["export", str(run)], check=True)
    after = {p.name: p.read_bytes() for p in (run / "mission").iterdir()}
    assert before == after
