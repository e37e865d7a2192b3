"""The strategy registry: the schema's kinds, the factories, labels and benchmark rows."""

from __future__ import annotations

import pytest

from bridge.build import build_search, strategy_label
from bridge.config.scenario import InputError, scenario_from_dict
from bridge.config.strategy_kinds import (
    BENCHMARK_STRATEGIES,
    REGISTRY,
    STRATEGY_KINDS,
    StrategyKind,
)
from bridge.studies.benchmark import STRATEGIES
from planner.simulation import run_search
from planner.strategies import GreedyStrategy


def scenario(strategy: dict) -> dict:
    return {"name": "reg", "seed": 3, "steps": 12, "area": {"lx": 6, "ly": 5},
            "sensor": {"eta": 0.5, "C": 0.02}, "team": {"count": 2, "layout": "south-edge"},
            "strategy": strategy}


def test_the_schema_names_the_registry_kinds() -> None:
    assert STRATEGY_KINDS == ("greedy", "cooperative", "random", "lawnmower", "claims",
                              "sequential", "plugin")
    with pytest.raises(InputError) as err:
        scenario_from_dict(scenario({"kind": "smart"}))
    assert str(err.value) == ('scenario: strategy.kind = "smart": expected one of: "greedy", '
                              '"cooperative", "random", "lawnmower", "claims", "sequential", '
                              '"plugin"')


def test_the_benchmark_rows_are_the_suite_s() -> None:
    assert BENCHMARK_STRATEGIES == STRATEGIES


@pytest.mark.parametrize(("strategy", "label"), [
    ({"kind": "greedy"}, "greedy"),
    ({"kind": "greedy", "plan_ahead": 2}, "greedy-q2"),
    ({"kind": "cooperative"}, "cooperative-uniform"),
    ({"kind": "cooperative", "estimator": "alone", "plan_ahead": 3}, "cooperative-alone-q3"),
    ({"kind": "claims"}, "claims-d3"),
    ({"kind": "sequential", "depth": 2, "plan_ahead": 2}, "sequential-d2-q2"),
    ({"kind": "lawnmower"}, "lawnmower"),
])
def test_labels(strategy: dict, label: str) -> None:
    assert strategy_label(scenario_from_dict(scenario(strategy))) == label


def test_one_registry_entry_adds_a_strategy(monkeypatch: pytest.MonkeyPatch) -> None:
    """A new kind (here greedy under another name) needs its entry and nothing else."""
    monkeypatch.setitem(REGISTRY, "eager", StrategyKind(
        lambda o, s, e: GreedyStrategy(s.eta, o.tie_break)))
    eager = scenario_from_dict(scenario({"kind": "eager"}))
    assert strategy_label(eager) == "eager"

    def certainty(data: object) -> list[float]:
        parts = build_search(data)  # type: ignore[arg-type]
        return [r.certainty for r in run_search(parts.team, parts.z_prior, parts.strategy,
                                                parts.params, parts.rng, parts.steps)]

    assert certainty(eager) == certainty(scenario_from_dict(scenario({"kind": "greedy"})))
    with pytest.raises(InputError, match="no depth unless kind"):
        scenario_from_dict(scenario({"kind": "eager", "depth": 2}))
