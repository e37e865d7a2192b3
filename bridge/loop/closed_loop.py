"""The closed loop: the planner's cells flown by JSBSim aircraft, the map fed by the flights.

The map learns only from where the aircraft really went (docs/model/flight.md, "Closing the
loop"; the paper's Fig. 1 made real).

Each planner step ``t`` reads ``plan -> trajectory -> fly -> sense -> update``:

1. **plan**: decide every live vehicle's move for ``t+q -> t+q+1`` from ``z(t)`` and the
   queued states, then advance the team to its *scheduled* state at ``t+1``;
2. **trajectory**: the scheduled cells ``t+1 .. t+q+1`` become :class:`TimedWaypoints`
   (cell centres, times ``(t+1) dt .. (t+q+1) dt``, a box of ``tolerance_share`` of half a
   cell); each vehicle's generator plans a receding-horizon reference through them;
3. **fly**: each aircraft flies its reference from ``t dt`` to ``(t+1) dt`` under its autopilot;
4. **sense**: the flown positions at the scan instant ``(t+1) dt`` give the scans
   (:mod:`bridge.loop.sensing`); lost aircraft scan nothing;
5. **update**: the map takes those scans only, and the team's state at ``t+1`` becomes each
   aircraft's *flown* cell and heading (:func:`~bridge.loop.sensing.flown_state`: on plan the
   scheduled heading, off plan the flown ground course snapped to the nearest of 8); an aircraft off
   plan is re-planned from there (the planner keeps it viable or picks a viable recovery near
   the edge, and its queued moves become the allowed move nearest to straight on).

:class:`FlownWorld` holds the search between steps and runs steps 2-5 for moves given to it;
:func:`fly_search` gives it the strategy's (step 1), the PettingZoo env its agents' actions.
Under limited ``[communication]`` the plan step decides from each vehicle's own knowledge and
the update feeds the flown scans to the messages (:mod:`bridge.loop.radio`, ranges in metres
from the flown positions); perfect communication is the shared map above, unchanged.

Scheduled ``[[losses]]`` take effect as in the grid model (:class:`planner.team_step.Loss`):
a vehicle lost at step ``s`` is removed before the step that reaches ``s``, so it neither flies
nor scans from ``s`` on. With ``[learning]`` the protocol's training phase runs on the grid
first (:mod:`bridge.build`), and the flight is its evaluation phase, learning off.

Time: one planner step is ``dt_step`` seconds (default ``cell / airspeed``); see
:mod:`flight.schedule` for how diagonal steps are kept on schedule. Aircraft that crash,
stall, return NaN or leave area-plus-margin leave the team with their reason and time; the rest
carry on.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from bridge.build import SearchParts, build_search
from bridge.config.scenario import Scenario
from bridge.frames import GridFrame
from bridge.loop.adherence import plan_adherence, straight_first_queue
from bridge.loop.flight_log import FlightLog, FlownStepRecord
from bridge.loop.flight_record import FlightRecord, LossRecord
from bridge.loop.preflight import FlightProfile
from bridge.loop.radio import FlownRadio
from bridge.loop.sensing import SensedStep, scan_counts, scan_looks, scan_shares, sense_step
from bridge.loop.setup import KEEP_IN_M as KEEP_IN_M  # re-exported
from bridge.loop.setup import FlightSetup, flight_setup, vehicle_setups
from bridge.loop.waypoints import step_orders
from flight.fleet import Executor, Fleet
from planner.decision import DecisionContext, build_context
from planner.simulation import (
    StepEvent,
    drive,
    losses_by_step,
    losses_due,
    run_search,
    step_metrics,
)
from planner.team import TeamState
from planner.team_step import advance, decide, lose, replace_states
from planner.uncertainty import scan, total_uncertainty

__all__ = ["KEEP_IN_M", "FlownWorld", "StepEvent", "fly_search", "grid_only_certainty"]

ProgressFn = Callable[[StepEvent], None]
"""Called after every flown step (and once for step 0, the start)."""


def grid_only_certainty(scenario: Scenario, steps: int | None = None) -> NDArray[np.float64]:
    """Certainty curve ``(steps+1,)`` of the same scenario, strategy and seed on the grid alone.

    The planner's own driver (:func:`planner.simulation.run_search`) built by the same factory
    and seed as :func:`fly_search`: if every scheduled visit is flown, the two agree.
    """
    parts = build_search(scenario)
    parts.train()
    n_steps = parts.steps if steps is None else steps
    rows = run_search(parts.team, parts.z_prior, parts.strategy, parts.params, parts.rng,
                      n_steps, estimator=parts.estimator, losses=parts.losses,
                      communication=parts.communication)
    return np.array([r.certainty for r in rows])


def plan(
    state: TeamState, z: NDArray[np.float64], parts: SearchParts,
    radio: FlownRadio | None = None, t: int = 0,
) -> NDArray[np.int64]:
    """Decide with the scenario's strategy the move ``t+q -> t+q+1`` of every live vehicle.

    Under limited communication (``radio.net``) each vehicle decides from its own knowledge.
    """
    params = parts.params
    if radio is not None and radio.net is not None:
        moves, _ = radio.decide(state, z, parts, t)
    else:
        moves, _ = decide(state, z, parts.strategy, params.area, parts.rng, params.eta)
    return moves


def update(
    t1: int, z: NDArray[np.float64], scheduled: TeamState, sensed: SensedStep,
    setup: FlightSetup, parts: SearchParts, z0_total: float,
) -> tuple[NDArray[np.float64], TeamState, FlownStepRecord]:
    """Update the map from the flown scans only and the team from the flown states.

    Returns the new map, the team at ``t+1`` (off-plan vehicles re-planned from where they
    are, their queue the allowed move nearest to straight on) and the record of the step.
    """
    frame, area, eta = setup.frame, parts.params.area, parts.params.eta
    poc = parts.containment
    alive = sensed.alive
    looked = scan_looks(frame, sensed.east, sensed.north, alive, setup.footprint_radius_m)
    counts = np.asarray(looked.sum(axis=0, dtype=np.int64))
    new_z = scan(z, counts, eta)
    visit, in_box, off_plan = plan_adherence(frame, scheduled, sensed, setup.tolerance_m)
    state = dataclasses.replace(scheduled, alive=alive)
    if off_plan.any():
        state = replace_states(state, sensed.x, sensed.y, sensed.o, area)
        state = straight_first_queue(state, area, off_plan)
    record = FlownStepRecord(
        step=t1, z=new_z, x=sensed.x, y=sensed.y, o=sensed.o, alive=alive, counts=counts,
        metrics=step_metrics(new_z, alive, z0_total, parts.params.C, poc), state=state,
        scheduled=scheduled, visit=visit, in_box=in_box,
        off_plan=off_plan, ordered=scheduled.alive.copy(), flown=sensed.flown,
        rewards=scan_shares(z, looked, eta),
    )
    return new_z, state, record


class FlownWorld:
    """A flown search held between steps, so that its caller chooses the moves of each step.

    :func:`fly_search` drives it with the scenario's strategy, :mod:`bridge.env` with its
    agents' actions; both fly, sense and update through the same :meth:`step`.
    :meth:`start` makes the start scan and the fleet (workers with ``workers > 1``),
    which :meth:`close` releases: call it however the search ends. Between steps ``state`` is
    the team at ``t`` (flown cells and headings, the scheduled losses reaching ``t+1`` already
    applied) and ``z`` the map ``z(t)``: what the decision of step ``t`` starts from.
    Arguments as :func:`fly_search`'s.
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        steps: int | None = None,
        workers: int | None = None,
        executor: Executor = "local",
        log: FlightLog | None = None,
        profile: FlightProfile | None = None,
        parts: SearchParts | None = None,
    ) -> None:
        self.wall_start = time.perf_counter()
        self.scenario = scenario
        self.log = FlightLog() if log is None else log
        self.setup = flight_setup(scenario, profile, workers=workers, executor=executor)
        self.parts = build_search(scenario) if parts is None else parts
        self.parts.train()
        self.n_steps = self.parts.steps if steps is None else steps
        self.state = self.parts.team
        self.z = self.parts.z_prior
        self.z0_total = total_uncertainty(self.parts.z_prior)
        self.up = self.setup.frame.layer_altitude(np.arange(self.state.n))
        self.loss_at = losses_by_step(self.parts.losses)
        self.t = 0
        self.fleet: Fleet | None = None
        self.radio: FlownRadio | None = None

    def start(self) -> StepEvent:
        """Start at ``t = 0``: every aircraft trimmed over its start cell's centre scans it."""
        setup, state, log = self.setup, self.state, self.log
        e0, n0 = setup.frame.cell_centre(state.x, state.y)
        counts0 = scan_counts(setup.frame, e0, n0, state.alive, setup.footprint_radius_m)
        self.z = scan(self.parts.z_prior, counts0, self.parts.params.eta)
        log.begin(setup, self.scenario, state.ids.copy(), self.n_steps, self.z, self.z0_total,
                  state, self.wall_start)
        self.radio = FlownRadio(self.parts, setup.frame, state, self.n_steps + 1, self.z0_total)
        comms0 = self.radio.start(state, self.up, log.certainty[0])
        self.fleet = Fleet(vehicle_setups(setup, state), workers=setup.workers,
                           executor=setup.executor)
        log.flying_start = time.perf_counter()
        metrics = step_metrics(self.z, state.alive, self.z0_total, self.parts.params.C,
                               self.parts.containment)
        self._lose_scheduled(0)
        return StepEvent(0, self.z, state.x, state.y, state.o, state.alive, counts0, metrics,
                         state, comms=comms0)

    def step(self, moves: NDArray[np.int64]) -> FlownStepRecord:
        """Queue ``moves`` (n,), fly ``t -> t+1`` and update from the flown scans; the record.

        ``moves`` are the decision of step ``t``, for ``t+q -> t+q+1`` (checked by the caller).
        """
        if self.fleet is None or self.radio is None:
            raise RuntimeError("FlownWorld.step: no fleet flying (not started, or closed)")
        setup, t, dt = self.setup, self.t, self.setup.dt_step_s
        scheduled = advance(self.state, moves)
        orders = step_orders(setup.frame, scheduled, t, dt, setup.tolerance_m, self.up,
                             setup.faults)
        results = self.fleet.step(orders)
        sensed = sense_step(setup.frame, results, scheduled, self.state.ids, t, dt)
        self.z, self.state, record = update(t + 1, self.z, scheduled, sensed, setup,
                                            self.parts, self.z0_total)
        record = dataclasses.replace(record, comms=self.radio.sensed(
            t + 1, self.state, sensed, results, record.certainty))
        self.log.add(record)
        self.t = t + 1
        self._lose_scheduled(t + 1)
        return record

    def context(self) -> DecisionContext:
        """Return the shared-map decision context of step ``t`` (what the env's agents see)."""
        return build_context(self.state, self.z, self.parts.params.area, self.parts.params.eta)

    def close(self) -> None:
        """Shut the aircraft (and worker processes) down and take their solver figures."""
        if self.fleet is None:
            return
        self.log.flying_end = time.perf_counter()
        self.fleet.close()
        self.log.solver_stats = self.fleet.solver_stats()
        self.fleet = None

    def _lose_scheduled(self, reached: int) -> None:
        """Apply the ``[[losses]]`` due once step ``reached`` is (:func:`losses_due`)."""
        gone = losses_due(self.loss_at, reached, self.n_steps)
        if gone:
            self.state = scheduled_losses(self.state, gone, reached + 1, self.setup.frame,
                                          self.up, self.log.lost, self.setup.dt_step_s)


def fly_search(
    scenario: Scenario,
    *,
    steps: int | None = None,
    workers: int | None = None,
    executor: Executor = "local",
    progress: ProgressFn | None = None,
    log: FlightLog | None = None,
    profile: FlightProfile | None = None,
    parts: SearchParts | None = None,
) -> FlightRecord:
    """Fly ``scenario`` (its ``[flight]`` section) for ``steps`` steps; returns the record.

    ``profile``: the scenario's :func:`bridge.loop.preflight.preflight` (run here if not given);
    ``parts``: the search as :func:`bridge.build.build_search` makes it (built here if None);
    its training phase, if any, runs first, so a learned estimator flies frozen (the flight is
    the protocol's evaluation phase) and nothing learns while flying.

    ``log``: filled step by step (each step committed whole once flown), so a caller holding it
    can take :meth:`FlightLog.record` of the finished steps when this raises, e.g. on
    ``KeyboardInterrupt`` or a failing aircraft stack; the aircraft (and worker processes) are
    shut down before the exception leaves.

    ``workers``: overrides the scenario's ``flight.workers``; ``executor``: the workers besides
    this process are local processes (``"local"``) or Ray actors (``"ray"``), in the Ray
    session the caller has open (:func:`bridge.runners.executors.ray_session`;
    :func:`bridge.runners.flown.run_flight` opens one). The flight is the same on either.
    """
    world = FlownWorld(scenario, steps=steps, workers=workers, executor=executor, log=log,
                       profile=profile, parts=parts)
    def decide() -> NDArray[np.int64]:
        return plan(world.state, world.z, world.parts, world.radio, world.t)

    with contextlib.closing(drive(world, decide, world.n_steps)) as events:
        for event in events:
            if progress is not None:
                progress(event)
            if not event.alive.any():
                break
    return world.log.record()


def scheduled_losses(
    state: TeamState, gone: tuple[int, ...], step: int, frame: GridFrame,
    up: NDArray[np.float64], lost: dict[int, LossRecord], dt: float,
) -> TeamState:
    """Remove the vehicles ``gone``, lost at ``step``, before the step reaching it is decided.

    The rule of :func:`planner.simulation.losses_by_step`: a vehicle lost at ``step`` neither flies
    the step ``step - 1 -> step`` nor scans at ``step``; its loss is recorded in ``lost`` at the
    start of that step, ``(step - 1) dt``, over its cell then.
    """
    for vid in gone:
        i = int(np.flatnonzero(state.ids == vid)[0])
        if state.alive[i]:
            e_l, n_l = frame.cell_centre(state.x[i], state.y[i])
            lost[vid] = LossRecord(vid, step, (step - 1) * dt, "scheduled loss", float(e_l),
                                   float(n_l), float(up[i]))
    return lose(state, gone)
