"""The grid world (a search held between steps, its caller choosing the moves) and ``run_search``.

:class:`GridWorld` has the verbs of the flown world (:class:`bridge.loop.closed_loop.FlownWorld`):
:meth:`~GridWorld.start` (the start scan at ``t = 0``), :meth:`~GridWorld.step` (the moves of
the decision of step ``t``: fly to ``t+1`` and scan, Eqs. 2-3) and :meth:`~GridWorld.close`.
Both report a step as one :class:`StepEvent`, its metrics row made by :func:`step_metrics`,
and both apply the scheduled losses by :func:`losses_by_step` (docs/model/timing.md).
:func:`run_search` drives it with a strategy, :mod:`bridge.env` with its agents' actions.
"""

from __future__ import annotations

from collections.abc import Callable, Generator, Iterable, Iterator
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from planner.communication import CommStats, Communication, perfect_stats
from planner.decision import DecisionContext, build_context
from planner.estimators import OccupancyEstimator
from planner.exchange import Exchange
from planner.strategies import Strategy
from planner.team import TeamState
from planner.team_step import (
    Loss,
    PendingDecisions,
    SearchParams,
    StepInfo,
    advance,
    choose,
    lose,
    observation,
    reset_visited,
    scan_team,
    start_search,
)
from planner.uncertainty import fully_searched, probability_of_success, total_uncertainty


@dataclass(frozen=True)
class StepMetrics:
    """The metrics row of a step (as in ``metrics.csv``): ``Z``, certainty, full cells, live, POS.

    ``certainty`` is ``1 - Z(step) / Z_prior`` with ``Z_prior`` the a priori map's total (before
    the start scan); ``pos`` the probability of success (Eq. of docs/model/places.md) or None.
    """

    total_uncertainty: float
    certainty: float
    fully_searched: int
    n_alive: int
    pos: float | None = None


def step_metrics(
    z: NDArray[np.float64], alive: NDArray[np.bool_], z0_total: float, C: float,
    containment: NDArray[np.float64] | None = None,
) -> StepMetrics:
    """Compute the metrics row of map ``z`` and live flags ``alive`` (the one place it is)."""
    total = total_uncertainty(z)
    return StepMetrics(
        total_uncertainty=total,
        certainty=1.0 - total / z0_total,
        fully_searched=int(np.count_nonzero(fully_searched(z, C))),
        n_alive=int(np.count_nonzero(alive)),
        pos=None if containment is None else probability_of_success(z, containment),
    )


@dataclass(frozen=True)
class StepEvent:
    """What one step of a search produced (step 0: the start scan), grid or flown.

    ``z``: (lx, ly) map after the step's scans; ``x, y, o, alive``: (n,) the cells and headings
    entered (flown: where the aircraft were) and the live flags; ``counts``: (lx, ly) the step's
    scans; ``metrics``: its row; ``lost``: ids whose scheduled loss is this step; ``state``: the
    team the world holds after the step (its queue; grid: the cells above); ``info``: the grid
    step's decision, cells and Eq. 7 rewards (None at step 0 and flown); ``comms``: the step's
    communication measures; ``rewards``: (n,) each vehicle's share of what its scans removed.
    """

    step: int
    z: NDArray[np.float64]
    x: NDArray[np.int64]
    y: NDArray[np.int64]
    o: NDArray[np.int64]
    alive: NDArray[np.bool_]
    counts: NDArray[np.int64]
    metrics: StepMetrics
    state: TeamState
    lost: tuple[int, ...] = field(default=())
    info: StepInfo | None = None
    comms: CommStats | None = None
    rewards: NDArray[np.float64] | None = None

    @property
    def certainty(self) -> float:
        """The team's true certainty after the step (``metrics.certainty``)."""
        return self.metrics.certainty

    @property
    def total_uncertainty(self) -> float:
        """``Z(step)``, Eq. 6 (``metrics.total_uncertainty``)."""
        return self.metrics.total_uncertainty

    @property
    def fully_searched(self) -> int:
        """Cells with ``z <= C`` (``metrics.fully_searched``)."""
        return self.metrics.fully_searched

    @property
    def n_alive(self) -> int:
        """Live vehicles after the step (``metrics.n_alive``)."""
        return self.metrics.n_alive


def losses_by_step(losses: Iterable[Loss]) -> dict[int, tuple[int, ...]]:
    """Scheduled losses as ``{step: vehicle ids}``.

    The rule, for both worlds: a vehicle lost at step ``s`` is removed from the team once step
    ``s - 1`` is reached (before the decision of step ``s - 1``), so it neither flies the step
    ``s - 1 -> s`` nor scans at ``s``; at ``s = 0`` it is removed before the start scan.
    """
    out: dict[int, list[int]] = {}
    for loss in losses:
        out.setdefault(loss.step, []).append(loss.vehicle_id)
    return {step: tuple(ids) for step, ids in out.items()}


def losses_due(loss_at: dict[int, tuple[int, ...]], reached: int, n_steps: int) -> tuple[int, ...]:
    """Vehicles to remove once step ``reached`` is: those lost at ``reached + 1``, if it is run."""
    return loss_at.get(reached + 1, ()) if reached < n_steps else ()


class GridWorld:
    """The grid search between steps: ``state`` is the team at ``t`` and ``z`` the map ``z(t)``.

    The scheduled losses reaching ``t+1`` are applied once ``t`` is reached. With ``estimator``
    the decision of step ``t`` is learnt from once its cells are entered (``t + q``); with
    ``params.reset_after_visits`` the training-phase reset rule applies after each scan. Under
    limited ``communication`` the decision context is each vehicle's own knowledge
    (``planner.knowledge``, messages drawn from ``communication.rng``; ``q = 1`` only).
    """

    def __init__(
        self,
        state: TeamState,
        z_prior: NDArray[np.float64],
        params: SearchParams,
        rng: np.random.Generator,
        steps: int,
        *,
        estimator: OccupancyEstimator | None = None,
        losses: Iterable[Loss] = (),
        communication: Communication | None = None,
        containment: NDArray[np.float64] | None = None,
    ) -> None:
        local = communication is not None and not communication.settings.perfect
        if local and state.plan_ahead != 1:
            raise ValueError("limited communication supports plan_ahead (q) = 1 only")
        self.params, self.rng, self.n_steps = params, rng, steps
        self.estimator, self.containment = estimator, containment
        self.comm = communication if local else None
        self.loss_at = losses_by_step(losses)
        self.z0_total = total_uncertainty(z_prior)
        if self.z0_total <= 0.0:
            raise ValueError("the a priori map has no uncertainty to search")
        self.z_prior, self.z, self.state = z_prior, z_prior, state
        self.t = 0
        self.net: Exchange | None = None
        self.pending = PendingDecisions(state.plan_ahead)
        self.visits: NDArray[np.int64] = np.zeros((params.area.lx, params.area.ly), np.int64)
        self._ctx: DecisionContext | None = None

    def start(self) -> StepEvent:
        """Scan the start cells at ``t = 0`` (the vehicles lost at 0 removed first)."""
        if 0 in self.loss_at:
            self.state = lose(self.state, self.loss_at[0])
        params = self.params
        if self.comm is not None:
            self.net = Exchange(self.comm, params.area, self.z_prior, params.eta, self.state,
                                self.n_steps + 1, self.z0_total)
        self.z, counts = start_search(self.state, self.z_prior, params)
        self.visits = counts.copy()
        stats = None if self.net is None else self.net.step(0, self.state)
        self._reset(0)
        return self._finish(0, counts, None, stats)

    def context(self) -> DecisionContext:
        """Return the decision context of step ``t`` (once per step; own knowledge if limited)."""
        if self._ctx is None:
            ctx = build_context(self.state, self.z, self.params.area, self.params.eta)
            self._ctx = ctx if self.net is None else self.net.context(ctx, self.t)
        return self._ctx

    def step(self, moves: NDArray[np.int64]) -> StepEvent:
        """Queue ``moves`` (the decision of step ``t``, :meth:`context`), go to ``t+1``, scan."""
        ctx, area, eta = self.context(), self.params.area, self.params.eta
        t1 = self.t + 1
        self.state = advance(self.state, moves)
        self.z, counts, rewards = scan_team(self.z, self.state, area, eta)
        stats = None if self.net is None else self.net.step(t1, self.state)
        due = self.pending.push(ctx, moves)
        if due is not None and self.estimator is not None:
            obs = observation(*due, self.state, rewards)
            if self.net is not None:
                obs = replace(obs, links=self.net.links)
            self.estimator.learn(obs, self.rng)
        if self.params.reset_after_visits is not None:
            self.visits = self.visits + counts
        self._reset(t1)
        st = self.state
        info = StepInfo(ctx, moves, st.x, st.y, st.o, counts, rewards)
        self.t, self._ctx = t1, None
        return self._finish(t1, counts, info, stats)

    def close(self) -> None:
        """Nothing to release on the grid (the flown world's verb, for one driver of both)."""

    def _reset(self, step: int) -> None:
        """Apply the reset rule (:func:`reset_visited`) to the true map and every vehicle's map."""
        after = self.params.reset_after_visits
        if after is None:
            return
        if self.net is not None:
            self.net.reset(self.visits >= after, step)
        self.z, self.visits = reset_visited(self.z, self.visits, after)

    def _finish(
        self, step: int, counts: NDArray[np.int64], info: StepInfo | None,
        stats: CommStats | None,
    ) -> StepEvent:
        """Make the event of ``step`` (the team before the next losses), then apply those losses."""
        st = self.state
        metrics = step_metrics(self.z, st.alive, self.z0_total, self.params.C, self.containment)
        if stats is None:  # perfect communication: every map is the shared one
            scanned = st.alive & self.params.area.inside(st.x, st.y)
            stats = perfect_stats(metrics.certainty, st.alive, scanned, st.plan_ahead)
        event = StepEvent(step, self.z, st.x, st.y, st.o, st.alive, counts, metrics, st,
                          lost=self.loss_at.get(step, ()), info=info, comms=stats,
                          rewards=None if info is None else info.rewards)
        gone = losses_due(self.loss_at, step, self.n_steps)
        if gone:
            self.state = lose(self.state, gone)
        return event


def run_search(
    state: TeamState,
    z_prior: NDArray[np.float64],
    strategy: Strategy,
    params: SearchParams,
    rng: np.random.Generator,
    steps: int,
    *,
    estimator: OccupancyEstimator | None = None,
    losses: Iterable[Loss] = (),
    communication: Communication | None = None,
    containment: NDArray[np.float64] | None = None,
) -> Iterator[StepEvent]:
    """Drive ``steps`` team steps of a :class:`GridWorld` with ``strategy``, an event per step.

    Step 0 (the start scan) first; a scheduled loss at step ``s`` removes the vehicle before
    step ``s`` is reached and the event of ``s`` lists it in ``lost`` (:func:`losses_by_step`).
    Without ``communication``, or with perfect communication, this is the paper's shared map
    (Sec. 4.3); otherwise each vehicle decides from its own knowledge. ``containment``: the
    POC map of the events' POS (None: no POS).
    """
    world = GridWorld(state, z_prior, params, rng, steps, estimator=estimator, losses=losses,
                      communication=communication, containment=containment)
    yield from drive(world, lambda: choose(world.context(), world.state, strategy, rng)[0], steps)


class World(Protocol):
    """What a search world offers its drivers: :class:`GridWorld` and the flown world alike.

    Between steps ``state`` is the team at ``t`` (the losses reaching ``t+1`` applied) and ``z``
    the map ``z(t)``; :meth:`context` is what the decision of step ``t`` starts from.
    """

    state: TeamState
    z: NDArray[np.float64]

    def start(self) -> StepEvent:
        """Make the start scan at ``t = 0``."""
        ...

    def context(self) -> DecisionContext:
        """Return the decision context of step ``t``."""
        ...

    def step(self, moves: NDArray[np.int64]) -> StepEvent:
        """Take the moves of the decision of step ``t``: reach ``t+1`` and scan."""
        ...

    def close(self) -> None:
        """Release what the world holds (the flown world's aircraft)."""
        ...


def drive(
    world: World, decide: Callable[[], NDArray[np.int64]], steps: int
) -> Generator[StepEvent, None, None]:
    """Run the one search loop: start ``world``, then ``steps`` steps of ``decide()``'s moves.

    Yields the event of every step (step 0 first); the world is closed however the loop ends
    (done, the caller stops iterating and closes the generator, or an exception).
    """
    try:
        yield world.start()
        for _ in range(steps):
            yield world.step(decide())
    finally:
        world.close()
