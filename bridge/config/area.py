"""The ``[area]`` section: searched cells or a place's polygon, keep-outs, margin, prior, POC.

With ``polygon`` the grid is laid over the place (:mod:`bridge.config.places`); the a priori
rectangles and mask and the POC map are checked against the area's shape here, and the files
they name are read by :mod:`bridge.config.tables`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import (
    Field,
    StrictFloat,
    StrictInt,
    StrictStr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from bridge.config.base import Coordinate, Number, PositiveInt, SectionModel
from bridge.config.errors import FieldProblem
from bridge.config.limits import MAX_FLYABLE_CELLS, MAX_MARGIN, MAX_SIDE
from bridge.config.places import PlacedGrid, placed_grid, rasterise_poc
from bridge.config.tables import read_mask, read_poc_table, resolve_file

PLACE_SUFFIXES = (".geojson", ".json", ".kml")
"""Suffixes of a polygon or keep-out file."""


class Rectangle(SectionModel):
    """An a priori rectangle of cells ``x_min..x_max`` by ``y_min..y_max`` (inclusive)."""

    x_min: Coordinate = Field(description="an integer cell column 0 <= x_min < area.lx")
    x_max: Coordinate = Field(description="an integer cell column x_min <= x_max < area.lx")
    y_min: Coordinate = Field(description="an integer cell row 0 <= y_min < area.ly")
    y_max: Coordinate = Field(description="an integer cell row y_min <= y_max < area.ly")
    value: StrictFloat | None = Field(
        default=None,
        description="a start uncertainty in [sensor.C, 1] (default sensor.C: of no interest)",
    )


class KeepOutSpec(SectionModel):
    """``[[area.keep_out]]``: a zone never entered, from a file or an inline lon/lat ring."""

    file: StrictStr | None = Field(
        default=None,
        description="a .geojson/.json/.kml file of polygons (relative to the scenario file)",
    )
    ring: tuple[tuple[Number, Number], ...] | None = Field(
        default=None, description="a ring of [lon, lat] points in degrees (RFC 7946 order)"
    )

    @field_validator("file")
    @classmethod
    def _resolve_file(cls, value: str | None, info: ValidationInfo) -> str | None:
        """Resolve the file against the scenario's folder; it must exist."""
        return None if value is None else resolve_file(value, info, PLACE_SUFFIXES)

    @model_validator(mode="after")
    def _one_source(self) -> KeepOutSpec:
        """Exactly one of ``file`` and ``ring``."""
        if (self.file is None) == (self.ring is None):
            raise FieldProblem("file/ring", "both" if self.file else "neither",
                               "exactly one of file and ring")
        return self

    @property
    def source(self) -> str | tuple[tuple[float, float], ...]:
        """The resolved file path, or the ring as float pairs."""
        if self.file is not None:
            return self.file
        return tuple((float(a), float(b)) for a, b in self.ring or ())


class AreaSpec(SectionModel):
    """``[area]``: the searched cells (or a polygon), keep-outs, the margin and the a priori map.

    With ``polygon`` the grid is laid over the place (:mod:`bridge.config.places`) and ``lx``,
    ``ly`` are derived from it (given ones must agree).
    """

    lx: PositiveInt = Field(
        le=MAX_SIDE, description=f"an integer number of cells 1..{MAX_SIDE} (east-west)"
    )
    ly: PositiveInt = Field(
        le=MAX_SIDE, description=f"an integer number of cells 1..{MAX_SIDE} (north-south)"
    )
    polygon: StrictStr | None = Field(
        default=None,
        description="a .geojson/.json (lon/lat, Polygon or MultiPolygon) or .kml file of the "
        "search area (relative to the scenario file)",
    )
    cell_size_m: Number | None = Field(
        default=None, gt=0, description="the side of a cell in m (> 0), required with polygon"
    )
    orientation: Literal["auto"] | Number = Field(
        default=0.0, description='"auto" (minimum-area rectangle) or the bearing in degrees of '
        "the grid's y axis clockwise from north, in [-90, 90]",
    )
    min_share: Number = Field(
        default=0.5, gt=0, le=1,
        description="the share in (0, 1] of a cell's area inside the polygon below which it is "
        "of no interest",
    )
    keep_out: tuple[KeepOutSpec, ...] = Field(
        default=(), description="a list of {file} or {ring = [[lon, lat], ...]} keep-out zones"
    )
    keep_out_buffer_m: Number = Field(
        default=0.0, ge=0, description="a distance in m >= 0 keep-outs are grown by before "
        "cells touching them are blocked",
    )
    poc: StrictStr | None = Field(
        default=None,
        description="a .csv/.npy table (ly, lx) of containment probabilities, first row "
        "northernmost, or a .geojson of polygons with a \"poc\" property (needs polygon)",
    )
    margin: StrictInt = Field(
        default=1, ge=0, le=MAX_MARGIN,
        description=f"an integer number of flyable margin cells 0..{MAX_MARGIN}",
    )
    prior: tuple[Rectangle, ...] = Field(
        default=(), max_length=10_000,
        description="a list of at most 10000 rectangles {x_min, x_max, y_min, y_max, value}",
    )
    prior_mask: StrictStr | None = Field(
        default=None,
        description=(
            "a path (relative to the scenario file) of a .csv or .npy 0/1 table of shape "
            "(ly, lx), first row northernmost, 1 = of no interest"
        ),
    )

    @model_validator(mode="before")
    @classmethod
    def _lay_polygon(cls, data: Any, info: ValidationInfo) -> Any:
        """With a polygon, lay the grid and derive ``lx``, ``ly`` (given ones must agree)."""
        if not isinstance(data, dict) or data.get("polygon") is None:
            return data
        if not isinstance(data["polygon"], str):
            return data  # the field check names it
        size = data.get("cell_size_m")
        if isinstance(size, bool) or not isinstance(size, int | float) or not size > 0:
            raise FieldProblem("cell_size_m", size, "the side of a cell in m (> 0) with polygon")
        orientation = data.get("orientation", 0.0)
        if orientation != "auto" and (
            isinstance(orientation, bool) or not isinstance(orientation, int | float)
            or not -90.0 <= orientation <= 90.0
        ):
            raise FieldProblem("orientation", orientation,
                               '"auto" or a bearing in degrees in [-90, 90]')
        polygon = resolve_file(data["polygon"], info, PLACE_SUFFIXES, "polygon")
        kos = []
        for k in data.get("keep_out") or ():
            try:
                kos.append(KeepOutSpec.model_validate(k, context=info.context).source)
            except ValidationError:
                return data  # the field check names the bad keep-out
        margin = data.get("margin", 1)
        buffer = data.get("keep_out_buffer_m", 0.0)
        if not isinstance(margin, int) or not isinstance(buffer, int | float):
            return data  # the field checks name them
        placed = placed_grid(polygon, float(size), orientation if orientation == "auto" else
                             float(orientation), int(margin), tuple(kos), float(buffer))
        out = dict(data, polygon=polygon)
        for key, value in (("lx", placed.lx), ("ly", placed.ly)):
            if key in data and data[key] != value:
                raise FieldProblem(key, data[key], f"{value} (derived from the polygon) or none")
            out[key] = value
        return out

    @field_validator("poc")
    @classmethod
    def _resolve_poc(cls, value: str | None, info: ValidationInfo) -> str | None:
        """Resolve the POC file against the scenario's folder; it must exist."""
        return None if value is None else resolve_file(
            value, info, (".csv", ".npy", ".geojson", ".json"))

    @property
    def placed(self) -> PlacedGrid | None:
        """The polygon's grid on the Earth (None for an ``lx x ly`` area)."""
        if self.polygon is None or self.cell_size_m is None:
            return None
        orientation = self.orientation if self.orientation == "auto" else float(self.orientation)
        return placed_grid(self.polygon, float(self.cell_size_m), orientation, self.margin,
                           tuple(k.source for k in self.keep_out), float(self.keep_out_buffer_m))

    @field_validator("prior_mask")
    @classmethod
    def _resolve_mask(cls, value: str | None, info: ValidationInfo) -> str | None:
        """Resolve the mask path against the scenario file's folder and check that it exists."""
        return None if value is None else resolve_file(value, info, (".csv", ".npy"))

    @model_validator(mode="after")
    def _check_prior(self) -> AreaSpec:
        """Check the area fits the cell bound, rectangles lie inside, the mask is its shape, 0/1."""
        cells = (self.lx + 2 * self.margin) * (self.ly + 2 * self.margin)
        if cells > MAX_FLYABLE_CELLS:
            raise FieldProblem(
                "lx", self.lx,
                f"an area of at most {MAX_FLYABLE_CELLS} cells with its margin, (lx + 2 margin) "
                f"x (ly + 2 margin); {self.lx} x {self.ly} with margin {self.margin} has {cells} "
                "(its viable set would take about 1.4 kB per cell)",
            )
        for i, r in enumerate(self.prior):
            if not (0 <= r.x_min <= r.x_max < self.lx and 0 <= r.y_min <= r.y_max < self.ly):
                raise FieldProblem(
                    f"prior[{i}]",
                    r.model_dump(exclude_none=True),
                    f"0 <= x_min <= x_max < {self.lx} and 0 <= y_min <= y_max < {self.ly} "
                    "(cells inside the area)",
                )
        self._check_mask()
        self._check_poc()
        return self

    def _check_mask(self) -> None:
        """Check the a priori mask is a 0/1 table of the area's shape (ly, lx)."""
        if self.prior_mask is None:
            return
        mask = read_mask(Path(self.prior_mask))
        if mask.shape != (self.ly, self.lx):
            raise FieldProblem(
                "prior_mask",
                f"table of shape {mask.shape}",
                f"shape (ly, lx) = {(self.ly, self.lx)}",
            )
        if not np.isin(mask, (0, 1)).all():
            raise FieldProblem(
                "prior_mask", "values other than 0/1", "a table of 0 and 1 only"
            )

    def _check_poc(self) -> None:
        """Place-only keys need a polygon; the POC map is the area's shape, >= 0, not all 0."""
        if self.polygon is None:
            for key in ("keep_out", "cell_size_m"):
                if getattr(self, key):
                    raise FieldProblem(key, "given", "area.polygon with it (a place)")
            if self.poc is not None and Path(self.poc).suffix.lower() in (".geojson", ".json"):
                raise FieldProblem("poc", self.poc, "a .csv/.npy table without area.polygon")
        if self.poc is None:
            return
        raw = self.poc_mass()
        if raw.shape != (self.lx, self.ly):
            raise FieldProblem("poc", f"table of shape {raw.shape[::-1]}",
                               f"shape (ly, lx) = {(self.ly, self.lx)}")
        if not np.isfinite(raw).all() or raw.min() < 0:
            raise FieldProblem("poc", self.poc, "probabilities >= 0 (none negative)")
        if raw.sum() <= 0:
            raise FieldProblem("poc", self.poc, "a map with some probability > 0 (not all 0)")

    def poc_mass(self) -> NDArray[np.float64]:
        """Read the POC file as an (lx, ly) mass per cell, not normalised."""
        if self.poc is None:
            raise ValueError("no POC map")
        path = Path(self.poc)
        placed = self.placed
        if path.suffix.lower() in (".geojson", ".json"):
            if placed is None:  # refused by validation
                raise FieldProblem("poc", self.poc, "area.polygon with a GeoJSON POC map")
            return rasterise_poc(path, placed)
        return read_poc_table(path)
