"""Areas from real places: polygons to grids, keep-outs, POC/POS and the one-line refusals."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from bridge.config.places import read_polygon
from bridge.config.scenario import InputError, load_scenario
from bridge.frames import GridFrame
from bridge.runners.grid import run_grid
from planner.viability import Area

ROOT = Path(__file__).resolve().parents[1]
PLACES = ROOT / "scenarios" / "places"
SQUARE = [[8.50, 47.40], [8.52, 47.40], [8.52, 47.41], [8.50, 47.41], [8.50, 47.40]]


def write_scenario(tmp: Path, area: str, extra: str = "", team: str = "") -> Path:
    team = team or 'starts = [{ x = 1, y = 1, heading = "N" }]'
    text = f"""name = "t"
steps = 20
[area]
{area}
[sensor]
eta = 0.5
C = 0.02
[team]
{team}
[strategy]
kind = "greedy"
{extra}
"""
    path = tmp / "s.toml"
    path.write_text(text)
    return path


def geojson(tmp: Path, name: str, rings: list, props: dict | None = None) -> str:
    feats = [{"type": "Feature", "properties": props or {},
              "geometry": {"type": "Polygon", "coordinates": rings}}]
    (tmp / name).write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    return name


def test_a_square_polygon_gives_its_cells(tmp_path: Path) -> None:
    geojson(tmp_path, "a.geojson", [SQUARE])
    s = load_scenario(write_scenario(tmp_path, 'polygon = "a.geojson"\ncell_size_m = 200.0'))
    # 0.02 deg lon at 47.4 N is 1508 m, 0.01 deg lat is 1112 m
    assert (s.area.lx, s.area.ly) == (math.ceil(1508.0 / 200), math.ceil(1112.0 / 200))
    placed = s.area.placed
    assert placed is not None and placed.rotation_deg == 0.0
    assert abs(placed.origin_lat - 47.40) < 1e-4 and abs(placed.origin_lon - 8.50) < 1e-4
    # inner cells lie inside (a parallel curves by under 1 m in the ENU plane over 1.5 km)
    assert np.allclose(placed.share[:-1, :-1], 1.0, atol=2e-3)
    assert (s.prior[placed.share < 0.5] == 0.02).all()


def test_kml_and_geojson_read_the_same_polygon(tmp_path: Path) -> None:
    coords = " ".join(f"{a},{b},0" for a, b in SQUARE)
    (tmp_path / "a.kml").write_text(
        '<?xml version="1.0" encoding="UTF-8"?><kml xmlns="http://www.opengis.net/kml/2.2">'
        f"<Document><Placemark><Polygon><outerBoundaryIs><LinearRing><coordinates>{coords}"
        "</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></Document></kml>")
    geojson(tmp_path, "a.geojson", [SQUARE])
    a = read_polygon(tmp_path / "a.kml", "polygon")
    b = read_polygon(tmp_path / "a.geojson", "polygon")
    assert a.equals(b)


def test_orientation_auto_wastes_fewer_cells_on_the_shipped_polygon() -> None:
    base = load_scenario(ROOT / "scenarios" / "place-flight.toml")
    data = base.dump(mode="python")
    data["area"] = {k: v for k, v in data["area"].items() if k not in ("lx", "ly")}
    data["area"]["orientation"] = 0.0
    data["area"]["keep_out"] = []
    data["area"]["poc"] = None
    data["strategy"]["weight"] = "uniform"
    data["team"]["starts"] = [{"x": 1, "y": 2, "heading": 0}]
    from bridge.config.scenario import scenario_from_dict

    north = scenario_from_dict(data).area.placed
    auto = base.area.placed
    assert north is not None and auto is not None
    assert auto.wasted_cells(0.5) < north.wasted_cells(0.5)


def test_the_shipped_place_has_a_hole_a_keep_out_and_a_non_uniform_poc() -> None:
    s = load_scenario(ROOT / "scenarios" / "place-flight.toml")
    placed = s.area.placed
    assert placed is not None and len(placed.area_ll.interiors) == 1
    assert placed.blocked and s.poc is not None
    assert abs(s.poc.sum() - 1.0) < 1e-12 and s.poc.max() > 3 * s.poc[s.poc > 0].min()


def test_pos_equals_certainty_with_a_uniform_poc(tmp_path: Path) -> None:
    np.savetxt(tmp_path / "poc.csv", np.ones((5, 6)), delimiter=",")
    path = write_scenario(tmp_path, 'lx = 6\nly = 5\npoc = "poc.csv"')
    run = run_grid(load_scenario(path), tmp_path / "run", progress=False, plots=False)
    rows = np.genfromtxt(run.path / "metrics.csv", delimiter=",", names=True)
    assert np.allclose(rows["pos"], rows["certainty"], rtol=0, atol=1e-12)
    assert run.summary["steps_to_pos"] == run.summary["steps_to_certainty"]


def test_a_rotated_frame_round_trips_cells_and_headings() -> None:
    fr = GridFrame(Area(7, 4, 1), 250.0, 47.0, 8.0, rotation_deg=31.0)
    gx, gy = np.meshgrid(np.arange(-1, 8), np.arange(-1, 5), indexing="ij")
    e, n = fr.cell_centre(gx, gy)
    assert np.array_equal(np.stack(fr.cell_of(e, n)), np.stack([gx, gy]))
    o = np.arange(8)
    assert np.array_equal(fr.heading_of_course(fr.course_of_heading(o)), o)
    # the grid's y axis points 31 degrees east of north
    e0, n0 = fr.cell_centre(0, 0)
    e1, n1 = fr.cell_centre(0, 1)
    assert math.isclose(math.degrees(math.atan2(e1 - e0, n1 - n0)), 31.0, abs_tol=1e-9)


BOWTIE = [[8.50, 47.40], [8.52, 47.41], [8.52, 47.40], [8.50, 47.41], [8.50, 47.40]]


@pytest.mark.parametrize(
    ("area", "files", "field"),
    [
        ('polygon = "bow.geojson"\ncell_size_m = 200.0', {"bow.geojson": [BOWTIE]},
         "area.polygon"),
        ('polygon = "a.geojson"\ncell_size_m = 1.0', {"a.geojson": [SQUARE]}, "area.cell_size_m"),
        ('polygon = "a.geojson"', {"a.geojson": [SQUARE]}, "area.cell_size_m"),
        ('polygon = "missing.geojson"\ncell_size_m = 200.0', {}, "area.polygon"),
        ('polygon = "a.txt"\ncell_size_m = 200.0', {"a.txt": [SQUARE]}, "area.polygon"),
        ('polygon = "a.geojson"\ncell_size_m = 200.0\nkeep_out = [{ file = "a.geojson" }]',
         {"a.geojson": [SQUARE]}, "area.keep_out"),
        ('polygon = "a.geojson"\ncell_size_m = 200.0\nkeep_out = [{ ring = [[8.5, 47.4], '
         '[8.53, 47.4], [8.53, 47.402], [8.5, 47.402]] }]', {"a.geojson": [SQUARE]},
         "team.starts[0]"),
        ('polygon = "a.geojson"\ncell_size_m = 200.0\nkeep_out = [{ ring = [[8.5, 47.4], '
         '[8.53, 47.41], [8.53, 47.4], [8.5, 47.41]] }]', {"a.geojson": [SQUARE]},
         "area.keep_out[0].ring"),
        ('lx = 4\nly = 4\npoc = "neg.csv"', {}, "area.poc"),
        ('lx = 4\nly = 4\npoc = "zero.csv"', {}, "area.poc"),
        ('lx = 4\nly = 4\nkeep_out = [{ ring = [[8.5, 47.4], [8.6, 47.4], [8.6, 47.5]] }]', {},
         "area.keep_out"),
    ],
)
def test_bad_places_are_refused_in_one_line_naming_the_field(tmp_path, area, files, field):
    for name, rings in files.items():
        geojson(tmp_path, name, rings)
    np.savetxt(tmp_path / "neg.csv", -np.ones((4, 4)), delimiter=",")
    np.savetxt(tmp_path / "zero.csv", np.zeros((4, 4)), delimiter=",")
    with pytest.raises(InputError) as err:
        load_scenario(write_scenario(tmp_path, area))
    message = str(err.value)
    assert "\n" not in message and f" {field}" in message, message


def test_poc_weighting_needs_a_poc_map(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"strategy\.weight"):
        load_scenario(write_scenario(tmp_path, "lx = 4\nly = 4", 'weight = "poc"'))


def _write_poc_files(tmp: Path) -> None:
    """Write POC files of the wrong kind, each next to a valid area polygon ``a.geojson``."""
    geojson(tmp, "a.geojson", [SQUARE])
    geojson(tmp, "noprop.geojson", [SQUARE])
    geojson(tmp, "neg.geojson", [SQUARE], {"poc": -0.5})
    geojson(tmp, "zero.geojson", [SQUARE], {"poc": 0})
    geojson(tmp, "text.geojson", [SQUARE], {"poc": "high"})
    (tmp / "bad.geojson").write_text('{"type": "FeatureCollection", "features": [')
    (tmp / "list.json").write_text("[1, 2, 3]")
    (tmp / "words.csv").write_text("north,south\neast,west\n")
    (tmp / "empty.csv").write_text("")
    (tmp / "folder.csv").mkdir()
    np.save(tmp / "words.npy", np.array([["a", "b"], ["c", "d"]]))
    np.save(tmp / "cube.npy", np.ones((2, 2, 2)))


POLY = 'polygon = "a.geojson"\ncell_size_m = 200.0\n'


@pytest.mark.parametrize(
    ("area", "expected"),
    [
        ('lx = 2\nly = 2\npoc = "words.csv"', "expected a readable numeric table"),
        ('lx = 2\nly = 2\npoc = "empty.csv"', "expected shape (ly, lx) = (2, 2)"),
        ('lx = 2\nly = 2\npoc = "folder.csv"', "expected a regular file"),
        ('lx = 2\nly = 2\npoc = "words.npy"', "holds <U1 values; expected numbers"),
        ('lx = 2\nly = 2\npoc = "cube.npy"', "expected a 2-d table"),
        ('lx = 2\nly = 2\npoc = "noprop.geojson"', "expected a .csv/.npy table without"),
        (POLY + 'poc = "bad.geojson"', "expected a readable GeoJSON file"),
        (POLY + 'poc = "list.json"', 'expected a GeoJSON object with a "type"'),
        (POLY + 'poc = "noprop.geojson"', '(feature 0 has no "poc" property)'),
        (POLY + 'poc = "text.geojson"', "(feature 0 has poc = 'high')"),
        (POLY + 'poc = "neg.geojson"', "(feature 0 has poc = -0.5)"),
        (POLY + 'poc = "zero.geojson"', "expected a map with some probability > 0"),
    ],
)
def test_a_poc_file_of_the_wrong_kind_is_refused_in_one_line(
    tmp_path: Path, area: str, expected: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from bridge.cli.main import main

    _write_poc_files(tmp_path)
    path = write_scenario(tmp_path, area)
    with pytest.raises(InputError) as err:
        load_scenario(path)
    message = str(err.value)
    assert "\n" not in message and " area.poc = " in message and expected in message, message
    assert main(["validate", str(path)]) == 2  # exit 2, one line, nothing else (no warning)
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and " area.poc = " in lines[0], lines


def test_a_keep_out_over_a_layouts_starts_is_named(tmp_path: Path) -> None:
    geojson(tmp_path, "a.geojson", [SQUARE])
    south = '[[8.49, 47.399], [8.53, 47.399], [8.53, 47.4015], [8.49, 47.4015]]'
    path = write_scenario(tmp_path, POLY + f"keep_out = [{{ ring = {south} }}]",
                          team='count = 3\nlayout = "south-edge"')
    with pytest.raises(InputError) as err:
        load_scenario(path)
    message = str(err.value)
    assert "\n" not in message and " team.layout (south-edge)[0] = " in message, message
    assert "is blocked by area.keep_out" in message and "give team.starts" in message, message
