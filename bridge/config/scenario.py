"""Scenario files: the validated, frozen schema of a grid search, parsed once from TOML.

A scenario file is TOML (or the JSON a run folder writes as ``scenario.resolved.json``) with
top-level ``name``, ``description``, ``seed``, ``steps`` and the sections ``[area]``,
``[sensor]``, ``[team]``, ``[strategy]``, ``[[losses]]``, ``[targets]``, ``[flight]``,
``[learning]`` and ``[communication]``. Every key is checked when the file is read; a bad
file raises :class:`ScenarioError` whose message is one line naming the field path, the
value given and what is accepted. What follows from the file alone is a property of the
validated model: the planner's ``Area`` (:attr:`Scenario.grid`), the start states, the a priori
map, the POC map, the first moves and the loss schedule. The search itself (team, strategy,
estimator, losses, targets, the Sec. 8 protocol) is built from it by :mod:`bridge.build`.

Conventions (docs/model/world.md): cells ``(x, y)``, ``x`` east in ``0..lx-1``, ``y`` north in
``0..ly-1``; headings ``0..7`` (or names ``N, NE, E, SE, S, SW, W, NW``) clockwise from north;
moves ``l``, ``f``, ``r``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from functools import cached_property
from pathlib import Path
from types import UnionType
from typing import Annotated, Any, Literal, Self, Union, get_args, get_origin

import numpy as np
from numpy.typing import NDArray
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictFloat,
    StrictInt,
    StrictStr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic.fields import FieldInfo

from bridge.config.errors import (
    FieldProblem,
    ScenarioError,
    VehicleEvent,
    check_vehicle_events,
    show,
)
from bridge.config.files import check_regular, one_line, read_document, shorten
from bridge.config.flight import MAX_ALTITUDE_M, FlightSpec, Number
from bridge.config.limits import (
    AIRSPEED_GUESS_MPS,
    MAX_DAMPING,
    MAX_DEPTH,
    MAX_FLYABLE_CELLS,
    MAX_HIDDEN,
    MAX_LM_ITERATIONS,
    MAX_MARGIN,
    MAX_MASK_BYTES,
    MAX_SEED,
    MAX_SIDE,
    MAX_STEPS,
    MAX_TEAM,
    MAX_WINDOW,
    MEMORY_BUDGET_BYTES,
    MIN_THRESHOLD,
    OPS_PER_SECOND,
    WORK_BUDGET,
    RunSize,
    footprint_cells,
    run_cost,
    show_bytes,
)
from bridge.config.places import PlacedGrid, placed_grid, rasterise_poc
from bridge.config.sweep_width import (
    MAX_FOV_DEG,
    MAX_SWEEP_WIDTH_M,
    EtaSource,
    camera_layers,
    camera_width,
    eta_of_sweep,
)
from planner.communication import CommunicationSettings, GroundStation
from planner.estimators import LearningMode
from planner.headings import HEADING_NAMES, MOVE_INDEX, MOVE_NAMES, MoveName
from planner.layouts import south_edge_layout
from planner.strategies import TieBreak
from planner.targets import DEFAULT_CONFIRM_BELIEF
from planner.team import make_team
from planner.uncertainty import initial_map, normalise_poc
from planner.viability import Area

StrategyKind = Literal[
    "greedy", "cooperative", "random", "lawnmower", "claims", "sequential", "plugin"
]
STRATEGY_KINDS: tuple[StrategyKind, ...] = get_args(StrategyKind)
"""Values accepted by ``strategy.kind``: the paper's two, the baselines, the claims look-ahead
(``planner.claims``), its centralised sequential reference, and a plug-in (``strategy.plugin``)."""

LookaheadKind = Literal["claims", "sequential"]
LOOKAHEAD_KINDS: tuple[LookaheadKind, ...] = get_args(LookaheadKind)
"""Kinds that take ``strategy.depth`` (moves scored ahead)."""

EstimatorKind = Literal["alone", "uniform", "learned"]
ESTIMATOR_KINDS: tuple[EstimatorKind, ...] = get_args(EstimatorKind)
"""Values accepted by ``strategy.estimator`` (used by ``kind = "cooperative"`` only)."""

LayoutName = Literal["south-edge"]
_Cells = NDArray[np.int64]
LAYOUTS: dict[LayoutName, Callable[[Area, int], tuple[_Cells, _Cells, _Cells]]] = {
    "south-edge": south_edge_layout
}
"""Values accepted by ``team.layout``, each ``(area, n) -> (x, y, o)``: ``south-edge`` spreads
the vehicles evenly along the southern row (``y = 0``) heading north (the paper's Figs. 8-9).
Its keys are checked against :data:`LayoutName` by mypy and by ``tests/test_scenario.py``."""


class _Model(BaseModel):
    """Base of every section: unknown keys, inf and nan refused, values frozen once validated."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


PositiveInt = Annotated[StrictInt, Field(ge=1)]
Coordinate = Annotated[StrictInt, Field(ge=-MAX_SIDE, le=MAX_SIDE)]
"""A cell coordinate, bounded so numpy's int64 holds it (the area check says the rest)."""


class Rectangle(_Model):
    """An a priori rectangle of cells ``x_min..x_max`` by ``y_min..y_max`` (inclusive)."""

    x_min: Coordinate = Field(description="an integer cell column 0 <= x_min < area.lx")
    x_max: Coordinate = Field(description="an integer cell column x_min <= x_max < area.lx")
    y_min: Coordinate = Field(description="an integer cell row 0 <= y_min < area.ly")
    y_max: Coordinate = Field(description="an integer cell row y_min <= y_max < area.ly")
    value: StrictFloat | None = Field(
        default=None,
        description="a start uncertainty in [sensor.C, 1] (default sensor.C: of no interest)",
    )


class KeepOutSpec(_Model):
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
        return None if value is None else resolve_file(value, info, (".geojson", ".json", ".kml"))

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


def resolve_file(
    value: str, info: ValidationInfo, suffixes: tuple[str, ...], field: str = ""
) -> str:
    """Resolve a path against the scenario file's folder; it must exist and have a suffix given.

    ``field``: the key named in errors, when raised above the field itself.
    """
    base = Path((info.context or {}).get("base_dir", "."))
    path = (base / value).resolve()
    if not path.exists():
        raise FieldProblem(field, value, f"an existing file (looked for {path})")
    check_regular(path, MAX_MASK_BYTES, lambda accepted: FieldProblem(field, value, accepted))
    if path.suffix.lower() not in suffixes:
        raise FieldProblem(field, value, "a file ending in " + " or ".join(suffixes))
    return str(path)


class AreaSpec(_Model):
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
        polygon = resolve_file(data["polygon"], info, (".geojson", ".json", ".kml"), "polygon")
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
        if value is None:
            return None
        base = Path((info.context or {}).get("base_dir", "."))
        path = (base / value).resolve()
        if not path.exists():
            raise FieldProblem("", value, f"an existing file (looked for {path})")
        check_regular(path, MAX_MASK_BYTES, lambda accepted: FieldProblem("", value, accepted))
        if path.suffix.lower() not in (".csv", ".npy"):
            raise FieldProblem("", value, "a file ending in .csv or .npy")
        return str(path)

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
        if self.prior_mask is not None:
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
        if self.polygon is None:
            for key in ("keep_out", "cell_size_m"):
                if getattr(self, key):
                    raise FieldProblem(key, "given", "area.polygon with it (a place)")
            if self.poc is not None and Path(self.poc).suffix.lower() in (".geojson", ".json"):
                raise FieldProblem("poc", self.poc, "a .csv/.npy table without area.polygon")
        if self.poc is not None:
            raw = self.poc_mass()
            if raw.shape != (self.lx, self.ly):
                raise FieldProblem("poc", f"table of shape {raw.shape[::-1]}",
                                   f"shape (ly, lx) = {(self.ly, self.lx)}")
            if not np.isfinite(raw).all() or raw.min() < 0:
                raise FieldProblem("poc", self.poc, "probabilities >= 0 (none negative)")
            if raw.sum() <= 0:
                raise FieldProblem("poc", self.poc, "a map with some probability > 0 (not all 0)")
        return self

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
        try:
            if path.suffix.lower() == ".npy":
                table = np.asarray(_read_npy(path), dtype=np.float64)
            else:
                with warnings.catch_warnings():  # an empty file warns, then fails the shape check
                    warnings.simplefilter("ignore")
                    table = np.loadtxt(path, delimiter=",", ndmin=2, dtype=np.float64)
        except (OSError, ValueError, EOFError) as err:
            raise FieldProblem("poc", str(path),
                               f"a readable numeric table ({one_line(err)})") from None
        if table.ndim != 2:
            raise FieldProblem("poc", f"a {table.ndim}-d array", "a 2-d table of shape (ly, lx)")
        return np.asarray(table[::-1, :].T, dtype=np.float64)


class SensorSpec(_Model):
    """``[sensor]``: the miss probability per scan (or what gives it in metres) and the threshold.

    Exactly one of ``eta``, ``sweep_width_m`` and ``fov_deg``; the last two give ``eta``
    (:mod:`bridge.config.sweep_width`), filled in by :meth:`Scenario._eta_from_metres`.
    """

    eta: StrictFloat = Field(gt=0, le=1, description="a number in (0, 1] (z <- eta**m z, Eq. 2)")
    sweep_width_m: Number | None = Field(
        default=None, gt=0, le=MAX_SWEEP_WIDTH_M,
        description=f"a sweep width W in m in (0, {MAX_SWEEP_WIDTH_M:.0f}] (eta = exp(-W / s) "
        "over a cell of side s)",
    )
    fov_deg: Number | None = Field(
        default=None, gt=0, le=MAX_FOV_DEG,
        description=f"a downward camera's full field of view in degrees in (0, {MAX_FOV_DEG:g}] "
        "(W = 2 h tan(fov / 2) at each layer's height h; needs [flight])",
    )
    C: StrictFloat = Field(
        ge=MIN_THRESHOLD, lt=1,
        description=f"a number in [{MIN_THRESHOLD:g}, 1) (fully searched when z <= C)",
    )


class StartState(_Model):
    """One vehicle's start cell and heading."""

    x: Coordinate = Field(description="an integer cell column inside the area")
    y: Coordinate = Field(description="an integer cell row inside the area")
    heading: StrictInt = Field(
        ge=0, le=7, description="a heading 0..7 or one of N, NE, E, SE, S, SW, W, NW"
    )

    @field_validator("heading", mode="before")
    @classmethod
    def _heading_name(cls, value: Any) -> Any:
        """Accept heading names (``"N"`` ... ``"NW"``) as well as indices."""
        if isinstance(value, str) and value.upper() in HEADING_NAMES:
            return HEADING_NAMES.index(value.upper())
        return value


class TeamSpec(_Model):
    """``[team]``: vehicle count and start states (a named layout or explicit ``starts``)."""

    count: PositiveInt | None = Field(
        default=None, le=MAX_TEAM,
        description=f"an integer number of vehicles 1..{MAX_TEAM} (required with layout)",
    )
    layout: LayoutName | None = Field(
        default=None, description="one of: " + ", ".join(f'"{n}"' for n in LAYOUTS)
    )
    starts: tuple[StartState, ...] | None = Field(
        default=None, max_length=MAX_TEAM,
        description=f"a list of {{x, y, heading}}, one per vehicle (at most {MAX_TEAM})",
    )
    first_move: MoveName = Field(
        default="f",
        description="one of " + ", ".join(f'"{m}"' for m in MOVE_NAMES)
        + " (every vehicle's move from step 0 to 1)",
    )

    @model_validator(mode="after")
    def _layout_or_starts(self) -> TeamSpec:
        """Exactly one of ``layout`` and ``starts``; ``count`` agrees with ``starts``."""
        if (self.layout is None) == (self.starts is None):
            raise FieldProblem(
                "layout/starts",
                "both" if self.layout is not None else "neither",
                "exactly one of team.layout and team.starts",
            )
        if self.layout is not None and self.count is None:
            raise FieldProblem(
                "count", None, f"an integer number of vehicles 1..{MAX_TEAM} with a layout"
            )
        if self.starts is not None:
            if len(self.starts) == 0:
                raise FieldProblem("starts", [], "at least one start state")
            if self.count is not None and self.count != len(self.starts):
                raise FieldProblem(
                    "count",
                    self.count,
                    f"the number of starts given ({len(self.starts)}) or no count",
                )
        return self

    @property
    def n_vehicles(self) -> int:
        """Number of vehicles in the team."""
        if self.starts is not None:
            return len(self.starts)
        if self.count is None:  # excluded by validation
            raise ScenarioError("team.count: missing")
        return self.count


class StrategySpec(_Model):
    """``[strategy]``: how each vehicle picks its next move."""

    kind: StrategyKind = Field(
        description="one of: " + ", ".join(f'"{k}"' for k in STRATEGY_KINDS)
    )
    estimator: EstimatorKind | None = Field(
        default=None,
        description='one of "alone" (nu2 = 1), "uniform" (competitors pick uniformly), '
        '"learned" (CL/DL/OCL networks, needs [learning]); cooperative only, default "uniform"',
    )
    tie_break: TieBreak = Field(
        default="random", description='one of "random" (seeded) or "first" (fixed order l, f, r)'
    )
    plan_ahead: StrictInt = Field(
        default=1, ge=1, le=4, description="an integer q in 1..4 (steps decided ahead)"
    )
    depth: StrictInt | None = Field(
        default=None, ge=1, le=6,
        description='an integer 1..6 (moves scored ahead; kind "claims" or "sequential", '
        "default 3)",
    )
    plugin: StrictStr | None = Field(
        default=None, pattern=r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$",
        description='"package.module:Factory" (kind = "plugin"): a factory called as '
        "Factory(setup, **strategy.settings) returning a planner Strategy",
    )
    settings: dict[str, Any] = Field(
        default_factory=dict, description="a table of the plug-in's own settings (kind = plugin)"
    )
    weight: Literal["uniform", "poc"] = Field(
        default="uniform", description='one of "uniform" or "poc" (rewards times the cell\'s '
        "containment probability, needs area.poc; greedy or cooperative, plan_ahead = 1)",
    )

    @model_validator(mode="after")
    def _estimator_only_cooperative(self) -> StrategySpec:
        """Refuse settings the kind does not use: estimator, depth, plugin and its settings."""
        if self.estimator is not None and self.kind != "cooperative":
            raise FieldProblem(
                "estimator", self.estimator, 'no estimator unless kind = "cooperative"'
            )
        if self.depth is not None and self.kind not in LOOKAHEAD_KINDS:
            raise FieldProblem(
                "depth", self.depth, 'no depth unless kind = "claims" or "sequential"'
            )
        if (self.plugin is None) == (self.kind == "plugin"):
            raise FieldProblem(
                "plugin", self.plugin, 'a "package.module:Factory" exactly when kind = "plugin"'
            )
        if self.settings and self.kind != "plugin":
            raise FieldProblem("settings", self.settings, 'no settings unless kind = "plugin"')
        if self.weight == "poc" and (self.kind not in ("greedy", "cooperative")
                                     or self.plan_ahead > 1):
            raise FieldProblem("weight", "poc", "greedy or cooperative with plan_ahead = 1")
        return self

    @property
    def lookahead_depth(self) -> int:
        """Moves scored ahead by the claims and sequential kinds (default 3)."""
        return 3 if self.depth is None else self.depth

    @property
    def estimator_kind(self) -> str | None:
        """The estimator used (the default ``uniform`` for cooperative), or None."""
        if self.kind != "cooperative":
            return None
        return self.estimator or "uniform"


class LMSpec(_Model):
    """``[learning.lm]``: Levenberg-Marquardt settings (``planner.levenberg_marquardt``)."""

    iterations: PositiveInt = Field(
        default=3, le=MAX_LM_ITERATIONS,
        description=f"an integer 1..{MAX_LM_ITERATIONS} (LM iterations per update)",
    )
    window: PositiveInt = Field(
        default=64, le=MAX_WINDOW,
        description=f"an integer 1..{MAX_WINDOW} (steps of experience kept per vehicle feeding "
        "a network set)",
    )
    mu_init: StrictFloat = Field(
        default=1e-2, gt=0, le=MAX_DAMPING, description=f"a damping in (0, {MAX_DAMPING:g}]"
    )
    mu_min: StrictFloat = Field(
        default=1e-3, gt=0, le=MAX_DAMPING,
        description=f"a damping in (0, {MAX_DAMPING:g}], <= mu_init",
    )
    mu_max: StrictFloat = Field(
        default=1e8, gt=0, le=MAX_DAMPING,
        description=f"a damping in (0, {MAX_DAMPING:g}], >= mu_init",
    )
    factor: StrictFloat = Field(
        default=10.0, gt=1, le=1e6, description="a number in (1, 1e6] (damping change)"
    )

    @model_validator(mode="after")
    def _ordered(self) -> LMSpec:
        """Require ``mu_min <= mu_init <= mu_max``."""
        if not self.mu_min <= self.mu_init <= self.mu_max:
            raise FieldProblem(
                "mu_init",
                self.mu_init,
                f"mu_min <= mu_init <= mu_max = [{self.mu_min}, {self.mu_max}]",
            )
        return self


class LearningSpec(_Model):
    """``[learning]``: the Sec. 8 protocol (train with resets, evaluate frozen) and the learner.

    With this section a run is the two-phase protocol of ``planner.protocol``; ``mode`` and the
    network settings are used by ``strategy.estimator = "learned"``.
    """

    mode: LearningMode = Field(
        default="ocl",
        description='one of "cl", "dl", "ocl" (centralized, decentralized, opportunistic)',
    )
    pi: StrictFloat = Field(
        default=0.5, ge=0, le=1, description="a copy probability in [0, 1] (OCL)"
    )
    alpha: StrictFloat = Field(
        default=0.1, gt=0, le=1, description="a reward-average rate in (0, 1] (OCL)"
    )
    hidden: PositiveInt = Field(
        default=6, le=MAX_HIDDEN,
        description=f"an integer 1..{MAX_HIDDEN} (tanh units per sub-network)",
    )
    n_train: StrictInt = Field(
        default=100, ge=0, le=MAX_STEPS, description=f"an integer 0..{MAX_STEPS} (training steps)"
    )
    n_eval: PositiveInt = Field(
        le=MAX_STEPS, description=f"an integer 1..{MAX_STEPS} (evaluation steps: the search, "
        "so the scenario's steps; filled in from steps when not given)"
    )
    reset_after_visits: PositiveInt = Field(
        default=3, le=MAX_STEPS,
        description=f"an integer 1..{MAX_STEPS} (visits after which a cell resets to 1 in "
        "training)",
    )
    lm: LMSpec = Field(default_factory=LMSpec)


class _Ranged(_Model):
    """A radio's range, in cells (``range_cells``) or metres (``range_m``), checked alike.

    The subclasses declare both fields (with their own descriptions); the checks live here once.
    """

    @field_validator("range_cells", check_fields=False)
    @classmethod
    def _non_negative(cls, value: float | str | None) -> float | str | None:
        """Refuse a negative range."""
        return _check_range(value)

    @field_validator("range_m", check_fields=False)
    @classmethod
    def _finite_metres(cls, value: float | str | None) -> float | str | None:
        """Refuse a negative or infinite range."""
        return _check_metres(value)

    @model_validator(mode="after")
    def _one_unit(self) -> Self:
        """At most one of ``range_cells`` and ``range_m``."""
        _one_range(getattr(self, "range_cells", None), getattr(self, "range_m", None))
        return self


class StationSpec(_Ranged):
    """``[communication.station]``: the ground station centralised learning (CL) needs."""

    x: StrictFloat | StrictInt = Field(description="a cell column (may lie in the margin)")
    y: StrictFloat | StrictInt = Field(description="a cell row (may lie in the margin)")
    range_cells: StrictFloat | StrictInt | Literal["unlimited"] | None = Field(
        default=None,
        description='a range >= 0 in cells (Chebyshev), "unlimited", or absent: the radio range',
    )
    range_m: StrictFloat | StrictInt | Literal["unlimited"] | None = Field(
        default=None,
        description='a finite range >= 0 in metres from the station (flown runs), "unlimited", '
        "or absent: the radio range",
    )


def _check_metres(value: float | str | None) -> float | str | None:
    """Refuse a range in metres that is negative, infinite or nan (``"unlimited"`` passes)."""
    if isinstance(value, int | float) and not (math.isfinite(value) and value >= 0):
        raise FieldProblem("", value, 'a finite range >= 0 in metres, or "unlimited"')
    return value


def _one_range(cells: float | str | None, metres: float | str | None) -> None:
    """Refuse a range given both in cells and in metres (which would win is not obvious)."""
    if cells is not None and metres is not None:
        raise FieldProblem("range_m", metres, f"no range_m beside range_cells = {show(cells)}: "
                           "one of them (range_m in flown runs, range_cells on the grid)")


def _check_range(value: float | str | None) -> float | str | None:
    """Refuse a negative range (``"unlimited"`` and None pass)."""
    if isinstance(value, int | float) and value < 0:
        raise FieldProblem("", value, 'a range >= 0 in cells, or "unlimited"')
    return value


def _cells(value: float | str | None) -> float | None:
    """Convert a range to the planner's: cells, or None for unlimited."""
    return None if value is None or isinstance(value, str) else float(value)


def _ranges(
    cells: float | str | None, metres: float | str | None, cell_size_m: float | None
) -> tuple[float | None, float | None]:
    """Planner ranges ``(range_cells, range_m)``: metres keep ``metres / cell`` as the cells."""
    m = _cells(metres)
    if m is None or cell_size_m is None:
        return _cells(cells), None
    return m / cell_size_m, m


class CommunicationSpec(_Ranged):
    """``[communication]``: radio range, loss, delay, relaying, ground station (default perfect).

    See ``planner.communication`` for the model and ``planner.knowledge`` for what each
    vehicle then knows. Grid runs take ``range_cells``; flown runs ``range_m``, decided from the
    flown positions (``bridge.loop.radio``), with ``range_m / cell_size_m`` cells its stand-in
    for the grid phases of a flown scenario (training, the grid-only comparison).
    """

    range_cells: StrictFloat | StrictInt | Literal["unlimited"] | None = Field(
        default=None,
        description='a range >= 0 in cells (Chebyshev), "unlimited", or absent: unlimited',
    )
    range_m: StrictFloat | StrictInt | Literal["unlimited"] | None = Field(
        default=None,
        description='a finite range >= 0 in metres between flown aircraft (flown runs), '
        '"unlimited", or absent: unlimited',
    )
    loss: StrictFloat | StrictInt = Field(
        default=0.0, ge=0, le=1, description="a probability in [0, 1] that a message is lost"
    )
    delay_steps: StrictInt = Field(default=0, ge=0, description="an integer >= 0 (steps)")
    relay: bool = Field(
        default=True, description="true (pass on everything known) or false (own news only)"
    )
    forget_after: StrictInt = Field(
        default=5, ge=0, description="an integer >= 0 (steps a picture of another is kept)"
    )
    station: StationSpec | None = None

    def settings(self, cell_size_m: float | None = None) -> CommunicationSettings:
        """Build the planner's communication settings (``cell_size_m`` converts ``range_m``)."""
        st = self.station
        radio, radio_m = _ranges(self.range_cells, self.range_m, cell_size_m)
        station = None
        if st is not None:
            own = st.range_cells is not None or st.range_m is not None
            cells, metres = _ranges(st.range_cells, st.range_m, cell_size_m) if own else (
                radio, radio_m)
            station = GroundStation(float(st.x), float(st.y), cells, metres)
        return CommunicationSettings(
            range_cells=radio, range_m=radio_m,
            loss=float(self.loss), delay_steps=self.delay_steps, relay=self.relay,
            station=station, forget_after=self.forget_after,
        )


class LossSpec(_Model):
    """``[[losses]]``: vehicle ``vehicle`` (its id) is lost at step ``step``."""

    vehicle: StrictInt = Field(ge=0, le=MAX_TEAM, description="a vehicle id 0..team.count-1")
    step: StrictInt = Field(
        ge=1, le=MAX_STEPS, description="an integer step 1..steps at which it is lost"
    )


class TargetsSpec(_Model):
    """``[targets]``: ground-truth target cells and the detection model of the sensor."""

    cells: tuple[tuple[Coordinate, Coordinate], ...] = Field(
        min_length=1, max_length=MAX_TEAM,
        description=f"a non-empty list of at most {MAX_TEAM} [x, y] cells inside the area",
    )
    p_detect: StrictFloat = Field(
        default=0.9, gt=0, le=1, description="a probability of detection in (0, 1]"
    )
    p_false_alarm: StrictFloat = Field(
        default=0.05, ge=0, lt=1, description="a false-alarm probability in [0, 1)"
    )
    confirm_belief: StrictFloat = Field(
        default=DEFAULT_CONFIRM_BELIEF,
        gt=0,
        lt=1,
        description="a belief m(F) in (0, 1) at which a target counts as confirmed",
    )
    m_f: StrictFloat = Field(
        default=0.5,
        gt=0,
        lt=1,
        description="a mass m_f in (0, 1) a detection puts on 'target' (Appendix, A13-A14)",
    )
    m_e: StrictFloat | None = Field(
        default=None,
        ge=0,
        lt=1,
        description="a mass m_e in [0, 1) a non-detection puts on 'empty' (default 1 - eta)",
    )

    @model_validator(mode="after")
    def _detect_beats_false_alarm(self) -> TargetsSpec:
        """Require a detection to be evidence for a target: ``p_detect > p_false_alarm``."""
        if self.p_detect <= self.p_false_alarm:
            raise FieldProblem(
                "p_detect", self.p_detect, f"a value > p_false_alarm ({self.p_false_alarm})"
            )
        return self


class Scenario(_Model):
    """A whole grid-search scenario, validated and frozen; derived objects as properties."""

    name: StrictStr = Field(
        min_length=1, max_length=200, pattern=r"^[A-Za-z0-9._-]+$",
        description="a name of 1-200 letters, digits, . _ -",
    )
    description: StrictStr = Field(
        default="", max_length=10_000, description="a free text of at most 10000 characters"
    )
    seed: StrictInt = Field(
        default=0, ge=0, le=MAX_SEED, description=f"an integer seed 0..{MAX_SEED}"
    )
    steps: PositiveInt = Field(
        le=MAX_STEPS,
        description=f"an integer number of steps 1..{MAX_STEPS} (with [learning], "
        "learning.n_eval, when given, must equal it)",
    )
    area: AreaSpec
    sensor: SensorSpec
    team: TeamSpec
    strategy: StrategySpec
    losses: tuple[LossSpec, ...] = Field(
        default=(), max_length=MAX_TEAM, description="a list of {vehicle, step}"
    )
    targets: TargetsSpec | None = None
    flight: FlightSpec | None = None
    learning: LearningSpec | None = None
    communication: CommunicationSpec | None = None

    @model_validator(mode="before")
    @classmethod
    def _eval_is_the_search(cls, data: Any) -> Any:
        """With ``[learning]`` the evaluation phase is the search: ``n_eval`` is ``steps``.

        Given both, they must agree, so that neither silently overrides the other.
        """
        if not isinstance(data, dict) or not isinstance(data.get("learning"), dict):
            return data
        steps, learning = data.get("steps"), data["learning"]
        if "n_eval" not in learning:
            return dict(data, learning=dict(learning, n_eval=steps)) if "steps" in data else data
        n_eval = learning["n_eval"]
        if "steps" in data and type(steps) is int and type(n_eval) is int and steps != n_eval:
            raise FieldProblem("learning.n_eval", n_eval, f"steps ({steps}), the search's "
                               "length, or no learning.n_eval: with [learning] the search is "
                               "the evaluation phase")
        return data

    @model_validator(mode="before")
    @classmethod
    def _flight_cell_from_area(cls, data: Any) -> Any:
        """Give a place's ``area.cell_size_m`` to the flight, which may not re-place the grid."""
        if not isinstance(data, dict):
            return data
        area, flight = data.get("area"), data.get("flight")
        if not (isinstance(area, dict) and area.get("polygon") and isinstance(flight, dict)):
            return data
        size = area.get("cell_size_m")
        if "cell_size_m" in flight and flight["cell_size_m"] != size:
            raise FieldProblem("flight.cell_size_m", flight["cell_size_m"],
                               f"area.cell_size_m ({size}) or none with area.polygon")
        for key in ("origin_lat", "origin_lon"):
            if key in flight:
                raise FieldProblem(f"flight.{key}", flight[key],
                                   "none with area.polygon (the polygon places the grid)")
        placed_origin = {}
        if isinstance(size, int | float) and not isinstance(size, bool):
            placed_origin = {"cell_size_m": size}
        return dict(data, flight=dict(flight, **placed_origin))

    @model_validator(mode="before")
    @classmethod
    def _eta_from_metres(cls, data: Any) -> Any:
        """Derive ``sensor.eta`` from ``sweep_width_m`` or ``fov_deg`` (exactly one of three)."""
        if not isinstance(data, dict) or not isinstance(data.get("sensor"), dict):
            return data
        sensor = data["sensor"]
        given = [k for k in get_args(EtaSource) if sensor.get(k) is not None]
        if sensor.get("eta") is not None:
            given.insert(0, "eta")
        if len(given) != 1:
            path, value = (f"sensor.{given[-1]}", sensor[given[-1]]) if given else (
                "sensor", sensor)
            raise FieldProblem(path, value, "exactly one of sensor.eta, sensor.sweep_width_m "
                               "(m) and sensor.fov_deg (deg)")
        key = given[0]
        if key == "eta":
            return data
        value = sensor[key]
        top = MAX_FOV_DEG if key == "fov_deg" else MAX_SWEEP_WIDTH_M
        if not _is_number(value) or not 0 < value <= top:
            raise FieldProblem(f"sensor.{key}", value,
                               str(SensorSpec.model_fields[key].description))
        area, flight = data.get("area"), data.get("flight")
        if key == "fov_deg" and not isinstance(flight, dict):
            raise FieldProblem("sensor.fov_deg", value, "a [flight] section with it (each "
                               "layer's height sets the camera's strip)")
        where = next((f"{name}.cell_size_m" for name, section in (("area", area),
                      ("flight", flight)) if isinstance(section, dict)
                      and section.get("cell_size_m") is not None), None)
        if where is None:
            raise FieldProblem(f"sensor.{key}", value, "a cell size with it (flight.cell_size_m "
                               "or area.cell_size_m): eta = exp(-W / s) needs the side s")
        section, field = where.split(".")
        cell = data[section][field]
        if not _is_number(cell) or not cell > 0:
            raise FieldProblem(where, cell, f"the side of a cell in m (> 0), from which "
                               f"sensor.{key} derives eta")
        width = float(value)
        if key == "fov_deg" and isinstance(flight, dict):
            spec = FlightSpec.model_fields["base_altitude_m"]
            base = flight.get("base_altitude_m", spec.default)
            if not _is_number(base) or not 0 < base <= MAX_ALTITUDE_M:
                raise FieldProblem("flight.base_altitude_m", base, str(spec.description))
            width = camera_width(float(base), float(value))
        eta = eta_of_sweep(width, float(cell))
        if not eta > 0:
            raise FieldProblem(f"sensor.{key}", value, f"a sweep width W with eta = exp(-W / s) "
                               f"> 0 in float64 (W / s below 745; here {width / cell:.3g})")
        return dict(data, sensor=dict(sensor, eta=eta))

    @model_validator(mode="after")
    def _fits(self) -> Scenario:
        """Check the run's estimated memory and work against the budgets, before allocating."""
        n, steps = self.team.n_vehicles, self.steps
        learner: dict[str, int] = {}
        if self.learning is not None:
            steps = self.learning.n_train + self.learning.n_eval
            if self.strategy.estimator == "learned":
                lm = self.learning.lm
                learner = {
                    "learner_sets": 1 if self.learning.mode == "cl" else n,
                    "learner_samples": n * lm.window, "hidden": self.learning.hidden,
                    "iterations": lm.iterations,
                }
        a = self.area
        flight = self.flight
        size = RunSize(
            flyable_cells=(a.lx + 2 * a.margin) * (a.ly + 2 * a.margin),
            searched_cells=a.lx * a.ly, vehicles=n, steps=steps, flown=flight is not None,
            footprint_cells=0 if flight is None else footprint_cells(
                flight.footprint_radius_m, float(flight.cell_size_m)),
            aircraft_seconds=0.0 if flight is None else n * steps * _step_seconds(flight),
            **learner,
        )
        cost = run_cost(size)
        if cost.memory_bytes > MEMORY_BUDGET_BYTES:
            part = max(cost.memory, key=lambda k: cost.memory[k])
            path, value = _COST_FIELDS[part](self)
            raise FieldProblem(
                path, value,
                f"a run that fits in {show_bytes(MEMORY_BUDGET_BYTES)} (estimated "
                f"{show_bytes(cost.memory_bytes)}, {part} {show_bytes(cost.memory[part])})",
            )
        if cost.operations > WORK_BUDGET:
            part = max(cost.work, key=lambda k: cost.work[k])
            path, value = ("steps", self.steps) if self.learning is None else (
                "learning.n_eval", self.learning.n_eval)
            if part == "learner":
                path, value = _COST_FIELDS["learner"](self)
            raise FieldProblem(
                path, value,
                f"a run of at most {WORK_BUDGET:.0e} operations, about "
                f"{WORK_BUDGET / OPS_PER_SECOND / 60:.0f} min (estimated {cost.operations:.1e}, "
                f"{part} {cost.work[part]:.1e}): fewer steps, cells or vehicles",
            )
        return self

    @model_validator(mode="after")
    def _cross_checks(self) -> Scenario:
        """Check across sections: starts inside the area and viable, losses, priors, targets."""
        area = self.grid
        if self.area.keep_out and not np.any(self.prior > self.sensor.C):
            raise FieldProblem("area.keep_out", f"{len(area.blocked)} blocked cells",
                               "keep-outs that leave some cell of interest open")
        x, y, o = self.start_states
        inside = area.inside(x, y)
        viable = area.is_viable(x, y, o)
        first = area.allowed_moves(x, y, o)[:, MOVE_INDEX[self.team.first_move]]
        where = (
            "team.starts" if self.team.starts is not None else f"team.layout ({self.team.layout})"
        )
        for i in range(len(x)):
            state = {"x": int(x[i]), "y": int(y[i]), "heading": HEADING_NAMES[int(o[i])]}
            if not inside[i]:
                raise FieldProblem(
                    f"{where}[{i}]",
                    state,
                    f"a cell with 0 <= x < {area.lx} and 0 <= y < {area.ly} (inside the area)",
                )
            if not viable[i]:
                advice = _start_advice(area, x[i], y[i], layout=self.team.starts is None)
                raise FieldProblem(f"{where}[{i}]", state, advice)
            if not first[i]:
                raise FieldProblem(
                    "team.first_move",
                    self.team.first_move,
                    f"a move that keeps vehicle {i} at {show(state)} viable",
                )
        try:  # with q > 1 the first queue is the first move, then straight moves
            make_team(
                area, x, y, o, first_moves=self.first_moves, plan_ahead=self.strategy.plan_ahead
            )
        except ValueError as err:
            raise FieldProblem(
                "team.first_move",
                self.team.first_move,
                f"a first queue of {self.strategy.plan_ahead} moves (first move, then straight) "
                f"that stays viable: {err}",
            ) from None
        n = self.team.n_vehicles
        check_vehicle_events(self.losses, "losses", n, self.steps, "each vehicle lost at most once")
        for i, rect in enumerate(self.area.prior):
            if rect.value is not None and not self.sensor.C <= rect.value <= 1:
                raise FieldProblem(
                    f"area.prior[{i}].value",
                    rect.value,
                    f"a start uncertainty in [C, 1] = [{self.sensor.C}, 1]",
                )
        if self.flight is not None:
            self.flight.check_team(n, self.steps)
        if self.strategy.weight == "poc" and self.area.poc is None:
            raise FieldProblem("strategy.weight", "poc", "an area.poc map with it")
        if self.strategy.estimator == "learned" and self.learning is None:
            raise FieldProblem(
                "strategy.estimator", "learned", "a [learning] section with it (mode, pi, ...)"
            )
        self._check_communication(area)
        if self.targets is not None:
            for i, (tx, ty) in enumerate(self.targets.cells):
                if not (0 <= tx < area.lx and 0 <= ty < area.ly):
                    raise FieldProblem(
                        f"targets.cells[{i}]",
                        [tx, ty],
                        f"a cell with 0 <= x < {area.lx} and 0 <= y < {area.ly}",
                    )
        return self

    def _check_communication(self, area: Area) -> None:
        """Refuse a ground station off the map, and limited communication where unsupported."""
        comm = self.communication
        if comm is None:
            return
        st = comm.station
        m = area.margin
        if st is not None and not (-m <= st.x < area.lx + m and -m <= st.y < area.ly + m):
            raise FieldProblem(
                "communication.station", {"x": st.x, "y": st.y},
                f"a cell inside the area plus its margin ({-m} <= x < {area.lx + m}, "
                f"{-m} <= y < {area.ly + m})",
            )
        self._check_range_units(comm)
        if self.communication_settings is None or self.communication_settings.perfect:
            return
        if self.flight is not None and self.flight.footprint_radius_m is not None:
            raise FieldProblem(
                "flight.footprint_radius_m", self.flight.footprint_radius_m,
                "no footprint with limited [communication] (a scan record holds the one cell "
                "under the aircraft)",
            )
        if self.strategy.plan_ahead > 1:
            raise FieldProblem(
                "strategy.plan_ahead", self.strategy.plan_ahead,
                "1 with limited [communication]",
            )

    def _check_range_units(self, comm: CommunicationSpec) -> None:
        """Ranges in metres in flown runs (from flown positions), in cells on the grid."""
        st = comm.station
        pairs = [("communication", comm.range_cells, comm.range_m)]
        if st is not None:
            pairs.append(("communication.station", st.range_cells, st.range_m))
        for where, cells, metres in pairs:
            if self.flight is None and isinstance(metres, int | float):
                raise FieldProblem(f"{where}.range_m", metres,
                                   "range_cells in a grid run (range_m needs [flight]: it is "
                                   "measured between flown positions)")
            if self.flight is not None and isinstance(cells, int | float):
                raise FieldProblem(f"{where}.range_cells", cells,
                                   "range_m in a flown run (metres between flown positions; "
                                   'range_cells only as "unlimited")')

    @property
    def communication_settings(self) -> CommunicationSettings | None:
        """The planner's communication settings (None without a ``[communication]`` section)."""
        if self.communication is None:
            return None
        cell = None if self.flight is None else float(self.flight.cell_size_m)
        return self.communication.settings(cell)

    # ----- derived objects -------------------------------------------------------------

    @cached_property
    def grid(self) -> Area:
        """The planner's area (searched cells plus margin less keep-outs, viable set)."""
        placed = self.area.placed
        blocked = placed.blocked if placed is not None else ()
        return Area(self.area.lx, self.area.ly, self.area.margin, blocked)

    @cached_property
    def start_states(self) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
        """Start cells and headings ``(x, y, o)``, each (n,) int64, in vehicle-id order."""
        if self.team.starts is not None:
            s = self.team.starts
            return (
                np.array([v.x for v in s], dtype=np.int64),
                np.array([v.y for v in s], dtype=np.int64),
                np.array([v.heading for v in s], dtype=np.int64),
            )
        layout = LAYOUTS[self.team.layout or "south-edge"]
        return layout(self.grid, self.team.n_vehicles)

    @cached_property
    def prior(self) -> NDArray[np.float64]:
        """A priori start values, (lx, ly) float64 in [C, 1]: 1 unless a rectangle/the mask says."""
        z0 = np.ones((self.area.lx, self.area.ly), dtype=np.float64)
        if self.area.prior_mask is not None:
            mask = read_mask(Path(self.area.prior_mask))
            z0[mask[::-1, :].T == 1] = self.sensor.C
        for r in self.area.prior:
            value = self.sensor.C if r.value is None else r.value
            z0[r.x_min : r.x_max + 1, r.y_min : r.y_max + 1] = value
        placed = self.area.placed
        if placed is not None:  # outside the polygon, and blocked: of no interest
            z0[placed.share < float(self.area.min_share)] = self.sensor.C
            m = self.area.margin
            z0[self.grid.blocked_mask[m : m + self.area.lx, m : m + self.area.ly]] = self.sensor.C
        return z0

    @cached_property
    def poc(self) -> NDArray[np.float64] | None:
        """The containment map, (lx, ly) summing to 1 over the cells of interest, or None."""
        if self.area.poc is None:
            return None
        try:
            return normalise_poc(self.area.poc_mass(), self.prior > self.sensor.C)
        except ValueError as err:
            raise ScenarioError(f"area.poc = {show(self.area.poc)}: {err}") from None

    @cached_property
    def containment(self) -> NDArray[np.float64] | None:
        """The POC map POS(t) is reported against (None when no cell is of interest).

        ``area.poc``, else uniform over the cells of interest (docs/model/places.md, "Probability
        of success").
        """
        if self.poc is not None:
            return self.poc
        interest = self.prior > self.sensor.C
        if not interest.any():
            return None
        return normalise_poc(np.ones(interest.shape), interest)

    @property
    def poc_outside_share(self) -> float | None:
        """Share of the POC file's mass on cells of no interest or blocked (dropped), or None."""
        if self.area.poc is None:
            return None
        raw = self.area.poc_mass()
        return float(raw[~(self.prior > self.sensor.C)].sum() / raw.sum())

    @property
    def sensor_resolved(self) -> dict[str, Any] | None:
        """The ``eta`` a sweep width or camera gives, with its inputs (None for an ``eta``).

        A camera's ``eta`` is per layer; the planner's is the lowest layer's (vehicle 0), the
        largest miss probability (:mod:`bridge.config.sweep_width`).
        """
        sensor = self.sensor
        cell = self.flight.cell_size_m if self.flight is not None else self.area.cell_size_m
        if cell is None or (sensor.sweep_width_m is None and sensor.fov_deg is None):
            return None
        out: dict[str, Any] = {"eta": sensor.eta, "cell_size_m": float(cell)}
        if sensor.sweep_width_m is not None:
            return out | {"from": "sweep_width_m", "sweep_width_m": float(sensor.sweep_width_m)}
        f = self.flight
        if f is None or sensor.fov_deg is None:  # refused by validation
            return None
        layers = camera_layers(float(sensor.fov_deg), float(f.base_altitude_m),
                               float(f.layer_spacing_m), self.team.n_vehicles, float(cell))
        return out | {"from": "fov_deg", "fov_deg": float(sensor.fov_deg),
                      "planner_eta": "the lowest layer's (vehicle 0): the narrowest strip",
                      "layers": layers}

    @property
    def cells_of_no_interest(self) -> int:
        """``I`` of Eq. 11: cells whose start value is already ``C``."""
        return int(np.count_nonzero(self.prior <= self.sensor.C))

    @property
    def first_moves(self) -> NDArray[np.int64]:
        """Every vehicle's move from step 0 to 1, (n,) int64 move indices (0 l, 1 f, 2 r)."""
        return np.full(self.team.n_vehicles, MOVE_INDEX[self.team.first_move], dtype=np.int64)

    @property
    def loss_schedule(self) -> dict[int, int]:
        """Scheduled losses as ``{vehicle id: step}``."""
        return {loss.vehicle: loss.step for loss in self.losses}

    def initial_map(self) -> NDArray[np.float64]:
        """Build the a priori map ``z`` before the start scan, (lx, ly) float64 in [C, 1]."""
        return initial_map(self.grid, self.sensor.C, self.prior)

    def dump(self, mode: Literal["python", "json"]) -> dict[str, Any]:
        """Dump the model as data that validates again (a place is not re-placed by [flight])."""
        data = self.model_dump(mode=mode)
        sensor = data["sensor"]
        for key in get_args(EtaSource):
            if sensor[key] is None:
                del sensor[key]
            else:
                del sensor["eta"]  # derived again from the width or angle when read
        if self.area.polygon is not None and isinstance(data.get("flight"), dict):
            data["flight"].pop("origin_lat", None)
            data["flight"].pop("origin_lon", None)
        return data

    def with_overrides(self, *, seed: int | None = None, steps: int | None = None) -> Scenario:
        """Return a copy with ``seed`` and/or ``steps`` replaced, validated again."""
        data = self.dump(mode="python")
        if seed is not None:
            data["seed"] = seed
        if steps is not None:
            data = _with_steps(data, steps)
        return scenario_from_dict(data, source="overrides")

    def resolved(self) -> dict[str, Any]:
        """Return the scenario as resolved (defaults, start states, absolute paths), JSON-ready."""
        data = self.dump(mode="json")
        x, y, o = self.start_states
        data["resolved"] = {
            "n_vehicles": self.team.n_vehicles,
            "start_states": [
                {"x": int(a), "y": int(b), "heading": int(c)}
                for a, b, c in zip(x, y, o, strict=True)
            ],
            "estimator": self.strategy.estimator_kind,
            "cells_of_no_interest": self.cells_of_no_interest,
        }
        sensing = self.sensor_resolved
        if sensing is not None:
            data["resolved"]["sensor"] = sensing
        placed = self.area.placed
        if placed is not None:
            data["resolved"]["place"] = {
                "origin_lat": placed.origin_lat, "origin_lon": placed.origin_lon,
                "rotation_deg": placed.rotation_deg,
                "origin": "outer corner of cell (0, 0); y axis at rotation_deg clockwise from "
                          "north; ENU (pymap3d) anchored there",
                "blocked_cells": len(placed.blocked),
                "cells_outside": placed.wasted_cells(float(self.area.min_share)),
            }
        return data


def _is_number(value: Any) -> bool:
    """Whether a raw TOML/JSON value is a number within +-1e300 (not a bool, inf or nan)."""
    return isinstance(value, int | float) and not isinstance(value, bool) and (
        -1e300 <= value <= 1e300)


def _learner_field(s: Scenario) -> tuple[str, Any]:
    """Name the learner setting that dominates its cost: the window when it outnumbers weights."""
    learning = s.learning
    if learning is None:  # no learner without [learning]
        return "learning", None
    feeders = s.team.n_vehicles if learning.mode == "cl" else 1
    if learning.lm.window * feeders >= 8 * learning.hidden + 1:
        return "learning.lm.window", learning.lm.window
    return "learning.hidden", learning.hidden


def _sensing_field(s: Scenario) -> tuple[str, Any]:
    """Name the setting that dominates a flown run's look table: the footprint, else the team."""
    f = s.flight
    if f is not None and footprint_cells(f.footprint_radius_m, float(f.cell_size_m)) > (
        s.area.lx * s.area.ly
    ):
        return "flight.footprint_radius_m", f.footprint_radius_m
    return "team.count", s.team.n_vehicles


def _step_seconds(flight: FlightSpec) -> float:
    """Seconds of flight per step: ``dt_step_s``, else a cell at the airspeed (or a guess)."""
    if flight.dt_step_s is not None:
        return float(flight.dt_step_s)
    return float(flight.cell_size_m) / float(flight.airspeed_mps or AIRSPEED_GUESS_MPS)


_COST_FIELDS: dict[str, Callable[[Scenario], tuple[str, Any]]] = {
    "viability": lambda s: ("area.lx", s.area.lx),
    "maps": lambda s: ("area.lx", s.area.lx),
    "team": lambda s: ("team.count", s.team.n_vehicles),
    "sensing": _sensing_field,
    "learner": _learner_field,
}
"""The field a refusal names for each part of :func:`bridge.config.limits.run_cost`."""


def _viable_advice(area: Area, x: np.int64, y: np.int64) -> str:
    """Say what a start that is not viable needs: another heading here, or another cell."""
    headings = np.arange(8, dtype=np.int64)
    here = area.is_viable(np.full(8, x), np.full(8, y), headings)
    if here.any():
        names = ", ".join(HEADING_NAMES[int(o)] for o in headings[here])
        return (f"a viable state (one that can keep flying inside the area plus a margin of "
                f"{area.margin}); turn the heading towards the area (viable here: {names})")
    if not area.viable.any():
        return (f"an area with room to turn: {area.lx} x {area.ly} cells with a margin of "
                f"{area.margin} hold no state that can keep flying (a 45-degree turn per cell "
                "needs a 3 x 3 block); widen area.lx, area.ly or area.margin")
    return (f"a viable state: no heading can keep flying from this cell inside the area plus "
            f"a margin of {area.margin}; start further inside or widen area.margin")


def _start_advice(area: Area, x: np.int64, y: np.int64, *, layout: bool) -> str:
    """Say what a start that is not viable needs, naming a keep-out within 2 cells of it."""
    m = area.margin
    near = area.blocked_mask[max(0, x + m - 2) : x + m + 3, max(0, y + m - 2) : y + m + 3]
    if not near.any():
        return _viable_advice(area, x, y)
    fix = ("move or shrink area.keep_out (or keep_out_buffer_m), or give team.starts instead of "
           "the layout" if layout else "move or shrink area.keep_out (or keep_out_buffer_m), "
           "or start elsewhere")
    if area.blocked_mask[x + m, y + m]:
        return f"a start in an open cell: ({x}, {y}) is blocked by area.keep_out; {fix}"
    return (f"{_viable_advice(area, x, y)}; area.keep_out blocks {int(near.sum())} cells within 2 "
            f"of ({x}, {y}): {fix}")


def _too_deep(data: Any, limit: int = MAX_DEPTH) -> str | None:
    """Find the key path of the first value nested deeper than ``limit`` levels (iteratively)."""
    stack: list[tuple[Any, str, int]] = [(data, "", 0)]
    while stack:
        value, where, depth = stack.pop()
        if depth > limit:
            return where or "(top level)"
        if isinstance(value, dict):
            stack.extend(
                (v, f"{where}.{k}" if where else str(k), depth + 1) for k, v in value.items()
            )
        elif isinstance(value, list | tuple):
            stack.extend((v, f"{where}[{i}]", depth + 1) for i, v in enumerate(value))
    return None


def read_mask(path: Path) -> NDArray[np.int64]:
    """Read a 0/1 table from a ``.csv`` (comma-separated) or ``.npy`` file: (rows, columns)."""
    def problem(accepted: str) -> FieldProblem:
        return FieldProblem("prior_mask", str(path), accepted)

    check_regular(path, MAX_MASK_BYTES, problem)
    try:
        if path.suffix.lower() == ".npy":
            table = _read_npy(path)
        else:
            with warnings.catch_warnings():  # an empty file warns, then fails the shape check
                warnings.simplefilter("ignore")
                table = np.loadtxt(path, delimiter=",", ndmin=2, dtype=np.float64)
    except (OSError, ValueError, EOFError) as err:
        raise problem(f"a readable table of 0/1 ({one_line(err)})") from None
    if table.ndim != 2:
        raise FieldProblem(
            "prior_mask", f"a {table.ndim}-d array", "a 2-d table of shape (ly, lx)"
        )
    if not np.isfinite(table).all() or not np.array_equal(table, np.round(table)):
        raise FieldProblem("prior_mask", "non-integer values", "a table of 0 and 1 only")
    return table.astype(np.int64)


def _read_npy(path: Path) -> NDArray[Any]:
    """Read a ``.npy`` table of numbers (bool, integer or float), its header checked first."""
    with path.open("rb") as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(f)
        else:
            shape, _, dtype = np.lib.format.read_array_header_2_0(f)
    if dtype.kind not in "biuf" or dtype.hasobject:
        raise ValueError(f"holds {dtype} values; expected numbers (bool, integer or float)")
    if len(shape) == 2 and shape[0] * shape[1] > MAX_FLYABLE_CELLS:
        raise ValueError(f"shape {shape} is larger than any area")
    return np.asarray(np.load(path, allow_pickle=False))


# ----- reading files and turning pydantic errors into one line ---------------------------


def load_scenario(path: str | Path, seed: int | None = None, steps: int | None = None) -> Scenario:
    """Read and validate a scenario file (``.toml``, or ``.json`` as a run folder resolves it).

    ``seed`` and ``steps`` override the file's values. The scenario's ``name`` defaults to the
    file's stem. Raises :class:`ScenarioError` with a one-line message on any problem.
    """
    path = Path(path)
    data = read_document(path, noun="scenario", holding="a TOML or JSON scenario",
                         error=ScenarioError)
    data.pop("resolved", None)  # derived values a run folder adds; recomputed on load
    data.setdefault("name", path.stem)
    if seed is not None:
        data["seed"] = seed
    if steps is not None:
        data = _with_steps(data, steps)
    return scenario_from_dict(data, source=str(path), base_dir=path.parent)


def _with_steps(data: dict[str, Any], steps: int) -> dict[str, Any]:
    """Set the search's length, dropping scheduled events (losses, failures) after the new end.

    With ``[learning]`` the search is the protocol's evaluation phase, so ``learning.n_eval``
    is set as well.
    """
    out = dict(data, steps=steps)
    learning = out.get("learning")
    if isinstance(learning, dict):
        out["learning"] = dict(learning, n_eval=steps)

    def keep(events: Any) -> Any:
        if not isinstance(events, list | tuple) or not isinstance(steps, int):
            return events  # left for the schema to refuse with the field named
        return [e for e in events if not (isinstance(e, dict) and _late(e.get("step"), steps))]

    if "losses" in out:
        out["losses"] = keep(out["losses"])
    flight = out.get("flight")
    if isinstance(flight, dict) and "failures" in flight:
        out["flight"] = dict(flight, failures=keep(flight["failures"]))
    return out


def _late(step: Any, steps: int) -> bool:
    """Whether an event's ``step`` is an integer after the last step."""
    return isinstance(step, int) and not isinstance(step, bool) and step > steps


def scenario_from_dict(
    data: Mapping[str, Any], *, source: str = "scenario", base_dir: str | Path = "."
) -> Scenario:
    """Validate a parsed scenario; ``base_dir`` resolves relative file paths (the mask)."""
    if (deep := _too_deep(dict(data))) is not None:
        raise ScenarioError(
            f"{source}: {shorten(deep)}: nested more than {MAX_DEPTH} levels deep; expected at "
            f"most {MAX_DEPTH} levels of tables and lists (the schema's deepest is 4)"
        )
    try:
        return Scenario.model_validate(dict(data), context={"base_dir": str(base_dir)})
    except ValidationError as err:
        raise ScenarioError(f"{source}: {describe_validation_error(err)}") from None
    except FieldProblem as err:  # raised outside pydantic's wrapping (defensive)
        raise ScenarioError(f"{source}: {err}") from None


def describe_validation_error(err: ValidationError) -> str:
    """One line for the first problem pydantic found: field path, value given, what is accepted."""
    errors = err.errors(include_url=False)
    first = errors[0]
    loc = _field_loc(tuple(first["loc"]), first["type"])
    text = _describe(first, loc)
    # a value refused by every member of a union (a number given as text) is one problem
    more = len({_field_loc(tuple(e["loc"]), e["type"]) for e in errors} - {loc})
    if more:
        text += f" (and {more} more problem{'s' if more > 1 else ''})"
    return text


def _field_loc(loc: tuple[Any, ...], kind: str) -> tuple[Any, ...]:
    """Drop pydantic's union-member tags (``float``, ``int``, ``str``, ...) from ``loc``.

    Keeps list indices, the schema's field names and, for an unknown key, the key itself.
    """
    out: list[Any] = []
    model: type[BaseModel] | None = Scenario
    for k, part in enumerate(loc):
        if isinstance(part, int):
            out.append(part)
        elif model is not None and part in model.model_fields:
            out.append(part)
            model = _inner_model(model.model_fields[part].annotation)
        elif kind == "extra_forbidden" and k == len(loc) - 1:
            out.append(part)
    return tuple(out)


def _describe(error: Mapping[str, Any], loc: tuple[Any, ...]) -> str:
    kind = error["type"]
    ctx = error.get("ctx") or {}
    problem = ctx.get("error")
    if isinstance(problem, FieldProblem):
        prefix = _path(loc)
        path = ".".join(part for part in (prefix, problem.path) if part)
        return f"{path} = {show(problem.value)}: expected {problem.accepted}"
    path = _path(loc)
    if kind == "extra_forbidden":
        parent = _model_at(loc[:-1])
        keys = ", ".join(parent.model_fields) if parent is not None else "?"
        return f"{path} = {show(error['input'])}: unknown key; accepted keys here: {keys}"
    accepted = _accepted(loc) or error["msg"]
    if kind == "missing":
        return f"{path}: required key missing; expected {accepted}"
    return f"{path} = {show(error['input'])}: expected {accepted}"


def _path(loc: tuple[Any, ...]) -> str:
    """``('team', 'starts', 3, 'x')`` -> ``team.starts[3].x``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _model_at(loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """Find the schema model reached by following field names in ``loc`` from the root."""
    model: type[BaseModel] | None = Scenario
    for part in loc:
        if isinstance(part, int):
            continue
        if model is None or part not in model.model_fields:
            return None
        model = _inner_model(model.model_fields[part].annotation)
    return model


def _field_info(loc: tuple[Any, ...]) -> FieldInfo | None:
    """Find the field reached by ``loc`` (list indices skipped), or None."""
    names = [p for p in loc if isinstance(p, str)]
    if not names:
        return None
    model = _model_at(tuple(names[:-1]))
    if model is None:
        return None
    return model.model_fields.get(names[-1])


def _accepted(loc: tuple[Any, ...]) -> str | None:
    """Say what a field accepts (its description); for a nested model, its keys."""
    info = _field_info(loc)
    if info is None:
        return None
    if info.description:
        return info.description
    model = _inner_model(info.annotation)
    if model is not None:
        return "a table with keys " + ", ".join(model.model_fields)
    return None


def _inner_model(annotation: Any) -> type[BaseModel] | None:
    """Find the BaseModel inside an annotation such as ``X``, ``X | None``, ``tuple[X, ...]``."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    origin = get_origin(annotation)
    if origin in (Union, UnionType, tuple, list) or origin is Annotated:
        for arg in get_args(annotation):
            found = _inner_model(arg)
            if found is not None:
                return found
    return None


__all__ = [
    "ESTIMATOR_KINDS",
    "LAYOUTS",
    "MOVE_NAMES",
    "STRATEGY_KINDS",
    "Scenario",
    "ScenarioError",
    "VehicleEvent",
    "check_vehicle_events",
    "load_scenario",
    "read_mask",
    "scenario_from_dict",
]
