"""The ``[learning]`` section: the Sec. 8 protocol (train with resets, evaluate frozen) and LM.

The learner itself is ``planner.learning``; its Levenberg-Marquardt settings are
``planner.levenberg_marquardt``'s (docs/model/learning.md).
"""

from __future__ import annotations

from pydantic import Field, StrictFloat, StrictInt, model_validator

from bridge.config.base import PositiveInt, SectionModel
from bridge.config.errors import FieldProblem
from bridge.config.limits import MAX_DAMPING, MAX_HIDDEN, MAX_LM_ITERATIONS, MAX_STEPS, MAX_WINDOW
from planner.estimators import LearningMode


class LMSpec(SectionModel):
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


class LearningSpec(SectionModel):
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
