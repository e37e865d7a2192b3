"""An example strategy plug-in: greedy, but preferring to fly straight by a settable bonus.

Use it from a scenario (with the repository root on ``PYTHONPATH``)::

    [strategy]
    kind = "plugin"
    plugin = "examples.plugins.straight_bias:StraightBias"
    [strategy.settings]
    bonus = 0.05          # added to the straight move's greedy reward (1 - eta) z

A plug-in factory is called as ``Factory(setup, **strategy.settings)`` with a
:class:`bridge.build.StrategySetup` and returns an object with the planner's strategy
protocol (:class:`planner.strategies.Strategy`): ``decide(ctx, state, rng)`` gives one move
per vehicle for the whole team at once, from the arrays of the decision context.

``random_policy`` is a per-agent PettingZoo-style policy for the env-policy adapter
(``plugin = "bridge.env:PolicyStrategy"``, ``settings = {policy = "...:random_policy"}``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from bridge.build import StrategySetup
from planner.decision import DecisionContext
from planner.strategies import check_tie_break, choose_best
from planner.team import TeamState


class StraightBias:
    """Greedy reward ``(1 - eta) z(k, t)``, plus ``bonus`` for the straight move."""

    def __init__(self, setup: StrategySetup, bonus: float = 0.05) -> None:
        if not bonus >= 0:
            raise ValueError(f"bonus must be a number >= 0, got {bonus!r}")
        self.eta = setup.eta
        self.bonus = float(bonus)
        self.tie_break = check_tie_break(setup.tie_break)

    def decide(
        self, ctx: DecisionContext, state: TeamState, rng: np.random.Generator
    ) -> NDArray[np.int64]:
        """Best biased reward among the allowed moves, for every vehicle at once."""
        reward = (1.0 - self.eta) * ctx.z_k + np.array([0.0, self.bonus, 0.0])
        return choose_best(reward, ctx.allowed, self.tie_break, rng)


def random_policy(obs: dict[str, Any], agent: str, rng: np.random.Generator) -> int:
    """Draw a uniformly random move among those the observation's action mask allows."""
    allowed = np.flatnonzero(obs["action_mask"])
    return int(rng.choice(allowed)) if allowed.size else 1
