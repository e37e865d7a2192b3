"""What every section of the scenario schema shares: the frozen base model and bounded types."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, StrictFloat, StrictInt

from bridge.config.limits import MAX_SIDE


class SectionModel(BaseModel):
    """Base of every section: unknown keys, inf and nan refused, values frozen once validated."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


Number = StrictFloat | StrictInt
"""A number given as a float or an integer (not a bool or a string)."""

PositiveInt = Annotated[StrictInt, Field(ge=1)]
Coordinate = Annotated[StrictInt, Field(ge=-MAX_SIDE, le=MAX_SIDE)]
"""A cell coordinate, bounded so numpy's int64 holds it (the area check says the rest)."""


def is_number(value: Any) -> bool:
    """Whether a raw TOML/JSON value is a number within +-1e300 (not a bool, inf or nan)."""
    return isinstance(value, int | float) and not isinstance(value, bool) and (
        -1e300 <= value <= 1e300)
