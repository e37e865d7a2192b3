"""The cellular search as a PettingZoo ``ParallelEnv``: ``parallel_env(scenario, **overrides)``.

Agents are ``"uav_k"`` (``k`` the scenario's vehicle id). ``possible_agents`` holds every
vehicle; ``agents`` the live ones still searching: a scheduled loss removes its agent
(terminated) from the step before its loss takes effect, as ``uavsearch run`` does.

Timing is the paper's q = 1 (docs/model/timing.md): the observation of step ``t`` shows the map
``z(t)`` and every vehicle's cell at ``t+1``; the action given at step ``t`` is the move
``t+1 -> t+2``. ``step`` then flies every vehicle to its ``t+1`` cell and scans it.

Action: ``Discrete(3)``, 0 l, 1 f, 2 r (docs/model/world.md, "Headings and moves"). Only viable
moves are allowed; the observation's ``action_mask`` (int8, 3) marks them, and an action it bars, or
an action missing for a live agent or given for one that is not live, raises ``ValueError``. The
action space's ``sample()`` without a mask draws among the agent's allowed moves, so PettingZoo's
seed test (which samples without masks) plays valid moves only.

Observation (a dict): ``action_mask``; ``observation`` with
``state`` (6,) int64 ``[x(t), y(t), o(t), x(t+1), y(t+1), o(t+1)]`` (cells in the flyable frame,
headings 0..7 clockwise from north); ``map`` (w, w) float64 ``z(t)`` in the window of side
``window`` centred on the ``t+1`` cell, indexed ``[dx, dy]`` (east, north), 0 outside the area;
``vehicles`` (w, w) int64: other live vehicles' ``t+1`` cells in that window (so ``range`` is
``window // 2`` cells, Chebyshev). ``state()`` is the global state for centralised critics:
``z(t)`` flattened (lx * ly), then per vehicle ``x(t+1), y(t+1), o(t+1), alive``.

Reward of an agent at step ``t`` (docs/model/agents.md, "Rewards"): its share of the uncertainty
removed by the scan at ``t+1``, Eq. 7 with the true occupancy, ``z(c, t) (1 - eta**m) / m`` for the
``m`` vehicles scanning its cell ``c`` (0 in margin cells). The shares of one step sum to
``Z(t) - Z(t+1)``; the start scan at ``t = 0`` is nobody's reward.

Episode end: every agent is terminated when the certainty reaches ``target`` (an override,
default 0.98, the highest level runs report; None: never) and truncated after the scenario's
``steps``.

Flown (a ``[flight]`` section): ``step`` flies the step with JSBSim through
:class:`bridge.loop.closed_loop.FlownWorld`, the loop ``uavsearch run`` flies, with the agents'
moves as the decision. The map is updated from the flown scans only, and rewards are each
agent's share of what its flown scans removed (:func:`bridge.loop.sensing.scan_shares`; with a
footprint every cell it saw counts). The next observation starts from the flown cells and
headings (an aircraft off plan re-planned from where it is). An aircraft lost in flight (crash,
stall, NaN, left the area) is terminated and leaves ``agents``. ``env.world.log`` holds the
flight so far (:meth:`~bridge.loop.flight_log.FlightLog.record`). The fleet is released by
``close()``, by the next ``reset()``, and when flying a step raises; an action refused as
invalid changes nothing and leaves the env usable.

Seeding: ``reset(seed=s)`` runs the scenario with seed ``s``; ``reset()`` uses the scenario's
seed. The env itself draws nothing; ``env.np_random`` is the run's planner generator (as
built by :func:`bridge.build.build_search`), which :func:`strategy_actions` uses so that a
built-in strategy driven through the env equals ``uavsearch run`` draw for draw.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from bridge.build import SearchParts, StrategySetup, build_search
from bridge.config.scenario import InputError, Scenario, load_scenario
from bridge.loop.closed_loop import FlownWorld
from bridge.loop.preflight import FlightProfile, preflight
from planner.certainty import reaches
from planner.decision import DecisionContext
from planner.headings import MOVE_NAMES
from planner.simulation import GridWorld, StepEvent, World
from planner.strategies import Strategy
from planner.team import TeamState

Obs = dict[str, Any]
Infos = dict[str, dict[str, Any]]

DEFAULT_WINDOW = 7
"""Side of the local map window (cells), odd."""

DEFAULT_TARGET = 0.98
"""Certainty at which every agent is terminated, by default."""


def agent_name(vehicle_id: int) -> str:
    """PettingZoo agent name of a vehicle id (docs/model/agents.md, "Names")."""
    return f"uav_{vehicle_id}"


def local_observations(
    ctx: DecisionContext, state: TeamState, window: int
) -> dict[int, Obs]:
    """Observation of every live vehicle at step ``t`` (module docstring), keyed by index.

    ``ctx`` is the q = 1 decision context of step ``t`` (its ``x, y, o`` are the ``t+1``
    states, ``z_map`` is ``z(t)``); ``state`` the team at ``t``.
    """
    area = ctx.area
    r = window // 2
    pad = area.margin + 1 + r
    zp = np.pad(ctx.z_map, pad)
    occ = np.zeros_like(zp, dtype=np.int64)
    alive = ctx.alive
    np.add.at(occ, (ctx.x[alive] + pad, ctx.y[alive] + pad), 1)
    offs = np.arange(-r, r + 1)
    out: dict[int, Obs] = {}
    for i in np.flatnonzero(alive):
        ix = ctx.x[i] + pad + offs[:, None]
        iy = ctx.y[i] + pad + offs[None, :]
        others = occ[ix, iy].copy()
        others[r, r] -= 1
        st = np.array([state.x[i], state.y[i], state.o[i], ctx.x[i], ctx.y[i], ctx.o[i]],
                      dtype=np.int64)
        out[int(i)] = {
            "observation": {"state": st, "map": zp[ix, iy].copy(), "vehicles": others},
            "action_mask": ctx.allowed[i].astype(np.int8),
        }
    return out


class MaskedDiscrete(spaces.Discrete):
    """``Discrete(3)`` whose unmasked ``sample()`` draws among the agent's allowed moves now."""

    def __init__(self, current_mask: Callable[[], NDArray[np.int8]]) -> None:
        super().__init__(3)
        self.current_mask = current_mask

    def sample(
        self, mask: NDArray[np.int8] | None = None, probability: NDArray[np.int8] | None = None
    ) -> np.int64:
        """Draw a move allowed by ``mask`` (default: the agent's current action mask)."""
        if mask is None and probability is None:
            mask = self.current_mask()
        return super().sample(mask=mask, probability=probability)


class SearchEnv(ParallelEnv[str, Obs, int]):
    """The cellular search of one scenario as a PettingZoo parallel environment."""

    metadata = {"name": "uavsearch_v0", "render_modes": []}  # noqa: RUF012 (PettingZoo's API)

    def __init__(
        self,
        scenario: Scenario,
        *,
        window: int = DEFAULT_WINDOW,
        target: float | None = DEFAULT_TARGET,
    ) -> None:
        if scenario.strategy.plan_ahead != 1:
            raise InputError(f"{scenario.name}: strategy.plan_ahead = "
                             f"{scenario.strategy.plan_ahead}: expected 1 (the env's timing "
                             "is q = 1)")
        if window < 1 or window % 2 == 0:
            raise InputError(f"window = {window}: expected an odd number of cells >= 1")
        if target is not None and not 0.0 < target <= 1.0:
            raise InputError(f"target = {target}: expected a certainty in (0, 1] or None")
        self.scenario = scenario
        self.window = window
        self.target = target
        self.profile: FlightProfile | None = (
            None if scenario.flight is None else preflight(scenario, source=scenario.name))
        self.world: World | None = None
        n = scenario.team.n_vehicles
        self.possible_agents = [agent_name(k) for k in range(n)]
        self.agents: list[str] = []
        area = scenario.grid
        m = area.margin
        lo = np.array([-m, -m, 0, -m, -m, 0], dtype=np.int64)
        hi = np.array([area.lx + m - 1, area.ly + m - 1, 7] * 2, dtype=np.int64)
        w = (window, window)
        obs_space = spaces.Dict({
            "observation": spaces.Dict({
                "state": spaces.Box(lo, hi, dtype=np.int64),
                "map": spaces.Box(0.0, 1.0, w, dtype=np.float64),
                "vehicles": spaces.Box(0, n, w, dtype=np.int64),
            }),
            "action_mask": spaces.Box(0, 1, (3,), dtype=np.int8),
        })
        self._obs_spaces = {a: obs_space for a in self.possible_agents}
        self._act_spaces = {a: MaskedDiscrete(partial(self._mask_of, k))
                            for k, a in enumerate(self.possible_agents)}
        self.state_space = spaces.Box(-np.inf, np.inf, (area.n_cells + 4 * n,), np.float64)
        self.parts: SearchParts | None = None
        self.metrics: list[dict[str, float | int]] = []

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        """Return the (one, shared) observation space of ``agent``."""
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space[Any]:
        """``Discrete(3)`` of ``agent``: 0 l, 1 f, 2 r."""
        return self._act_spaces[agent]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Obs], dict[str, dict[str, Any]]]:
        """Start the search (scenario seed, or ``seed``): start scan at ``t = 0``."""
        scenario = self.scenario if seed is None else self.scenario.with_overrides(seed=seed)
        self.close()
        self.t = 0
        self.metrics = []
        world, parts = self._make_world(scenario)
        self.world = world
        self._record(self._closing_on_failure(world.start))
        self.parts = parts
        self.np_random = self.parts.rng
        self._decide_context()
        self.agents = [agent_name(int(k)) for k in self.team.ids[self.team.alive]]
        obs = self._observations()
        return obs, {a: self._info() for a in self.agents}

    def step(
        self, actions: dict[str, int]
    ) -> tuple[dict[str, Obs], dict[str, float], dict[str, bool], dict[str, bool], Infos]:
        """Fly every live vehicle to its ``t+1`` cell and scan; ``actions`` are moves t+1 -> t+2."""
        if self.parts is None or self.world is None:
            raise RuntimeError("call reset() before step()")
        acting = list(self.agents)
        moves = self._moves(actions)
        event = self._closing_on_failure(partial(self.world.step, moves))
        self.t += 1
        certainty = self._record(event)
        rewards = event.rewards
        assert rewards is not None  # every step after the start has its scans' shares
        done = self.target is not None and reaches(certainty, 100.0 * self.target)
        out_of_steps = self.t >= self.parts.steps
        index = {agent_name(int(k)): i for i, k in enumerate(self.team.ids)}
        terms = {a: done or not self.team.alive[index[a]] for a in acting}
        truncs = {a: out_of_steps and not terms[a] for a in acting}
        self.agents = [a for a in acting if not (terms[a] or truncs[a])]
        self._decide_context()
        obs = self._observations(acting)
        reward = {a: float(rewards[index[a]]) for a in acting}
        return obs, reward, terms, truncs, {a: self._info() for a in acting}

    def state(self) -> NDArray[np.float64]:
        """Global state: ``z(t)`` flattened, then ``x, y, o`` at ``t+1``, ``alive`` per vehicle."""
        ctx = self.context
        team = np.stack([ctx.x, ctx.y, ctx.o, ctx.alive], axis=1).astype(np.float64)
        return np.concatenate([self.z.ravel(), team.ravel()])

    def close(self) -> None:
        """Release the flown search's aircraft and worker processes (grid: nothing to release)."""
        if self.world is not None:
            self.world.close()

    # ----- internals -----------------------------------------------------------------------

    def _make_world(self, scenario: Scenario) -> tuple[World, SearchParts]:
        """Build the world of ``scenario``: on the grid, or flown (a ``[flight]`` section).

        On the grid the agents' moves are the decision: no learning from them and the shared map.
        """
        if self.profile is not None:
            flown = FlownWorld(scenario, profile=self.profile)
            return flown, flown.parts
        parts = build_search(scenario)
        parts.train()
        grid = GridWorld(parts.team, parts.z_prior, parts.params, parts.rng, parts.steps,
                         losses=parts.losses, containment=parts.containment)
        return grid, parts

    def _closing_on_failure(self, call: Callable[[], StepEvent]) -> StepEvent:
        """Start or step the world (its fleet closed if that raises); take its team and map."""
        assert self.world is not None
        try:
            event = call()
        except BaseException:
            self.world.close()
            raise
        self.z, self.team = self.world.z, self.world.state
        return event

    def _decide_context(self) -> None:
        """Build the q = 1 decision context of step ``t`` (vehicles' ``t+1`` states, ``z(t)``)."""
        assert self.world is not None
        self.context = self.world.context()

    def _mask_of(self, vehicle_id: int) -> NDArray[np.int8]:
        """Return a vehicle's action mask now (all 0 before reset or once it is not live)."""
        if self.parts is None or agent_name(vehicle_id) not in self.agents:
            return np.zeros(3, dtype=np.int8)
        i = int(np.flatnonzero(self.team.ids == vehicle_id)[0])
        return self.context.allowed[i].astype(np.int8)

    def _moves(self, actions: dict[str, int]) -> NDArray[np.int64]:
        """Check ``actions`` against the live agents and their masks; (n,) moves, 1 if not live."""
        missing = [a for a in self.agents if a not in actions]
        extra = [a for a in actions if a not in self.agents]
        if missing or extra:
            raise ValueError(f"actions must be given for exactly the live agents {self.agents}; "
                             f"missing {missing}, not live {extra}")
        ctx = self.context
        moves = np.ones(ctx.n, dtype=np.int64)
        for i, k in enumerate(self.team.ids):
            a = agent_name(int(k))
            if a not in actions:
                continue
            u = actions[a]
            if isinstance(u, bool) or int(u) != u or not 0 <= int(u) <= 2:
                raise ValueError(f"{a}: action {u!r}: expected 0 (l), 1 (f) or 2 (r)")
            if not ctx.allowed[i, int(u)]:
                raise ValueError(
                    f"{a}: action {int(u)} ({MOVE_NAMES[int(u)]}) is not allowed from cell "
                    f"({ctx.x[i]}, {ctx.y[i]}) heading {ctx.o[i]} (action_mask "
                    f"{ctx.allowed[i].astype(int).tolist()})")
            moves[i] = int(u)
        return moves

    def _observations(self, agents: list[str] | None = None) -> dict[str, Obs]:
        """Observations of ``agents`` (default the live ones); lost vehicles' are all zeros."""
        live = local_observations(self.context, self.team, self.window)
        by_name = {agent_name(int(self.team.ids[i])): o for i, o in live.items()}
        space = self._obs_spaces[self.possible_agents[0]]
        out = {}
        for a in self.agents if agents is None else agents:
            out[a] = by_name[a] if a in by_name else _zeros(space)
        return out

    def _record(self, event: StepEvent) -> float:
        """Append the event's metrics row (as in ``metrics.csv``); return the certainty."""
        m = event.metrics
        row: dict[str, Any] = {"step": event.step, "total_uncertainty": m.total_uncertainty,
                               "certainty": m.certainty, "fully_searched_cells": m.fully_searched,
                               "live_vehicles": m.n_alive}
        if m.pos is not None:
            row["pos"] = m.pos
        self.metrics.append(row)
        return m.certainty

    def _info(self) -> dict[str, Any]:
        """Per-agent info: step and certainty."""
        row = self.metrics[-1]
        return {"step": self.t, "certainty": row["certainty"]}


def _zeros(space: spaces.Dict) -> Obs:
    """Build an all-zero observation (of a lost vehicle), mask all 0."""
    def fill(s: spaces.Space[Any]) -> Any:
        if isinstance(s, spaces.Dict):
            return {k: fill(v) for k, v in s.spaces.items()}
        assert isinstance(s, spaces.Box)
        return np.zeros(s.shape, dtype=s.dtype)
    return fill(space)


def parallel_env(scenario: Scenario | str | Path, **overrides: Any) -> SearchEnv:
    """Build the env of a scenario (path or loaded) with overrides.

    ``seed`` and ``steps`` override the scenario's; ``window`` (odd, cells) and ``target``
    (certainty ending the episode, None for never) set the env's own settings.
    """
    seed = overrides.pop("seed", None)
    steps = overrides.pop("steps", None)
    if isinstance(scenario, str | Path):
        loaded = load_scenario(scenario, seed=seed, steps=steps)
    else:
        loaded = scenario.with_overrides(seed=seed, steps=steps)
    unknown = set(overrides) - {"window", "target"}
    if unknown:
        raise InputError(f"parallel_env: unknown override(s) {sorted(unknown)}; accepted: "
                         "seed, steps, window, target")
    return SearchEnv(loaded, **overrides)


def strategy_actions(
    env: SearchEnv, strategy: Strategy | None = None
) -> dict[str, int]:
    """Actions of every live agent chosen by a planner strategy (default the scenario's).

    The strategy decides for the whole team from the env's decision context with
    ``env.np_random``, exactly as ``uavsearch run`` calls it.
    """
    if env.parts is None:
        raise RuntimeError("call reset() before strategy_actions()")
    chosen = strategy or env.parts.strategy
    moves = chosen.decide(env.context, env.team, env.np_random)
    return {agent_name(int(k)): int(moves[i]) for i, k in enumerate(env.team.ids)
            if agent_name(int(k)) in env.agents}


Policy = Callable[[Obs, str, np.random.Generator], int]
"""A per-agent policy: ``policy(observation, agent, rng) -> action`` (0 l, 1 f, 2 r)."""


def _policy_function(policy: str) -> Policy:
    """Import ``"package.module:function"`` and check it is a policy, before anything calls it.

    It must be a Python function taking ``(obs, agent, rng)``: a builtin such as ``os:system``,
    a class or a function of other parameters is refused, so a scenario cannot name any callable.
    """
    module_name, _, attr = policy.partition(":")
    fn = getattr(importlib.import_module(module_name), attr, None)
    expected = f"policy = {policy!r}: expected 'package.module:function' with (obs, agent, rng)"
    if not inspect.isfunction(fn):
        raise ValueError(f"{expected}, got {type(fn).__name__}")
    try:
        inspect.signature(fn).bind(None, "uav_0", None)
    except TypeError:
        raise ValueError(f"{expected}, got {attr}{inspect.signature(fn)}") from None
    return fn


class PolicyStrategy:
    """Env-policy adapter: a per-agent env policy used as a strategy plug-in (q = 1).

    In a scenario: ``kind = "plugin"``, ``plugin = "bridge.env:PolicyStrategy"`` and
    ``[strategy.settings]`` ``policy = "package.module:function"`` (a :data:`Policy`) and
    optionally ``window``. Every live vehicle's observation is built as the env builds it and
    the policy is asked once per vehicle, in id order, with the run's generator.
    """

    def __init__(self, setup: StrategySetup, policy: str, window: int = DEFAULT_WINDOW) -> None:
        fn = _policy_function(policy)
        if window < 1 or window % 2 == 0:
            raise ValueError(f"window = {window}: expected an odd number of cells >= 1")
        self.policy: Policy = fn
        self.window = window

    def decide(
        self, ctx: DecisionContext, state: TeamState, rng: np.random.Generator
    ) -> NDArray[np.int64]:
        """Ask the policy for every live vehicle's move from its env observation."""
        moves = np.ones(ctx.n, dtype=np.int64)
        for i, obs in local_observations(ctx, state, self.window).items():
            moves[i] = int(self.policy(obs, agent_name(int(state.ids[i])), rng))
        return moves
