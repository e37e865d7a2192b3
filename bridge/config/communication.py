"""The ``[communication]`` section: radio range, loss, delay, relaying and the ground station.

Ranges are given in cells (grid runs) or metres (flown runs, decided from flown positions by
``bridge.loop.radio``); the planner's model is ``planner.communication``.
"""

from __future__ import annotations

import math
from typing import Literal, Self

from pydantic import Field, StrictFloat, StrictInt, field_validator, model_validator

from bridge.config.base import SectionModel
from bridge.config.errors import FieldProblem, show
from planner.communication import CommunicationSettings, GroundStation


class _Ranged(SectionModel):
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
