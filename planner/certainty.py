"""Certainty levels and "steps to X %": the first step at which ``1 - Z(t)/Z(0)`` reaches X.

Written once for every output (run folders, flight summaries, experiments, benchmarks).
A level counts as reached within :data:`TOLERANCE` of it: certainty is a float sum of many
cells, so a level met exactly in exact arithmetic can land a rounding error below it.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol, runtime_checkable

CERTAINTY_LEVELS: tuple[int, ...] = (50, 75, 90, 98)
"""Certainty levels (percent) whose first step every run reports (the paper's Fig. 6)."""

TOLERANCE = 1e-12
"""How far below a level (as a fraction) a certainty may fall and still count as reaching it."""


@runtime_checkable
class CertaintyRecord(Protocol):
    """A per-step record carrying its step number and the certainty after it."""

    @property
    def step(self) -> int:
        """Step number of the record."""

    @property
    def certainty(self) -> float:
        """Certainty ``1 - Z(t)/Z(0)`` at that step."""


def reaches(certainty: float, percent: float) -> bool:
    """Whether ``certainty`` (a fraction) has reached ``percent`` %, within :data:`TOLERANCE`."""
    return float(certainty) >= percent / 100.0 - TOLERANCE


def steps_to(curve: Iterable[float | CertaintyRecord], percent: float) -> int | None:
    """First step at which certainty reaches ``percent`` %, or None if it never does.

    ``curve``: certainties indexed by step (a (T+1,) array from step 0), or records with
    ``step`` and ``certainty`` (their own step numbers are reported).
    """
    for k, point in enumerate(curve):
        if isinstance(point, CertaintyRecord):
            if reaches(point.certainty, percent):
                return int(point.step)
        elif reaches(point, percent):
            return k
    return None
