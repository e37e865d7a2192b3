"""The ``[targets]`` section: ground-truth target cells and the sensor's detection model.

The evidential map and confirmations are ``planner.targets`` and ``planner.evidential``
(docs/model/rewards.md, the paper's Appendix).
"""

from __future__ import annotations

from pydantic import Field, StrictFloat, model_validator

from bridge.config.base import Coordinate, SectionModel
from bridge.config.errors import FieldProblem
from bridge.config.limits import MAX_TEAM
from planner.targets import DEFAULT_CONFIRM_BELIEF


class TargetsSpec(SectionModel):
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
