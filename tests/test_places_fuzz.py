"""Fuzz the area files: malformed GeoJSON and KML polygons, keep-outs and POC maps.

Hypothesis writes area files a user's GIS tool, a hand edit or a bad download might give:
coordinates out of range, NaN, inf, strings, too few points, rings that cross, deep nesting,
truncated text, wrong geometry types, junk inside valid KML. Each is read as the scenario's
``area.polygon``, a ``keep_out`` file or the ``poc`` map through the command line. The
contract: exit 0, or 2 with one ``error:`` line naming the area field; nothing else on stderr
(no library's log or warning), never a traceback, in time.
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil
import tempfile
from collections import Counter
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bridge.cli.main import main

CASES = 150
"""Files generated per run."""

SQUARE = [[8.50, 47.40], [8.52, 47.40], [8.52, 47.41], [8.50, 47.41], [8.50, 47.40]]
NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([0.0, -180.0, 180.0, 90.0, -90.0, 1e308, -1e308, 8.51, 47.405]),
    st.integers(-10**20, 10**20),
)
JUNK = st.one_of(st.none(), st.booleans(), st.text(max_size=5), NUMBERS,
                 st.lists(st.integers(), max_size=3), st.dictionaries(st.text(max_size=3),
                                                                      st.integers(), max_size=2))
KML = """<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2"><Document><Placemark><name>area</name>
<Polygon><outerBoundaryIs><LinearRing><coordinates>{coords}</coordinates></LinearRing>
</outerBoundaryIs></Polygon></Placemark></Document></kml>
"""
SCENARIO = """name = "fuzz"
seed = 1
steps = 2
[area]
{area}
[sensor]
eta = 0.5
C = 0.02
[team]
starts = [{{ x = 0, y = 0, heading = "N" }}]
[strategy]
kind = "greedy"
"""


@st.composite
def points(draw: st.DrawFn) -> list[Any]:
    """Draw a ring: the square with some points replaced, dropped, repeated or made junk."""
    ring: list[Any] = [list(p) for p in SQUARE]
    for _ in range(draw(st.integers(0, 3))):
        k = draw(st.integers(0, len(ring) - 1)) if ring else 0
        op = draw(st.sampled_from(["number", "junk", "drop", "swap", "dim", "scale"]))
        if not ring:
            break
        if op in ("number", "dim") and not isinstance(ring[k], list):
            op = "junk"
        if op == "number":
            ring[k][draw(st.integers(0, 1))] = draw(NUMBERS)
        elif op == "junk":
            ring[k] = draw(JUNK)
        elif op == "drop":
            del ring[k]
        elif op == "swap":
            ring[k], ring[-1 - k] = ring[-1 - k], ring[k]
        elif op == "dim":
            ring[k] = [*ring[k], draw(NUMBERS)] if draw(st.booleans()) else ring[k][:1]
        elif isinstance(ring[k], list):
            ring = [[c * draw(st.sampled_from([0.0, 1e-9, 10.0, -1.0])) if isinstance(c, float)
                     else c for c in p] if isinstance(p, list) else p for p in ring]
    return ring


@st.composite
def geojson_text(draw: st.DrawFn) -> str:
    """Draw a GeoJSON document built around the (mutated) ring, or broken as text."""
    rings: Any = [draw(points())]
    if draw(st.booleans()):
        rings.append(draw(points()))  # a hole, perhaps outside or crossing
    kind = draw(st.sampled_from(["Polygon", "MultiPolygon", "Point", "LineString", "junk"]))
    coords = [rings] if kind == "MultiPolygon" else rings
    geometry: Any = {"type": kind, "coordinates": coords} if kind != "junk" else draw(JUNK)
    props = {"poc": draw(st.one_of(NUMBERS, JUNK))}
    shape = draw(st.sampled_from(["collection", "feature", "geometry", "list", "deep"]))
    if shape == "collection":
        doc: Any = {"type": "FeatureCollection",
                    "features": [{"type": "Feature", "geometry": geometry, "properties": props}]}
    elif shape == "feature":
        doc = {"type": "Feature", "geometry": geometry, "properties": draw(JUNK)}
    elif shape == "geometry":
        doc = geometry
    elif shape == "list":
        doc = [geometry]
    else:
        depth = draw(st.sampled_from([50, 5000, 200_000]))
        return '{"type": "Polygon", "coordinates": ' + "[" * depth + "]" * depth + "}"
    text = json.dumps(doc, allow_nan=True)
    if draw(st.integers(0, 5)) == 0:
        text = text[: draw(st.integers(0, len(text)))]  # truncated
    return text


@st.composite
def kml_text(draw: st.DrawFn) -> str:
    """Draw a KML document around the (mutated) ring, perhaps with junk inside or cut short."""
    ring = draw(points())
    coords = " ".join(",".join(str(c) for c in p) if isinstance(p, list) else str(p)
                      for p in ring)
    text = KML.format(coords=coords)
    op = draw(st.sampled_from(["none", "none", "cut", "junk", "namespace", "entity"]))
    if op == "cut":
        text = text[: draw(st.integers(0, len(text)))]
    elif op == "junk":
        at = draw(st.integers(0, len(text)))
        text = text[:at] + draw(st.text(alphabet="<>&;/\"' abc=", max_size=12)) + text[at:]
    elif op == "namespace":
        text = text.replace(' xmlns="http://www.opengis.net/kml/2.2"', "")
    elif op == "entity":
        text = text.replace("<?xml version=\"1.0\" encoding=\"UTF-8\"?>",
                            '<?xml version="1.0"?><!DOCTYPE kml [<!ENTITY a "aaaaaaaaaa">'
                            '<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">'
                            '<!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;">]>'
                            ).replace("<name>area</name>", "<name>&c;&c;&c;</name>")
    return text


def test_malformed_area_files_are_refused_in_one_line(tmp_path: Path) -> None:
    figures: Counter[str] = Counter()
    good = tmp_path / "good.geojson"
    good.write_text(json.dumps({"type": "Polygon", "coordinates": [SQUARE]}))

    @settings(max_examples=CASES, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(text=st.one_of(geojson_text(), kml_text()), role=st.sampled_from(
        ["polygon", "polygon", "keep_out", "poc"]))
    def one(text: str, role: str) -> None:
        work = Path(tempfile.mkdtemp(dir=tmp_path))
        name = "area.kml" if text.lstrip().startswith("<") else "area.geojson"
        (work / name).write_text(text, encoding="utf-8")
        area = {"polygon": f'polygon = "{name}"',
                "keep_out": f'polygon = "{good}"\nkeep_out = [{{ file = "{name}" }}]',
                "poc": f'polygon = "{good}"\npoc = "{name}"'}[role]
        path = work / "s.toml"
        path.write_text(SCENARIO.format(area=area + "\ncell_size_m = 200.0\nmargin = 1"))
        err = io.StringIO()
        try:
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
                status = main(["run", str(path), "--quiet", "--no-plots", "--out",
                               str(work / "out")])
        finally:
            shutil.rmtree(work, ignore_errors=True)
        lines = err.getvalue().strip().splitlines()
        figures[f"{role} exit {status}"] += 1
        assert status in (0, 2), (status, err.getvalue(), text[:300])
        if status == 2:
            assert len(lines) == 1 and lines[0].startswith("error: "), (err.getvalue(), text[:300])
            assert " area." in lines[0] or " team.starts" in lines[0], lines[0]
        assert "Traceback" not in err.getvalue() and "Warning" not in err.getvalue()

    one()
    print("\nplace fuzz figures:", dict(figures))
    assert sum(figures.values()) >= 100
    assert any(k.endswith("exit 2") for k in figures) and any(k.endswith("exit 0") for k in figures)
