"""The closed loop: the planner's cells flown by JSBSim aircraft, the map fed by the flights.

The map learns only from where the aircraft really went (SPEC "Closing the loop"; the paper's
Fig. 1 made real).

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

Under limited ``[communication]`` the plan step decides from each vehicle's own knowledge and
the update feeds the flown scans to the messages (:mod:`bridge.loop.radio`, ranges in metres
from the flown positions); perfect communication is the shared map above, unchanged.

Scheduled ``[[losses]]`` take effect as in the grid model (:class:`planner.simulation.Loss`):
a vehicle lost at step ``s`` is removed before the step that reaches ``s``, so it neither flies
nor scans from ``s`` on. With ``[learning]`` the protocol's training phase runs on the grid
first (:mod:`bridge.build`), and the flight is its evaluation phase, learning off.

Time: one planner step is ``dt_step`` seconds (default ``cell / airspeed``); see
:mod:`flight.schedule` for how diagonal steps are kept on schedule. Aircraft that crash,
stall, return NaN or leave area-plus-margin leave the team with their reason and time; the rest
carry on.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from bridge.build import SearchParts, build_search
from bridge.config.scenario import Scenario
from bridge.frames import GridFrame
from bridge.loop.adherence import plan_adherence, straight_first_queue
from bridge.loop.flight_log import FlightLog, FlownStep, StepEvent
from bridge.loop.preflight import FlightProfile
from bridge.loop.radio import FlownRadio
from bridge.loop.sensing import SensedStep, scan_counts, sense_step
from bridge.loop.setup import KEEP_IN_M as KEEP_IN_M  # re-exported
from bridge.loop.setup import FlightSetup, flight_setup, vehicle_setups
from bridge.loop.waypoints import step_orders
from bridge.outputs.flight_records import FlightRecord, LossRecord
from flight.fleet import Fleet
from planner.decision import DecisionContext
from planner.simulation import advance, decide, lose, replace_states, run_search
from planner.team import TeamState
from planner.uncertainty import scan, total_uncertainty

__all__ = ["KEEP_IN_M", "StepEvent", "fly_search", "grid_only_certainty"]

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


@dataclass(frozen=True)
class PlannedStep:
    """The plan verb's result: the decision made at ``t`` and the team scheduled at ``t+1``."""

    ctx: DecisionContext
    moves: NDArray[np.int64]
    scheduled: TeamState


def plan(
    state: TeamState, z: NDArray[np.float64], parts: SearchParts,
    radio: FlownRadio | None = None, t: int = 0,
) -> PlannedStep:
    """Decide the move ``t+q -> t+q+1`` of every live vehicle, then schedule the team at ``t+1``.

    Under limited communication (``radio.net``) each vehicle decides from its own knowledge.
    """
    params = parts.params
    if radio is not None and radio.net is not None:
        moves, ctx = radio.decide(state, z, parts, t)
    else:
        moves, ctx = decide(state, z, parts.strategy, params.area, parts.rng, params.eta)
    return PlannedStep(ctx, moves, advance(state, moves))


def update(
    t1: int, z: NDArray[np.float64], planned: PlannedStep, sensed: SensedStep,
    setup: FlightSetup, parts: SearchParts, z0_total: float,
) -> tuple[NDArray[np.float64], TeamState, FlownStep]:
    """Update the map from the flown scans only and the team from the flown states.

    Returns the new map, the team at ``t+1`` (off-plan vehicles re-planned from where they
    are, their queue the allowed move nearest to straight on) and the record of the step.
    """
    frame, area, eta = setup.frame, parts.params.area, parts.params.eta
    scheduled, alive = planned.scheduled, sensed.alive
    counts = scan_counts(frame, sensed.east, sensed.north, alive, setup.footprint_radius_m)
    new_z = scan(z, counts, eta)
    visit, in_box, off_plan = plan_adherence(frame, scheduled, sensed, setup.tolerance_m)
    state = dataclasses.replace(scheduled, alive=alive)
    if off_plan.any():
        state = replace_states(state, sensed.x, sensed.y, sensed.o, area)
        state = straight_first_queue(state, area, off_plan)
    record = FlownStep(
        step=t1, z=new_z, certainty=1.0 - total_uncertainty(new_z) / z0_total,
        x=sensed.x, y=sensed.y, o=sensed.o, alive=alive, counts=counts,
        scheduled=scheduled, visit=visit, in_box=in_box,
        off_plan=off_plan, ordered=scheduled.alive.copy(), flown=sensed.flown,
    )
    return new_z, state, record


def fly_search(
    scenario: Scenario,
    *,
    steps: int | None = None,
    workers: int | None = None,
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
    """
    log = FlightLog() if log is None else log
    wall_start = time.perf_counter()
    setup = flight_setup(scenario, profile, workers=workers)
    frame, dt = setup.frame, setup.dt_step_s
    parts = build_search(scenario) if parts is None else parts
    parts.train()
    n_steps = parts.steps if steps is None else steps
    eta = parts.params.eta
    state = parts.team
    # t = 0: every aircraft starts trimmed over its start cell's centre and scans it.
    e0, n0 = frame.cell_centre(state.x, state.y)
    counts0 = scan_counts(frame, e0, n0, state.alive, setup.footprint_radius_m)
    z = scan(parts.z_prior, counts0, eta)
    z0_total = total_uncertainty(parts.z_prior)
    log.begin(setup, scenario, state.ids.copy(), n_steps, z, z0_total, state, wall_start)
    up = frame.layer_altitude(np.arange(state.n))
    radio = FlownRadio(parts, frame, state, n_steps + 1, z0_total)
    comms0 = radio.start(state, up, log.certainty[0])
    fleet = Fleet(vehicle_setups(setup, state), workers=setup.workers)
    log.flying_start = time.perf_counter()
    try:
        if progress is not None:
            progress(StepEvent(0, z, log.certainty[0], state.x, state.y, state.o, state.alive,
                               counts0, comms=comms0))
        for t in range(n_steps):
            state = scheduled_losses(state, setup.losses, t + 1, frame, up, log.lost, dt)
            planned = plan(state, z, parts, radio, t)
            orders = step_orders(frame, planned.scheduled, t, dt, setup.tolerance_m, up,
                                 setup.faults)
            results = fleet.step(orders)
            sensed = sense_step(frame, results, planned.scheduled, state.ids, t, dt)
            z, state, record = update(t + 1, z, planned, sensed, setup, parts, z0_total)
            record = dataclasses.replace(record, comms=radio.sensed(
                t + 1, state, sensed, results, record.certainty))
            log.add(record)
            if progress is not None:
                progress(record)
            if not state.alive.any():
                break
    finally:
        log.flying_end = time.perf_counter()
        fleet.close()
        log.solver_stats = fleet.solver_stats()
    return log.record()


def scheduled_losses(
    state: TeamState, losses: dict[int, int], step: int, frame: GridFrame,
    up: NDArray[np.float64], lost: dict[int, LossRecord], dt: float,
) -> TeamState:
    """Remove the vehicles whose ``[[losses]]`` step is ``step``, before the step reaching it.

    As :func:`planner.simulation.run_search`: a vehicle lost at ``step`` neither flies the step
    ``step - 1 -> step`` nor scans at ``step``; its loss is recorded in ``lost`` at the start
    of that step, ``(step - 1) dt``, over its cell then.
    """
    gone = [v for v, at in losses.items() if at == step]
    if not gone:
        return state
    for vid in gone:
        i = int(np.flatnonzero(state.ids == vid)[0])
        if state.alive[i]:
            e_l, n_l = frame.cell_centre(state.x[i], state.y[i])
            lost[vid] = LossRecord(vid, step, (step - 1) * dt, "scheduled loss", float(e_l),
                                   float(n_l), float(up[i]))
    return lose(state, gone)
