"""The one scenario -> planner factory: every runner builds its search here, so none can drift.

Grid runs, flown runs and experiments all call :func:`build_search`, which returns the team at
``t = 0``, the a priori map, the strategy (the look-ahead when ``plan_ahead > 1``), its occupancy
estimator, the scheduled losses, the targets' tracker and the Sec. 8 protocol.

Random streams (reproducible from ``scenario.seed`` alone): one generator makes every planner
draw, in this order: a learned estimator's initial weights, then the training phase (if any),
then every decision's tie breaks and random moves; a second stream, spawned from the same seed,
draws the targets' sensor readings, so adding targets leaves the vehicles' paths unchanged; a
third, spawned with it, draws the messages lost under limited ``[communication]`` (perfect
communication draws nothing from it, and takes the shared-map path of ``run_search``).

``[learning]`` means the Sec. 8 protocol in every runner: a training phase of ``n_train`` steps
on the grid (learning on, the reset rule; skipped when the strategy has nothing to learn), then
the search itself, ``n_eval`` steps from the same start states on a fresh map with learning off.
The training phase is grid-only in flown runs too: the networks learn the planner's occupancy
statistics, which do not need flying (and flying them would cost minutes per run).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bridge.config.plugins import PluginError, PluginStrategy, StrategySetup
from bridge.config.scenario import Scenario
from bridge.config.strategy_kinds import REGISTRY
from planner.communication import Communication
from planner.distances import reachable_cells
from planner.estimators import AloneEstimator, OccupancyEstimator, UniformCompetitorEstimator
from planner.evidential import SensorBPA
from planner.protocol import ProtocolSettings, TrainStep, train
from planner.strategies import PocWeightedStrategy, Strategy
from planner.targets import DetectionModel, TargetTracker
from planner.team import TeamState, make_team
from planner.team_step import Loss, SearchParams


@dataclass
class SearchParts:
    """Everything a runner needs to drive one search of a scenario (fresh objects per call).

    ``team``: the team at ``t = 0`` with its first queue; ``z_prior``: (lx, ly) a priori map
    before the start scan; ``steps``: the search's length (``learning.n_eval`` with a protocol);
    ``protocol``: the Sec. 8 phases, None without ``[learning]``; ``rng`` the planner's
    generator and ``sense_rng`` the targets' sensor stream; ``communication`` the
    ``[communication]`` settings with their own stream (None without the section);
    ``containment``: the normalised POC map of the metrics' POS column (None without one).
    """

    team: TeamState
    z_prior: NDArray[np.float64]
    params: SearchParams
    strategy: Strategy
    estimator: OccupancyEstimator | None
    losses: tuple[Loss, ...]
    targets: TargetTracker | None
    protocol: ProtocolSettings | None
    steps: int
    rng: np.random.Generator
    sense_rng: np.random.Generator
    communication: Communication | None = None
    containment: NDArray[np.float64] | None = None
    trained: list[TrainStep] | None = None

    def train(self) -> list[TrainStep]:
        """Run the protocol's training phase once (if any), freezing a learned estimator.

        Later calls return the same steps without training again.
        """
        if self.trained is None:
            self.trained = [] if self.protocol is None else train(
                self.team.copy(), self.z_prior, self.strategy, self.params, self.rng,
                self.protocol, self.estimator, self.communication)
        return self.trained

    @property
    def copies(self) -> int:
        """OCL network copies made so far (0 for any other estimator)."""
        return int(getattr(self.estimator, "copies", 0))


def build_search(scenario: Scenario) -> SearchParts:
    """Build the search of ``scenario``: team, map, strategy, estimator, losses, targets, phases."""
    seeds = np.random.SeedSequence(scenario.seed)
    rng = np.random.default_rng(seeds)
    sense_seed, comm_seed = seeds.spawn(2)  # the first child is the one spawn(1) would give
    sense_rng = np.random.default_rng(sense_seed)
    settings = scenario.communication_settings
    communication = None if settings is None else Communication(
        settings, np.random.default_rng(comm_seed))
    estimator = build_estimator(scenario, rng)
    protocol = build_protocol(scenario, estimator)
    return SearchParts(
        team=build_team(scenario),
        z_prior=scenario.initial_map(),
        params=SearchParams(scenario.grid, scenario.sensor.eta, scenario.sensor.C),
        strategy=build_strategy(scenario, estimator),
        estimator=estimator,
        losses=tuple(Loss(loss.vehicle, loss.step) for loss in scenario.losses),
        targets=build_targets(scenario),
        protocol=protocol,
        steps=scenario.steps if protocol is None else protocol.n_eval,
        rng=rng,
        sense_rng=sense_rng,
        communication=communication,
        containment=scenario.containment,
    )


def build_team(scenario: Scenario) -> TeamState:
    """Build the team at ``t = 0``: start states, first moves, a queue of ``plan_ahead``."""
    x, y, o = scenario.start_states
    return make_team(scenario.grid, x, y, o, first_moves=scenario.first_moves,
                     plan_ahead=scenario.strategy.plan_ahead)


def build_estimator(scenario: Scenario, rng: np.random.Generator) -> OccupancyEstimator | None:
    """Build the occupancy estimator of a cooperative strategy (None for the others).

    ``"learned"`` builds a :class:`planner.learning.LearnedEstimator` from ``[learning]`` (mode,
    hidden units, pi, alpha, LM settings), its initial weights drawn from ``rng``.
    """
    kind = scenario.strategy.estimator_kind
    if kind is None:
        return None
    if kind == "alone":
        return AloneEstimator()
    if kind == "uniform":
        return UniformCompetitorEstimator()
    from planner.learning import LearnedEstimator, LearningSettings  # imports torch
    from planner.levenberg_marquardt import LMSettings

    learning = scenario.learning
    if learning is None:  # refused by the schema: "learned" needs [learning]
        raise ValueError("strategy.estimator = learned needs a [learning] section")
    settings = LearningSettings(
        mode=learning.mode, hidden=learning.hidden, pi=learning.pi, alpha=learning.alpha,
        lm=LMSettings(**learning.lm.model_dump()),
    )
    return LearnedEstimator(scenario.team.n_vehicles, settings, rng)


def build_strategy(scenario: Scenario, estimator: OccupancyEstimator | None) -> Strategy:
    """Build ``[strategy]`` as a planner strategy (``estimator`` from :func:`build_estimator`).

    The kind's factory is the registry's (:mod:`bridge.config.strategy_kinds`); greedy and
    cooperative with ``plan_ahead = q > 1`` score every ``q``-move sequence
    (:class:`~planner.lookahead.LookaheadStrategy`). ``weight = "poc"`` wraps it last.
    """
    st = scenario.strategy
    setup = StrategySetup(scenario.grid, scenario.sensor.eta, scenario.sensor.C,
                          scenario.team.n_vehicles, st.tie_break, scenario.seed)
    inner = REGISTRY[st.kind].build(st, setup, estimator)
    if st.weight == "poc" and scenario.poc is not None:
        return PocWeightedStrategy(inner, scenario.grid, scenario.poc)
    return inner


def area_report(scenario: Scenario) -> dict[str, Any] | None:
    """Report what a place leaves out: blocked, wasted, unreachable cells, POC lost (or None).

    ``unreachable_cells``: cells of interest no vehicle can enter from the start states, where
    completeness (Prop. 1) cannot hold; ``poc_outside_share``: POC mass dropped on cells of no
    interest or blocked ones before normalising.
    """
    placed = scenario.area.placed
    if placed is None and not scenario.area.poc:
        return None
    interest = scenario.prior > scenario.sensor.C
    reach = reachable_cells(scenario.grid, *scenario.start_states)
    lost = np.argwhere(interest & ~reach)
    out: dict[str, Any] = {
        "cells": scenario.grid.n_cells,
        "cells_of_interest": int(interest.sum()),
        "unreachable_cells": [[int(a), int(b)] for a, b in lost],
        "poc_outside_share": scenario.poc_outside_share,
    }
    if placed is not None:
        out.update(rotation_deg=placed.rotation_deg, origin_lat=placed.origin_lat,
                   origin_lon=placed.origin_lon, blocked_cells=len(placed.blocked),
                   cells_outside_polygon=placed.wasted_cells(float(scenario.area.min_share)))
    return out


def build_targets(scenario: Scenario) -> TargetTracker | None:
    """Build the ground-truth targets' tracker (evidential map, confirmations), or None."""
    t = scenario.targets
    if t is None:
        return None
    cells = np.array(t.cells, dtype=np.int64).reshape(-1, 2)
    m_e = 1.0 - scenario.sensor.eta if t.m_e is None else t.m_e
    return TargetTracker(
        area=scenario.grid, tx=cells[:, 0], ty=cells[:, 1],
        model=DetectionModel(t.p_detect, t.p_false_alarm), bpa=SensorBPA.of(t.m_f, m_e),
        confirm_belief=t.confirm_belief, z0=scenario.prior,
    )


def build_protocol(
    scenario: Scenario, estimator: OccupancyEstimator | None
) -> ProtocolSettings | None:
    """Build the Sec. 8 phases of a scenario with ``[learning]`` (None without one).

    A strategy with nothing to learn (no learned estimator) skips the training phase.
    """
    learning = scenario.learning
    if learning is None:
        return None
    learns = estimator is not None and hasattr(estimator, "learning")
    return ProtocolSettings(n_train=learning.n_train if learns else 0, n_eval=learning.n_eval,
                            reset_after_visits=learning.reset_after_visits)


def strategy_label(scenario: Scenario) -> str:
    """Short name of the strategy for tables: the learning mode, else the registry's label."""
    st = scenario.strategy
    if st.estimator_kind == "learned" and scenario.learning is not None:
        return scenario.learning.mode
    return REGISTRY[st.kind].label(st)


__all__ = [
    "PluginError",
    "PluginStrategy",
    "SearchParts",
    "StrategySetup",
    "area_report",
    "build_estimator",
    "build_protocol",
    "build_search",
    "build_strategy",
    "build_targets",
    "build_team",
    "strategy_label",
]
