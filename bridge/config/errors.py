"""The schema's errors: one line naming the field path, the value given and what is accepted."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any, Protocol


class ScenarioError(ValueError):
    """A scenario the schema refuses; one-line message naming field, value and what is accepted."""


class FieldProblem(ValueError):
    """A check that failed: ``path`` relative to where pydantic raised it ("" = that field)."""

    def __init__(self, path: str, value: Any, accepted: str) -> None:
        super().__init__(f"{path} = {show(value)}: expected {accepted}")
        self.path = path
        self.value = value
        self.accepted = accepted


class VehicleEvent(Protocol):
    """A scheduled event of one vehicle (a ``[[losses]]`` or ``[[flight.failures]]`` entry)."""

    @property
    def vehicle(self) -> int:
        """The vehicle's id."""
        ...

    @property
    def step(self) -> int:
        """The step (>= 1) at which it happens."""
        ...


def check_vehicle_events(
    events: Sequence[VehicleEvent], where: str, n: int, steps: int, once: str
) -> None:
    """Check scheduled events against the team and run: ids ``0..n-1``, one per vehicle, steps.

    ``where`` names the list in messages (``losses``, ``flight.failures``); ``once`` is what
    is accepted when a vehicle appears twice. Raises the schema's field error for the first.
    """
    seen: set[int] = set()
    for i, event in enumerate(events):
        if event.vehicle >= n:
            raise FieldProblem(
                f"{where}[{i}].vehicle", event.vehicle, f"a vehicle id 0..{n - 1}"
            )
        if event.vehicle in seen:
            raise FieldProblem(f"{where}[{i}].vehicle", event.vehicle, once)
        if event.step > steps:
            raise FieldProblem(f"{where}[{i}].step", event.step, f"a step 1..{steps} (steps)")
        seen.add(event.vehicle)


def show(value: Any) -> str:
    """Render a value given in a scenario shortly, TOML-like."""
    try:
        text = json.dumps(value, default=str)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
