"""Scenario files: the validated, frozen schema of a grid search, and reading it from a file.

A scenario file is TOML (or the JSON a run folder writes as ``scenario.resolved.json``) with
top-level ``name``, ``description``, ``seed``, ``steps`` and the sections ``[area]``,
``[sensor]``, ``[team]``, ``[strategy]``, ``[[losses]]``, ``[targets]``, ``[flight]``,
``[learning]`` and ``[communication]``. Every key is checked when the file is read; a bad
file raises :class:`InputError` whose message is one line naming the field path, the
value given and what is accepted. What follows from the file alone is a property of the
validated model: the planner's ``Area`` (:attr:`Scenario.grid`), the start states, the a priori
map, the POC map, the first moves and the loss schedule. The search itself (team, strategy,
estimator, losses, targets, the Sec. 8 protocol) is built from it by :mod:`bridge.build`.

This module holds the :class:`Scenario` model, its derived objects, and the readers
:func:`load_scenario` and :func:`scenario_from_dict`. The rest of the schema lives beside it:

- the sections: :mod:`~bridge.config.area` (``[area]``), :mod:`~bridge.config.sensor`
  (``[sensor]``, the sweep width or camera giving ``eta``), :mod:`~bridge.config.team`
  (``[team]``, ``[[losses]]``, layouts), :mod:`~bridge.config.strategy` (``[strategy]``),
  :mod:`~bridge.config.flight`, :mod:`~bridge.config.learning`,
  :mod:`~bridge.config.communication` and :mod:`~bridge.config.targets`; their shared base
  model in :mod:`~bridge.config.base`;
- the strategy registry (kinds, factories, labels): :mod:`~bridge.config.strategy_kinds`, and
  plug-ins: :mod:`~bridge.config.plugins`;
- files: documents in :mod:`~bridge.config.files`, masks and POC tables in
  :mod:`~bridge.config.tables`, the raw data's nesting bound and steps override in
  :mod:`~bridge.config.raw`;
- the run's memory and work budget: :mod:`~bridge.config.budget` (the estimate and the bounds in
  :mod:`~bridge.config.limits`); checks across sections: :mod:`~bridge.config.checks`;
- the one-line error messages: :mod:`~bridge.config.errors`.

Conventions (docs/model/world.md): cells ``(x, y)``, ``x`` east in ``0..lx-1``, ``y`` north in
``0..ly-1``; headings ``0..7`` (or names ``N, NE, E, SE, S, SW, W, NW``) clockwise from north;
moves ``l``, ``f``, ``r``.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cached_property
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, StrictInt, StrictStr, ValidationError, model_validator

from bridge.config.area import AreaSpec
from bridge.config.base import PositiveInt, SectionModel
from bridge.config.budget import RunShape, check_budget
from bridge.config.checks import (
    check_communication,
    check_interest,
    check_limited,
    check_prior_values,
    check_starts,
    check_targets,
)
from bridge.config.communication import CommunicationSpec
from bridge.config.errors import (
    FieldProblem,
    InputError,
    VehicleEvent,
    check_vehicle_events,
    describe_validation_error,
    show,
)
from bridge.config.files import read_document, shorten
from bridge.config.flight import FlightSpec
from bridge.config.learning import LearningSpec
from bridge.config.limits import MAX_DEPTH, MAX_SEED, MAX_STEPS, MAX_TEAM
from bridge.config.raw import too_deep, with_steps
from bridge.config.sensor import SensorSpec, eta_from_metres, sensor_resolved
from bridge.config.strategy import ESTIMATOR_KINDS, StrategySpec
from bridge.config.strategy_kinds import STRATEGY_KINDS
from bridge.config.sweep_width import EtaSource
from bridge.config.tables import read_mask
from bridge.config.targets import TargetsSpec
from bridge.config.team import LAYOUTS, LayoutName, LossSpec, TeamSpec
from planner.communication import CommunicationSettings
from planner.headings import MOVE_INDEX, MOVE_NAMES
from planner.uncertainty import initial_map, normalise_poc
from planner.viability import Area


class Scenario(SectionModel):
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
        return eta_from_metres(data)

    @model_validator(mode="after")
    def _fits(self) -> Scenario:
        """Check the run's estimated memory and work against the budgets, before allocating."""
        check_budget(RunShape(self.area, self.team.n_vehicles, self.steps,
                              self.strategy.estimator, self.learning, self.flight))
        return self

    @model_validator(mode="after")
    def _cross_checks(self) -> Scenario:
        """Check across sections: starts inside the area and viable, losses, priors, targets."""
        area = self.grid
        if self.area.keep_out:  # the prior is computed (and cached) only then
            check_interest(area, self.prior, self.sensor.C)
        check_starts(area, self.team, self.start_states, self.first_moves,
                     self.strategy.plan_ahead)
        n = self.team.n_vehicles
        check_vehicle_events(self.losses, "losses", n, self.steps, "each vehicle lost at most once")
        check_prior_values(self.area, self.sensor.C)
        if self.flight is not None:
            self.flight.check_team(n, self.steps)
        if self.strategy.weight == "poc" and self.area.poc is None:
            raise FieldProblem("strategy.weight", "poc", "an area.poc map with it")
        if self.strategy.estimator == "learned" and self.learning is None:
            raise FieldProblem(
                "strategy.estimator", "learned", "a [learning] section with it (mode, pi, ...)"
            )
        check_communication(self.communication, area, flown=self.flight is not None)
        if self.communication is not None:
            check_limited(self.communication_settings, self.flight, self.strategy.plan_ahead)
        check_targets(self.targets, area)
        return self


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
        return self.team.start_states(self.grid)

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
            raise InputError(f"area.poc = {show(self.area.poc)}: {err}") from None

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
        """The ``eta`` a sweep width or camera gives, with its inputs (None for an ``eta``)."""
        return sensor_resolved(self.sensor, self.flight, self.area.cell_size_m,
                               self.team.n_vehicles)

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
            data = with_steps(data, steps)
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

def load_scenario(path: str | Path, seed: int | None = None, steps: int | None = None) -> Scenario:
    """Read and validate a scenario file (``.toml``, or ``.json`` as a run folder resolves it).

    ``seed`` and ``steps`` override the file's values. The scenario's ``name`` defaults to the
    file's stem. Raises :class:`InputError` with a one-line message on any problem.
    """
    path = Path(path)
    data = read_document(path, noun="scenario", holding="a TOML or JSON scenario",
                         error=InputError)
    data.pop("resolved", None)  # derived values a run folder adds; recomputed on load
    data.setdefault("name", path.stem)
    if seed is not None:
        data["seed"] = seed
    if steps is not None:
        data = with_steps(data, steps)
    return scenario_from_dict(data, source=str(path), base_dir=path.parent)


def scenario_from_dict(
    data: Mapping[str, Any], *, source: str = "scenario", base_dir: str | Path = "."
) -> Scenario:
    """Validate a parsed scenario; ``base_dir`` resolves relative file paths (the mask)."""
    if (deep := too_deep(dict(data))) is not None:
        raise InputError(
            f"{source}: {shorten(deep)}: nested more than {MAX_DEPTH} levels deep; expected at "
            f"most {MAX_DEPTH} levels of tables and lists (the schema's deepest is 4)"
        )
    try:
        return Scenario.model_validate(dict(data), context={"base_dir": str(base_dir)})
    except ValidationError as err:
        raise InputError(f"{source}: {describe_validation_error(err, Scenario)}") from None
    except FieldProblem as err:  # raised outside pydantic's wrapping (defensive)
        raise InputError(f"{source}: {err}") from None


__all__ = [
    "ESTIMATOR_KINDS",
    "LAYOUTS",
    "MOVE_NAMES",
    "STRATEGY_KINDS",
    "InputError",
    "LayoutName",
    "Scenario",
    "VehicleEvent",
    "check_vehicle_events",
    "load_scenario",
    "read_mask",
    "scenario_from_dict",
]
