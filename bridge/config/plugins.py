"""Strategy plug-ins: what a factory is given, finding it by name or import path, and checking it.

``strategy.plugin`` names the factory either as an installed plug-in, an entry point of the
``uavsearch.strategies`` group (as pytest and flake8 find theirs), or as ``package.module:Factory``
for development. A factory is a class implementing :class:`planner.strategies.Strategy` (it has
a ``decide`` method), built as ``Factory(setup, **strategy.settings)``; anything else a path names
is refused before it is called, so ``plugin = "os:system"`` runs nothing. Naming a plug-in imports
and runs its code: a scenario from elsewhere is code from elsewhere (docs/plugins.md).
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bridge.config.errors import InputError, one_line
from planner.decision import DecisionContext
from planner.strategies import Strategy
from planner.team import TeamState
from planner.viability import Area

ENTRY_POINT_GROUP = "uavsearch.strategies"
"""The entry-point group under which installed packages add strategies by name."""


@dataclass(frozen=True)
class StrategySetup:
    """What a strategy factory is given: ``Factory(setup, **strategy.settings)``.

    ``area`` the planner's area (cells, margin, viable set); ``eta``, ``C`` the sensor;
    ``n_vehicles`` the team size; ``tie_break`` the scenario's rule; ``seed`` the scenario's
    seed (draw randomness from the ``rng`` passed to ``decide``, not from a generator of your own).
    """

    area: Area
    eta: float
    C: float
    n_vehicles: int
    tie_break: str
    seed: int


class PluginError(RuntimeError):
    """A strategy plug-in that failed while deciding; the message names the plug-in."""


class PluginStrategy:
    """A plug-in strategy, checked at every decision so a fault is reported naming it.

    The plug-in implements :class:`planner.strategies.Strategy`: ``decide(ctx, state, rng)``
    returns (n,) move indices (0 l, 1 f, 2 r) for the whole team, allowed moves only for
    live vehicles (``ctx.allowed``), any value for lost ones (1 is flown: they do not move).
    """

    def __init__(self, name: str, inner: Strategy) -> None:
        self.name = name
        self.inner = inner

    def decide(
        self, ctx: DecisionContext, state: TeamState, rng: np.random.Generator
    ) -> NDArray[np.int64]:
        """Return the plug-in's moves; a raise, a wrong shape or a barred move raise PluginError."""
        try:
            raw = self.inner.decide(ctx, state, rng)
            moves = np.asarray(raw, dtype=np.int64).reshape(-1)
        except Exception as err:
            raise PluginError(f"strategy plugin {self.name} failed in decide: "
                              f"{type(err).__name__}: {one_line(err)}") from err
        if moves.shape != (ctx.n,):
            raise PluginError(f"strategy plugin {self.name} returned {np.shape(raw)} moves, "
                              f"expected ({ctx.n},) (one per vehicle)")
        moves = np.where(ctx.alive, moves, 1)
        bad = ctx.alive & ~ctx.allowed[np.arange(ctx.n), np.clip(moves, 0, 2)]
        bad |= ctx.alive & ((moves < 0) | (moves > 2))
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise PluginError(
                f"strategy plugin {self.name} chose move {int(moves[i])} for vehicle "
                f"{int(state.ids[i])}, allowed are {np.flatnonzero(ctx.allowed[i]).tolist()} "
                "(0 l, 1 f, 2 r)")
        return moves


def build_plugin(name: str, setup: StrategySetup, settings: dict[str, Any]) -> PluginStrategy:
    """Find the factory ``name`` names, check it, and build it with ``settings``.

    Raises :class:`InputError` (one line naming ``strategy.plugin``) when it cannot be found
    or imported, is not a strategy factory, refuses the settings, or returns no ``decide``.
    """
    where = f"strategy.plugin = {name!r}"
    factory, attr = _factory(name, where)
    try:
        inner = factory(setup, **settings)
    except Exception as err:
        raise InputError(f"{where}: building it with strategy.settings = {settings} failed "
                         f"({type(err).__name__}: {one_line(err)})") from None
    if not callable(getattr(inner, "decide", None)):
        raise InputError(f"{where}: {attr}(...) returned {type(inner).__name__}, which has "
                         "no decide(ctx, state, rng) method (planner.strategies.Strategy)")
    return PluginStrategy(name, inner)


def _factory(name: str, where: str) -> tuple[Any, str]:
    """Find the checked factory ``name`` names, and the name it goes by in messages."""
    if ":" in name:
        module_name, _, attr = name.partition(":")
        try:
            module = importlib.import_module(module_name)
        except Exception as err:
            raise InputError(f"{where}: cannot import {module_name} "
                             f"({type(err).__name__}: {one_line(err)})") from None
        factory = getattr(module, attr, None)
        if not callable(factory):
            raise InputError(f"{where}: {module_name} has no callable {attr}")
    else:
        attr, factory = name, _installed(name, where)
    if not (inspect.isclass(factory) and callable(getattr(factory, "decide", None))):
        raise InputError(
            f"{where}: {attr} is {type(factory).__name__}, not a strategy factory (expected a "
            "class with a decide(ctx, state, rng) method, planner.strategies.Strategy)")
    return factory, attr


def _installed(name: str, where: str) -> Any:
    """Load the installed plug-in ``name`` (an entry point of :data:`ENTRY_POINT_GROUP`)."""
    found = entry_points(group=ENTRY_POINT_GROUP).select(name=name)
    if not found:
        known = ", ".join(sorted(installed_plugins())) or "none"
        raise InputError(f"{where}: no installed strategy plug-in of that name (entry points "
                         f"of group {ENTRY_POINT_GROUP}: {known}), nor a "
                         '"package.module:Factory"')
    point = next(iter(found))
    try:
        return point.load()
    except Exception as err:
        raise InputError(f"{where}: cannot load {point.value} "
                         f"({type(err).__name__}: {one_line(err)})") from None


def installed_plugins() -> dict[str, str]:
    """Installed strategy plug-ins by name: the entry points of :data:`ENTRY_POINT_GROUP`."""
    return {p.name: p.value for p in entry_points(group=ENTRY_POINT_GROUP)}
