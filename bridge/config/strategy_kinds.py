"""The strategy registry: every ``strategy.kind``, its factory, the settings it takes, its label.

A built-in strategy takes two edits: its planner module, and one entry in :data:`REGISTRY`. The
schema accepts the registry's kinds (:mod:`bridge.config.strategy`), :func:`bridge.build.
build_strategy` calls the entry's factory, tables name runs by its label, and the benchmark suite
takes its rows from :data:`BENCHMARK_STRATEGIES`. Strategies from elsewhere come in as
``kind = "plugin"`` (:mod:`bridge.config.plugins`). What the strategies do:
docs/model/baselines.md.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from bridge.config.plugins import StrategySetup, build_plugin
from planner.claims import ClaimsStrategy, SequentialStrategy
from planner.estimators import OccupancyEstimator
from planner.lookahead import LookaheadStrategy
from planner.strategies import (
    CooperativeStrategy,
    GreedyStrategy,
    LawnMowerStrategy,
    RandomStrategy,
    Strategy,
    TieBreak,
)


class StrategyOptions(Protocol):
    """The ``[strategy]`` settings a factory reads (as :mod:`bridge.config.strategy` holds them)."""

    @property
    def kind(self) -> str:
        """The registry's kind."""
        ...

    @property
    def tie_break(self) -> TieBreak:
        """``random`` (seeded) or ``first``."""
        ...

    @property
    def plan_ahead(self) -> int:
        """Steps decided ahead, q."""
        ...

    @property
    def lookahead_depth(self) -> int:
        """Moves scored ahead by a look-ahead kind."""
        ...

    @property
    def estimator_kind(self) -> str | None:
        """The occupancy estimator a kind that takes one uses."""
        ...

    @property
    def plugin(self) -> str | None:
        """A plug-in's name or ``package.module:Factory``."""
        ...

    @property
    def settings(self) -> dict[str, Any]:
        """A plug-in's own settings."""
        ...


Factory = Callable[[StrategyOptions, StrategySetup, OccupancyEstimator | None], Strategy]
"""A kind's factory: ``(options, setup, estimator) -> Strategy`` (the estimator of a kind that
takes one, else None)."""


def _label(o: StrategyOptions) -> str:
    """Name a run by default: the kind, its estimator, and ``-q`` for plan-ahead."""
    label = o.kind if o.estimator_kind is None else f"{o.kind}-{o.estimator_kind}"
    return label if o.plan_ahead == 1 else f"{label}-q{o.plan_ahead}"


@dataclass(frozen=True)
class StrategyKind:
    """One registry entry: a kind's factory and which ``[strategy]`` settings it takes.

    ``estimator``: takes ``strategy.estimator``; ``depth``: takes ``strategy.depth``;
    ``poc_weight``: takes ``weight = "poc"`` (with ``plan_ahead = 1``); ``plugin``: takes
    ``strategy.plugin`` and ``strategy.settings``; ``label``: its name in tables;
    ``benchmark``: its rows in the benchmark suite, ``(name, extra [strategy] keys)`` (None:
    one row named by the kind).
    """

    build: Factory
    estimator: bool = False
    depth: bool = False
    poc_weight: bool = False
    plugin: bool = False
    label: Callable[[StrategyOptions], str] = _label
    benchmark: tuple[tuple[str, dict[str, Any]], ...] | None = None


def _greedy(o: StrategyOptions, s: StrategySetup, e: OccupancyEstimator | None) -> Strategy:
    """Eq. 7's greedy choice; with ``plan_ahead = q > 1`` every ``q``-move sequence is scored."""
    if o.plan_ahead > 1:
        return LookaheadStrategy(s.eta, o.plan_ahead, e, o.tie_break)
    return GreedyStrategy(s.eta, o.tie_break)


def _cooperative(o: StrategyOptions, s: StrategySetup, e: OccupancyEstimator | None) -> Strategy:
    """Eq. 8's cooperative choice with its occupancy estimator (look-ahead when ``q > 1``)."""
    if o.plan_ahead > 1:
        return LookaheadStrategy(s.eta, o.plan_ahead, e, o.tie_break)
    if e is None:  # excluded: cooperative always has an estimator kind
        raise ValueError("a cooperative strategy needs an estimator")
    return CooperativeStrategy(s.eta, e, o.tie_break)


def _plugin(o: StrategyOptions, s: StrategySetup, e: OccupancyEstimator | None) -> Strategy:
    """Build the plug-in ``strategy.plugin`` names, with ``strategy.settings``."""
    return build_plugin(o.plugin or "", s, dict(o.settings))


def _depth_label(o: StrategyOptions) -> str:
    """Name a look-ahead by its kind and ``-d`` its depth (then ``-q`` for plan-ahead)."""
    label = f"{o.kind}-d{o.lookahead_depth}"
    return label if o.plan_ahead == 1 else f"{label}-q{o.plan_ahead}"


def _plugin_label(o: StrategyOptions) -> str:
    """Name a plug-in ``plugin-`` and its factory's (or installed plug-in's) name."""
    return f"plugin-{(o.plugin or '').rpartition(':')[2]}"


REGISTRY: dict[str, StrategyKind] = {
    "greedy": StrategyKind(_greedy, poc_weight=True,
                           benchmark=(("greedy", {}), ("greedy-q2", {"plan_ahead": 2}))),
    "cooperative": StrategyKind(_cooperative, estimator=True, poc_weight=True,
                                benchmark=(("cooperative", {"estimator": "uniform"}),)),
    "random": StrategyKind(lambda o, s, e: RandomStrategy()),
    "lawnmower": StrategyKind(lambda o, s, e: LawnMowerStrategy(s.area)),
    "claims": StrategyKind(lambda o, s, e: ClaimsStrategy(s.eta, o.lookahead_depth, o.tie_break),
                           depth=True, label=_depth_label,
                           benchmark=(("claims", {"depth": 3}),)),
    "sequential": StrategyKind(
        lambda o, s, e: SequentialStrategy(s.eta, o.lookahead_depth, o.tie_break),
        depth=True, label=_depth_label, benchmark=(("sequential", {"depth": 3}),)),
    "plugin": StrategyKind(_plugin, plugin=True, label=_plugin_label, benchmark=()),
}
"""Every ``strategy.kind`` in the order the schema names them: the paper's two (Eqs. 7-8), the
baselines, the claims look-ahead (``planner.claims``), its centralised sequential reference, and
a plug-in (``strategy.plugin``)."""

STRATEGY_KINDS: tuple[str, ...] = tuple(REGISTRY)
"""Values accepted by ``strategy.kind``."""


def kinds_taking(setting: str) -> tuple[str, ...]:
    """Give the kinds whose entry takes ``setting`` (``estimator``, ``depth``, ``poc_weight``)."""
    return tuple(k for k, entry in REGISTRY.items() if getattr(entry, setting))


def quoted(kinds: tuple[str, ...], sep: str = " or ") -> str:
    """Quote kinds for the schema's messages: ``("a", "b")`` -> ``"a" or "b"``."""
    return sep.join(f'"{k}"' for k in kinds)


def _benchmark_rows() -> dict[str, dict[str, Any]]:
    """Collect the benchmark suite's built-in rows, as ``[strategy]`` tables, in registry order."""
    rows: dict[str, dict[str, Any]] = {}
    for kind, entry in REGISTRY.items():
        for name, extra in ((kind, {}),) if entry.benchmark is None else entry.benchmark:
            rows[name] = {"kind": kind, **extra}
    return rows


BENCHMARK_STRATEGIES: dict[str, dict[str, Any]] = _benchmark_rows()
"""Built-in strategies by benchmark name, as ``[strategy]`` tables (``uavsearch benchmark``)."""
