"""The ``[strategy]`` section: how each vehicle picks its next move.

The kinds, and which settings each takes, come from the registry
(:mod:`bridge.config.strategy_kinds`), so the schema names whatever the registry holds.
"""

from __future__ import annotations

from typing import Any, Literal, get_args

from pydantic import Field, StrictInt, StrictStr, field_validator, model_validator

from bridge.config.base import SectionModel
from bridge.config.errors import FieldProblem
from bridge.config.strategy_kinds import REGISTRY, STRATEGY_KINDS, kinds_taking, quoted
from planner.strategies import TieBreak

EstimatorKind = Literal["alone", "uniform", "learned"]
ESTIMATOR_KINDS: tuple[EstimatorKind, ...] = get_args(EstimatorKind)
"""Values accepted by ``strategy.estimator`` (used by ``kind = "cooperative"`` only)."""

LOOKAHEAD_KINDS: tuple[str, ...] = kinds_taking("depth")
"""Kinds that take ``strategy.depth`` (moves scored ahead)."""

_KINDS = "one of: " + quoted(STRATEGY_KINDS, ", ")


class StrategySpec(SectionModel):
    """``[strategy]``: how each vehicle picks its next move."""

    kind: StrictStr = Field(description=_KINDS)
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
        description=f"an integer 1..6 (moves scored ahead; kind {quoted(LOOKAHEAD_KINDS)}, "
        "default 3)",
    )
    plugin: StrictStr | None = Field(
        default=None, pattern=r"^([A-Za-z_][\w.]*:[A-Za-z_]\w*|[A-Za-z0-9_][\w.-]*)$",
        description='an installed plug-in\'s name or "package.module:Factory" (kind = "plugin"):'
        " a strategy class built as Factory(setup, **strategy.settings)",
    )
    settings: dict[str, Any] = Field(
        default_factory=dict, description="a table of the plug-in's own settings (kind = plugin)"
    )
    weight: Literal["uniform", "poc"] = Field(
        default="uniform", description='one of "uniform" or "poc" (rewards times the cell\'s '
        "containment probability, needs area.poc; "
        f"{' or '.join(kinds_taking('poc_weight'))}, plan_ahead = 1)",
    )

    @field_validator("kind")
    @classmethod
    def _known_kind(cls, value: str) -> str:
        """Accept only a kind the registry holds."""
        if value not in REGISTRY:
            raise FieldProblem("", value, _KINDS)
        return value

    @model_validator(mode="after")
    def _settings_of_kind(self) -> StrategySpec:
        """Refuse settings the kind does not take: estimator, depth, plugin and its settings."""
        entry = REGISTRY[self.kind]
        if self.estimator is not None and not entry.estimator:
            raise FieldProblem("estimator", self.estimator,
                               f"no estimator unless kind = {quoted(kinds_taking('estimator'))}")
        if self.depth is not None and not entry.depth:
            raise FieldProblem("depth", self.depth,
                               f"no depth unless kind = {quoted(LOOKAHEAD_KINDS)}")
        plugin = quoted(kinds_taking("plugin"))
        if (self.plugin is None) == entry.plugin:
            raise FieldProblem(
                "plugin", self.plugin, f'a "package.module:Factory" exactly when kind = {plugin}'
            )
        if self.settings and not entry.plugin:
            raise FieldProblem("settings", self.settings, f"no settings unless kind = {plugin}")
        if self.weight == "poc" and (not entry.poc_weight or self.plan_ahead > 1):
            raise FieldProblem("weight", "poc", " or ".join(kinds_taking("poc_weight"))
                               + " with plan_ahead = 1")
        return self

    @property
    def lookahead_depth(self) -> int:
        """Moves scored ahead by the claims and sequential kinds (default 3)."""
        return 3 if self.depth is None else self.depth

    @property
    def estimator_kind(self) -> str | None:
        """The estimator used (the default ``uniform`` for cooperative), or None."""
        if not REGISTRY[self.kind].estimator:
            return None
        return self.estimator or "uniform"
