"""The ``[team]`` section and ``[[losses]]``: how many vehicles, where they start, when lost.

Conventions (docs/model/world.md): cells ``(x, y)``; headings ``0..7`` (or names ``N, NE, E, SE,
S, SW, W, NW``) clockwise from north; moves ``l``, ``f``, ``r``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, StrictInt, field_validator, model_validator

from bridge.config.base import Coordinate, PositiveInt, SectionModel
from bridge.config.errors import FieldProblem, InputError
from bridge.config.limits import MAX_STEPS, MAX_TEAM
from planner.headings import HEADING_NAMES, MOVE_NAMES, MoveName
from planner.layouts import south_edge_layout
from planner.viability import Area

LayoutName = Literal["south-edge"]
_Cells = NDArray[np.int64]
LAYOUTS: dict[LayoutName, Callable[[Area, int], tuple[_Cells, _Cells, _Cells]]] = {
    "south-edge": south_edge_layout
}
"""Values accepted by ``team.layout``, each ``(area, n) -> (x, y, o)``: ``south-edge`` spreads
the vehicles evenly along the southern row (``y = 0``) heading north (the paper's Figs. 8-9).
Its keys are checked against :data:`LayoutName` by mypy and by ``tests/test_scenario.py``."""


class StartState(SectionModel):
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


class TeamSpec(SectionModel):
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
            raise InputError("team.count: missing")
        return self.count

    def start_states(self, area: Area) -> tuple[_Cells, _Cells, _Cells]:
        """Start cells and headings ``(x, y, o)``, each (n,) int64, in vehicle-id order."""
        if self.starts is not None:
            s = self.starts
            return (
                np.array([v.x for v in s], dtype=np.int64),
                np.array([v.y for v in s], dtype=np.int64),
                np.array([v.heading for v in s], dtype=np.int64),
            )
        layout = LAYOUTS[self.layout or "south-edge"]
        return layout(area, self.n_vehicles)


class LossSpec(SectionModel):
    """``[[losses]]``: vehicle ``vehicle`` (its id) is lost at step ``step``."""

    vehicle: StrictInt = Field(ge=0, le=MAX_TEAM, description="a vehicle id 0..team.count-1")
    step: StrictInt = Field(
        ge=1, le=MAX_STEPS, description="an integer step 1..steps at which it is lost"
    )
