"""Search areas from real places: polygons read from GeoJSON or KML laid out as a cell grid.

Geometry is shapely's; lon/lat are converted to metres by :class:`flight.local_frame.LocalFrame`
(pymap3d ENU), the one place geodetic maths is written. **Why ENU and not UTM**: the flight
layer and JSBSim positions already live in ENU, a search area is at most tens of km across
(the tangent plane's horizontal error at 20 km from its origin is about 0.03 m, far below a
cell), and ENU has no zone edges to cross, where UTM would need one zone chosen and a second
projection kept consistent with the flight frame.

The grid (docs/model/places.md, "Laying a grid on a polygon"): the polygon is put in the ENU plane
at its centroid, rotated by ``rotation_deg`` (the bearing of the grid's ``+y`` axis, clockwise from
true north: ``orientation = "auto"`` takes the polygon's minimum-area rectangle), and covered by its
bounding rectangle in cells of ``cell_size_m``. Cell ``(0, 0)``'s outer corner is the grid's origin,
written to the run folder as ``origin_lat``/``origin_lon``; the grid is then laid again in the ENU
plane anchored at that corner, the frame the flight uses. A cell's *interest share* is the share of
its area inside the polygon; a cell is *blocked* when it shares area with a keep-out zone (grown by
``keep_out_buffer_m``), margin cells included.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely import affinity
from shapely.geometry import MultiPolygon, Polygon, shape

from bridge.config.errors import FieldProblem

MAX_CELLS = 250_000
"""Most cells (``lx * ly``) an area may have: the planner's tables grow with ``8 * cells``."""

GEO_SUFFIXES = (".geojson", ".json")
KML_SUFFIXES = (".kml",)

Ring = tuple[tuple[float, float], ...]
"""A closed or open ring of ``(lon, lat)`` degrees."""


@dataclass(frozen=True)
class PlacedGrid:
    """A polygon's cell grid on the Earth (m, degrees).

    ``origin_lat``/``origin_lon``: the outer corner of cell ``(0, 0)``, the ENU origin;
    ``rotation_deg``: bearing of the grid's ``+y`` axis clockwise from true north;
    ``share``: (lx, ly) share of each searched cell's area inside the polygon; ``blocked``:
    flyable-frame cells sharing area with a keep-out; ``area_ll``/``keep_outs_ll``: the
    polygons in lon/lat, for exports.
    """

    lx: int
    ly: int
    cell_size_m: float
    margin: int
    origin_lat: float
    origin_lon: float
    rotation_deg: float
    share: NDArray[np.float64]
    blocked: tuple[tuple[int, int], ...]
    area_ll: Polygon | MultiPolygon
    keep_outs_ll: tuple[Polygon | MultiPolygon, ...]

    def to_grid(self, geom: Any) -> Any:
        """Geometry in lon/lat -> grid metres (``x`` along cells' x, origin at cell (0, 0))."""
        return to_grid(geom, self.origin_lat, self.origin_lon, self.rotation_deg)

    def wasted_cells(self, min_share: float) -> int:
        """Count searched cells of no interest: share inside the polygon below ``min_share``."""
        return int(np.count_nonzero(self.share < min_share))


def to_grid(geom: Any, lat0: float, lon0: float, rotation_deg: float) -> Any:
    """Lon/lat geometry -> ENU at ``(lat0, lon0)`` -> rotated into grid axes (m)."""
    from flight.local_frame import LocalFrame

    frame = LocalFrame(lat0, lon0, 0.0)

    def enu(coords: NDArray[np.float64]) -> NDArray[np.float64]:
        e, n, _ = frame.to_enu(coords[:, 1], coords[:, 0], np.zeros(len(coords)))
        return np.column_stack([e, n])

    return affinity.rotate(shapely.transform(geom, enu), rotation_deg, origin=(0.0, 0.0))


def from_grid(geom: Any, lat0: float, lon0: float, rotation_deg: float) -> Any:
    """Inverse of :func:`to_grid`: grid metres -> lon/lat geometry."""
    from flight.local_frame import LocalFrame

    frame = LocalFrame(lat0, lon0, 0.0)

    def geo(coords: NDArray[np.float64]) -> NDArray[np.float64]:
        lat, lon, _ = frame.to_geodetic(coords[:, 0], coords[:, 1], np.zeros(len(coords)))
        return np.column_stack([lon, lat])

    return shapely.transform(affinity.rotate(geom, -rotation_deg, origin=(0.0, 0.0)), geo)


# ----- reading polygons ------------------------------------------------------------------


def read_polygon(path: Path, field: str) -> Polygon | MultiPolygon:
    """Union of the (Multi)Polygons of a GeoJSON (RFC 7946, lon/lat) or KML file, validated."""
    suffix = path.suffix.lower()
    if suffix in GEO_SUFFIXES:
        geoms = [g for g, _ in geojson_features(path, field)]
    elif suffix in KML_SUFFIXES:
        geoms = kml_polygons(path, field)
    else:
        raise FieldProblem(field, str(path), "a .geojson, .json or .kml file")
    polys = [g for g in geoms if isinstance(g, Polygon | MultiPolygon)]
    if not polys:
        raise FieldProblem(field, str(path), "a file holding at least one Polygon or MultiPolygon")
    for g in polys:
        check_valid(g, field, str(path))
    return as_polygonal(shapely.union_all(polys), field, str(path))


def geojson_features(path: Path, field: str) -> list[tuple[Any, dict[str, Any]]]:
    """Geometries (2-d) and properties of a GeoJSON FeatureCollection, Feature or geometry."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise FieldProblem(field, str(path), f"a readable GeoJSON file ({err})") from None
    except RecursionError:
        raise FieldProblem(field, str(path), "a readable GeoJSON file (nested too deep to "
                           "read)") from None
    if not isinstance(data, dict) or "type" not in data:
        raise FieldProblem(field, str(path), "a GeoJSON object with a \"type\"")
    if data["type"] == "FeatureCollection":
        feats = data.get("features") or []
    elif data["type"] == "Feature":
        feats = [data]
    else:
        feats = [{"type": "Feature", "geometry": data, "properties": {}}]
    out = []
    for k, f in enumerate(feats):
        try:
            with warnings.catch_warnings():  # NaN coordinates: refused by check_valid, quietly
                warnings.simplefilter("ignore", RuntimeWarning)
                geom = shapely.force_2d(shape(f["geometry"]))
        except (KeyError, TypeError, ValueError, AttributeError, RecursionError,
                shapely.errors.GEOSException):
            raise FieldProblem(
                field, f"{path} feature {k}", "features with a GeoJSON geometry"
            ) from None
        out.append((geom, dict(f.get("properties") or {})))
    return out


def kml_polygons(path: Path, field: str) -> list[Any]:
    """Every Placemark geometry of a KML file (fastkml), as 2-d shapely geometries."""
    from fastkml import kml

    with _logged("fastkml") as logged:
        try:
            doc = kml.KML.parse(str(path))
        except Exception as err:  # fastkml/lxml raise many kinds for a malformed file
            why = logged[0] if logged else str(err)
            raise FieldProblem(field, str(path), f"a readable KML file ({why})") from None

    def walk(node: Any) -> list[Any]:
        found = []
        for feature in getattr(node, "features", None) or []:
            geom = getattr(feature, "geometry", None)
            if geom is not None:
                found.append(shapely.force_2d(shape(geom.__geo_interface__)))
            found += walk(feature)
        return found

    with warnings.catch_warnings():  # NaN coordinates: refused by check_valid, quietly
        warnings.simplefilter("ignore", RuntimeWarning)
        return walk(doc)


@contextlib.contextmanager
def _logged(name: str) -> Iterator[list[str]]:
    """Collect logger ``name``'s messages in the block instead of printing them on stderr.

    fastkml logs a schema validation error (with the whole XML) before it raises; the refusal
    names the first message in its one line instead.
    """
    logger = logging.getLogger(name)
    messages: list[str] = []

    class Collect(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            args = record.args  # a validation error is the first (the XML is the second)
            text = str(args[0]) if isinstance(args, tuple) and args else record.getMessage()
            messages.append(" ".join(text.split())[:200])

    handler, propagate = Collect(), logger.propagate
    logger.addHandler(handler)
    logger.propagate = False
    try:
        yield messages
    finally:
        logger.removeHandler(handler)
        logger.propagate = propagate


def ring_polygon(ring: Sequence[Sequence[float]], field: str) -> Polygon:
    """Make a validated polygon of an inline ring of ``[lon, lat]`` pairs."""
    if len(ring) < 3:
        raise FieldProblem(field, list(map(list, ring)), "a ring of at least 3 [lon, lat] points")
    for lon, lat in ring:
        if not (-180.0 <= lon <= 180.0 and -90.0 < lat < 90.0):
            raise FieldProblem(field, [lon, lat], "[lon, lat] in degrees, lon first (RFC 7946)")
    poly = Polygon([(float(a), float(b)) for a, b in ring])
    check_valid(poly, field, "ring")
    return poly


def check_valid(geom: Any, field: str, what: str) -> None:
    """Refuse invalid polygons (self-intersecting, empty) and coordinates that are not lon/lat."""
    if geom.is_empty or geom.area <= 0.0:
        raise FieldProblem(field, what, "a polygon with a positive area")
    if not geom.is_valid:
        raise FieldProblem(
            field, what, f"a valid polygon (not self-intersecting): {shapely.is_valid_reason(geom)}"
        )
    x0, y0, x1, y1 = geom.bounds
    if not (-180.0 <= x0 <= x1 <= 180.0 and -90.0 < y0 <= y1 < 90.0):
        raise FieldProblem(field, what, "lon/lat coordinates in degrees (RFC 7946)")


def as_polygonal(geom: Any, field: str, what: str) -> Polygon | MultiPolygon:
    """Keep the polygonal part of a union (lines and points of a collection dropped)."""
    if isinstance(geom, Polygon | MultiPolygon):
        return geom
    parts = [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon | MultiPolygon)]
    if not parts:
        raise FieldProblem(field, what, "polygons with a positive area")
    return as_polygonal(shapely.union_all(parts), field, what)


# ----- laying the grid ---------------------------------------------------------------------


def auto_rotation(geom_enu: Any) -> float:
    """Bearing (deg, in (-45, 45]) of the minimum-area rectangle's sides, clockwise from north."""
    rect = shapely.minimum_rotated_rectangle(geom_enu)
    (x0, y0), (x1, y1) = list(rect.exterior.coords)[:2]
    bearing = math.degrees(math.atan2(x1 - x0, y1 - y0)) % 90.0
    return bearing - 90.0 if bearing > 45.0 else bearing


def cell_boxes(x0: int, x1: int, y0: int, y1: int, s: float) -> tuple[Any, NDArray[np.int64],
                                                                        NDArray[np.int64]]:
    """Square boxes of cells ``x0 <= x < x1``, ``y0 <= y < y1`` (grid m) and their indices."""
    mx, my = np.meshgrid(np.arange(x0, x1), np.arange(y0, y1), indexing="ij")
    gx, gy = mx.ravel(), my.ravel()
    return shapely.box(gx * s, gy * s, (gx + 1) * s, (gy + 1) * s), gx, gy


def overlap_share(geom: Any, boxes: Any, s: float) -> NDArray[np.float64]:
    """Share of each box's area (``s**2``) inside ``geom``."""
    shapely.prepare(geom)
    hit = shapely.intersects(geom, boxes)
    share = np.zeros(len(boxes), dtype=np.float64)
    share[hit] = shapely.area(shapely.intersection(boxes[hit], geom)) / (s * s)
    return share


def lay_grid(
    area_ll: Polygon | MultiPolygon,
    cell_size_m: float,
    orientation: float | str,
    margin: int,
    keep_outs_ll: tuple[Polygon | MultiPolygon, ...] = (),
    keep_out_buffer_m: float = 0.0,
) -> PlacedGrid:
    """Lay the cell grid over ``area_ll`` (see the module docstring); refuse too many cells."""
    c = area_ll.centroid
    plane = to_grid(area_ll, c.y, c.x, 0.0)
    rotation = auto_rotation(plane) if orientation == "auto" else float(orientation)
    g = affinity.rotate(plane, rotation, origin=(0.0, 0.0))
    s = float(cell_size_m)
    minx, miny, maxx, maxy = g.bounds
    lx = max(1, math.ceil((maxx - minx) / s - 1e-9))
    ly = max(1, math.ceil((maxy - miny) / s - 1e-9))
    if lx * ly > MAX_CELLS:
        raise FieldProblem(
            "cell_size_m", cell_size_m,
            f"a cell size giving at most {MAX_CELLS} cells; this one gives {lx} x {ly} = "
            f"{lx * ly} (try {math.ceil(s * math.sqrt(lx * ly / MAX_CELLS))} m or more)",
        )
    corner = from_grid(shapely.Point(minx, miny), c.y, c.x, rotation)
    lat0, lon0 = corner.y, corner.x
    area_g = to_grid(area_ll, lat0, lon0, rotation)
    boxes, _, _ = cell_boxes(0, lx, 0, ly, s)
    share = overlap_share(area_g, boxes, s).reshape(lx, ly)
    blocked: tuple[tuple[int, int], ...] = ()
    if keep_outs_ll:
        ko = shapely.union_all([to_grid(k, lat0, lon0, rotation) for k in keep_outs_ll])
        if keep_out_buffer_m > 0.0:
            ko = ko.buffer(keep_out_buffer_m)
        m = margin
        fboxes, fx, fy = cell_boxes(-m, lx + m, -m, ly + m, s)
        hit = overlap_share(ko, fboxes, s) > 1e-9
        blocked = tuple((int(a), int(b)) for a, b in zip(fx[hit], fy[hit], strict=True))
    return PlacedGrid(lx, ly, s, margin, lat0, lon0, rotation, share, blocked, area_ll,
                      keep_outs_ll)


@lru_cache(maxsize=32)
def placed_grid(
    polygon: str,
    cell_size_m: float,
    orientation: float | str,
    margin: int,
    keep_outs: tuple[str | Ring, ...],
    keep_out_buffer_m: float,
) -> PlacedGrid:
    """Lay the grid of a scenario's ``[area]`` (cached: a scenario is validated more than once).

    ``keep_outs``: resolved file paths or inline ``(lon, lat)`` rings, in scenario order.
    """
    area_ll = read_polygon(Path(polygon), "polygon")
    kos = tuple(
        read_polygon(Path(k), f"keep_out[{i}].file") if isinstance(k, str)
        else ring_polygon(k, f"keep_out[{i}].ring")
        for i, k in enumerate(keep_outs)
    )
    return lay_grid(area_ll, cell_size_m, orientation, margin, kos, keep_out_buffer_m)


def rasterise_poc(path: Path, grid: PlacedGrid) -> NDArray[np.float64]:
    """GeoJSON polygons with a ``poc`` property -> (lx, ly) mass per cell (not normalised).

    Each polygon's ``poc`` is spread over its area: a cell gets ``poc * (share of the polygon's
    area inside the cell)``; mass outside the grid is dropped.
    """
    feats = geojson_features(path, "poc")
    boxes, _, _ = cell_boxes(0, grid.lx, 0, grid.ly, grid.cell_size_m)
    out = np.zeros(grid.lx * grid.ly, dtype=np.float64)
    used = 0
    for k, (geom, props) in enumerate(feats):
        if not isinstance(geom, Polygon | MultiPolygon):
            continue
        value = props.get("poc")
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
                value) or value < 0:
            has = "no \"poc\" property" if value is None else f"poc = {value!r}"
            raise FieldProblem("poc", str(path), "a number >= 0 in every polygon's \"poc\" "
                               f"property (feature {k} has {has})")
        check_valid(geom, "poc", f"{path} feature {k}")
        g = grid.to_grid(geom)
        out += value * overlap_share(g, boxes, grid.cell_size_m) * (
            grid.cell_size_m**2 / g.area)
        used += 1
    if not used:
        raise FieldProblem("poc", str(path), "a GeoJSON file of polygons with a \"poc\" property")
    return out.reshape(grid.lx, grid.ly)
