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
   aircraft's *flown* cell and heading (see :func:`flown_state`: on plan the scheduled move's
   heading, off plan the flown ground course snapped to the nearest of 8); an aircraft off
   plan is re-planned from there (the planner keeps it viable or picks a viable recovery near
   the edge, and its queued moves become the allowed move nearest to straight on).

Time: one planner step is ``dt_step`` seconds (default ``cell / airspeed``); see
:mod:`flight.schedule` for how diagonal steps are kept on schedule. Aircraft that crash,
stall, return NaN or leave area-plus-margin leave the team with their reason and time; the rest
carry on.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from bridge.config.scenario import Scenario
from bridge.frames import GridFrame, radians_to_heading, track_heading
from bridge.loop.flight_log import FlightLog, StepFlown
from bridge.loop.preflight import FlightProfile
from bridge.loop.sensing import scan_counts
from bridge.loop.setup import KEEP_IN_M as KEEP_IN_M  # re-exported
from bridge.loop.setup import flight_setup, vehicle_setups
from bridge.outputs.flight_records import FlightRecord, LossRecord
from flight.fleet import Fault, Fleet, StepOrder, StepResult
from flight.reference import TimedWaypoints
from planner.decision import DecisionContext
from planner.estimators import OccupancyEstimator
from planner.strategies import Strategy
from planner.team import TeamState, queued_state
from planner.uncertainty import scan, total_uncertainty
from planner.viability import Area


@dataclass(frozen=True)
class StepEvent:
    """What a finished flown step left behind, for callers writing rows as the run goes.

    ``step``: ``t+1``; ``z``: (lx, ly) map after the step's scans; ``certainty``; ``x, y, o``:
    (n,) the flown cells and headings (the state the next decision starts from); ``alive``.
    """

    step: int
    z: NDArray[np.float64]
    certainty: float
    x: NDArray[np.int64]
    y: NDArray[np.int64]
    o: NDArray[np.int64]
    alive: NDArray[np.bool_]


MARGIN_PULL = 0.15
"""Share of a cell by which waypoints in margin cells are moved towards the searched area."""

ProgressFn = Callable[[StepEvent], None]
"""Called after every flown step (and once for step 0, the start)."""


def planner_parts(
    scenario: Scenario,
) -> tuple[TeamState, Strategy, np.random.Generator, OccupancyEstimator | None]:
    """Team at ``t = 0``, strategy, generator and estimator as the grid-only run builds them.

    A learned estimator (``strategy.estimator = "learned"``) learns online in flown runs as in
    grid runs, from the cells really flown.
    """
    rng = np.random.default_rng(np.random.SeedSequence(scenario.seed))
    estimator = scenario.build_estimator(rng)
    return scenario.build_team(), scenario.build_strategy(rng, estimator), rng, estimator


def grid_only_certainty(scenario: Scenario, steps: int | None = None) -> NDArray[np.float64]:
    """Certainty curve ``(steps+1,)`` of the same scenario, strategy and seed on the grid alone.

    The planner's own driver (:func:`planner.simulation.run_search`) with the same builders and
    generator seed as :func:`fly_search`: if every scheduled visit is flown, the two agree.
    """
    from planner.simulation import run_search

    n_steps = scenario.steps if steps is None else steps
    team, strategy, rng, estimator = planner_parts(scenario)
    rows = run_search(team, scenario.initial_map(), strategy, scenario.search_params, rng,
                      n_steps, estimator=estimator, losses=scenario.planner_losses)
    return np.array([r.certainty for r in rows])


def cell_waypoints(
    frame: GridFrame, state: TeamState, t1: int, dt: float, tolerance_m: float
) -> list[TimedWaypoints]:
    """Each vehicle's scheduled cells ``t1 .. t1+q`` as timed waypoints (centres, m; s).

    ``state`` is the team at ``t1`` (its cells) with its queue of ``q`` decided moves. Every
    box is ``tolerance_m``: a looser box for later cells lets the plan aim at a corner the next
    replan, where that cell's box binds, can no longer leave in time. Waypoints in margin
    cells are pulled :data:`MARGIN_PULL` of a cell towards the area (the box stays in the cell).
    """
    q = state.plan_ahead
    xs, ys = [state.x], [state.y]
    for j in range(1, q + 1):
        xj, yj, _ = queued_state(state, j)
        xs.append(xj)
        ys.append(yj)
    cx, cy = np.stack(xs, 1), np.stack(ys, 1)
    e, n = frame.cell_centre(cx, cy)
    # Margin cells (nothing is scanned there; they are room to turn): aim MARGIN_PULL of a cell
    # towards the area, so the turns flown there keep clear of the flyable region's outer edge.
    pull = MARGIN_PULL * frame.cell_size_m
    area = frame.area
    e = e + pull * ((cx < 0).astype(float) - (cx >= area.lx).astype(float))
    n = n + pull * ((cy < 0).astype(float) - (cy >= area.ly).astype(float))
    times = (t1 + np.arange(q + 1, dtype=np.float64)) * dt
    tol = np.full(q + 1, tolerance_m)
    return [
        TimedWaypoints(np.stack([e[i], n[i]], 1), times, tol) for i in range(state.n)
    ]


def flown_state(
    frame: GridFrame, result: StepResult, scheduled: tuple[int, int, int]
) -> tuple[int, int, int, float, float, float]:
    """Cell, heading and position (m) of a vehicle at the end of its flown step.

    The cell is the one under the last flown sample (the scan instant). The heading is the
    cellular one, the direction of the last move. On plan (the flown cell is the scheduled
    ``(x, y, o)``'s cell) the flown cell step is the scheduled move, so it is the scheduled
    heading. Off plan it is the aircraft's ground course at the scan instant (over its last
    second of flight) snapped to the nearest of 8, so the re-planned moves start the way the
    aircraft is really going.
    """
    f = result.flown
    e1, n1, u1 = float(f["east"][-1]), float(f["north"][-1]), float(f["up"][-1])
    cx, cy = (int(c) for c in frame.cell_of(e1, n1))
    if (cx, cy) == scheduled[:2]:
        return cx, cy, scheduled[2], e1, n1, u1
    back = np.flatnonzero(f["t"] <= f["t"][-1] - 1.0)
    k = int(back[-1]) if back.size else 0
    de, dn = e1 - float(f["east"][k]), n1 - float(f["north"][k])
    o = int(radians_to_heading(track_heading(de, dn))) if math.hypot(de, dn) > 1.0 else int(
        radians_to_heading(f["heading"][-1]))
    return cx, cy, o, e1, n1, u1


def straight_first_queue(state: TeamState, area: Area, which: NDArray[np.bool_]) -> TeamState:
    """Re-queue the moves of vehicles ``which`` as the allowed move nearest to straight.

    Used for aircraft re-planned off plan: their queued moves were decided for the cell they
    missed; from where they really are, straight on (their snapped course) is the move they
    can fly best, and the planner decides freely again from the next step.
    """
    out = state.copy()
    order = np.array([1, 0, 2])
    for j in range(out.plan_ahead):
        xj, yj, oj = queued_state(out, j)
        allowed = area.allowed_moves(xj, yj, oj)
        best = order[np.argmax(allowed[:, order], axis=1)]
        out.planned[:, j] = np.where(which, best, out.planned[:, j])
    return out


def _left_area(frame: GridFrame, f: dict[str, NDArray[np.float64]]) -> float | None:
    """Time (s) of the first flown sample outside area-plus-margin (or non-finite), or None."""
    out = ~frame.in_flyable(f["east"], f["north"])
    if not out.any():
        return None
    return float(f["t"][int(np.flatnonzero(out)[0])])


def fly_search(
    scenario: Scenario,
    *,
    steps: int | None = None,
    workers: int | None = None,
    progress: ProgressFn | None = None,
    log: FlightLog | None = None,
    profile: FlightProfile | None = None,
) -> FlightRecord:
    """Fly ``scenario`` (its ``[flight]`` section) for ``steps`` steps; returns the record.

    ``profile``: the scenario's :func:`bridge.loop.preflight.preflight` (run here if not given).

    ``log``: filled step by step (each step committed whole once flown), so a caller holding it
    can take :meth:`FlightLog.record` of the finished steps when this raises, e.g. on
    ``KeyboardInterrupt`` or a failing aircraft stack; the aircraft (and worker processes) are
    shut down before the exception leaves.
    """
    from planner.simulation import advance, decide, observation, replace_states, scan_team

    log = FlightLog() if log is None else log
    wall_start = time.perf_counter()
    setup = flight_setup(scenario, profile, workers=workers)
    frame, area, dt = setup.frame, scenario.grid, setup.dt_step_s
    n_steps = scenario.steps if steps is None else steps
    eta = float(scenario.sensor.eta)
    state, strategy, rng, estimator = planner_parts(scenario)
    pending: deque[tuple[DecisionContext, NDArray[np.int64]]] = deque()  # awaiting observation
    n = state.n
    ids = state.ids.copy()
    z = scenario.initial_map()
    # t = 0: every aircraft starts trimmed over its start cell's centre and scans it.
    e0, n0 = frame.cell_centre(state.x, state.y)
    z = scan(z, scan_counts(frame, e0, n0, state.alive, setup.footprint_radius_m), eta)
    z0_total = total_uncertainty(scenario.initial_map())
    log.begin(setup, scenario, ids, n_steps, z, z0_total, state, wall_start)
    up = frame.layer_altitude(np.arange(n))

    fleet = Fleet(vehicle_setups(setup, state), workers=setup.workers)
    log.flying_start = time.perf_counter()
    try:
        if progress is not None:
            progress(StepEvent(0, z, log.certainty[0], state.x, state.y, state.o, state.alive))
        for t in range(n_steps):
            # scheduled losses take effect at the start of their step (as in run_search)
            state = _scheduled_losses(state, setup.losses, t, frame, up, log.lost, dt)
            # -- plan: decide the move t+q -> t+q+1, then advance to the scheduled t+1 --
            moves, ctx = decide(state, z, strategy, area, rng, eta)
            scheduled = advance(state, moves)
            ordered = scheduled.alive.copy()  # the step's scheduled visits
            # -- trajectory + fly: each live aircraft through its scheduled cells --
            wps = cell_waypoints(frame, scheduled, t + 1, dt, setup.tolerance_m)
            orders = [
                StepOrder(int(ids[i]), wps[i], (t + 1) * dt, float(up[i]),
                          _faults_at(setup.faults, int(ids[i]), t))
                for i in range(n) if scheduled.alive[i]
            ]
            results = fleet.step(orders)
            # -- sense: flown positions at the scan instant (t+1) dt --
            sensed = sense_step(frame, results, scheduled, ids, t, dt)
            flown, alive, ex, nx = sensed.flown, sensed.alive, sensed.east, sensed.north
            fx, fy, fo = sensed.x, sensed.y, sensed.o
            # -- update: the map from the flown scans only; the team from the flown states --
            z_before = z
            z = scan(z, scan_counts(frame, ex, nx, alive, setup.footprint_radius_m), eta)
            visit, in_box, off_plan = plan_adherence(frame, scheduled, sensed, setup.tolerance_m)
            scheduled.alive = alive
            state = scheduled
            if off_plan.any():
                state = replace_states(scheduled, fx, fy, fo, area)
                state = straight_first_queue(state, area, off_plan)
            state.alive = alive
            # -- learn (a learned estimator): the decision of step t - q, its cells now flown --
            pending.append((ctx, moves))
            if len(pending) > state.plan_ahead:
                ctx_q, moves_q = pending.popleft()
                if estimator is not None:
                    entered = TeamState(fx, fy, fo, scheduled.planned, alive, ids)
                    rewards = scan_team(z_before, entered, area, eta)[2]
                    estimator.learn(observation(ctx_q, moves_q, entered, rewards), rng)
            log.add(t + 1, z, scheduled, fx, fy, fo, alive, visit, in_box, off_plan, flown,
                    ordered)
            if progress is not None:
                progress(StepEvent(t + 1, z, log.certainty[t + 1], fx, fy, fo, alive))
            if not alive.any():
                break
    finally:
        log.flying_end = time.perf_counter()
        fleet.close()
        log.solver_stats = fleet.solver_stats()
    return log.record()


def _scheduled_losses(
    state: TeamState, losses: dict[int, int], t: int, frame: GridFrame,
    up: NDArray[np.float64], lost: dict[int, LossRecord], dt: float,
) -> TeamState:
    """Remove the vehicles whose ``[[losses]]`` step is ``t`` (recorded in ``lost``)."""
    from planner.simulation import lose

    gone = [v for v, at in losses.items() if at == t and t > 0]
    if not gone:
        return state
    for vid in gone:
        i = int(np.flatnonzero(state.ids == vid)[0])
        if state.alive[i]:
            e_l, n_l = frame.cell_centre(state.x[i], state.y[i])
            lost[vid] = LossRecord(vid, t, t * dt, "scheduled loss", float(e_l), float(n_l),
                                   float(up[i]))  # fmt: skip
    return lose(state, gone)


@dataclass
class SensedStep:
    """What a flown step left for the map and the team: tracks, who is alive, where each is.

    ``east``/``north``: (n,) m at the scan instant (NaN for vehicles not flying); ``x, y, o``:
    (n,) the flown cells and headings (the scheduled ones for vehicles not flying).
    """

    flown: StepFlown
    alive: NDArray[np.bool_]
    east: NDArray[np.float64]
    north: NDArray[np.float64]
    x: NDArray[np.int64]
    y: NDArray[np.int64]
    o: NDArray[np.int64]


def sense_step(
    frame: GridFrame, results: dict[int, StepResult], scheduled: TeamState,
    ids: NDArray[np.int64], t: int, dt: float,
) -> SensedStep:
    """Turn the fleet's results of step ``t`` into flown states and losses (tracks cut there)."""
    n = scheduled.n
    out = SensedStep(
        StepFlown(frame, n), scheduled.alive.copy(), np.full(n, np.nan), np.full(n, np.nan),
        scheduled.x.copy(), scheduled.y.copy(), scheduled.o.copy(),
    )
    for i in range(n):
        vid = int(ids[i])
        if vid not in results:
            continue
        r = results[vid]
        reason, when = _loss_of(frame, r, (t + 1) * dt)
        if reason is not None:  # keep the track up to the loss only
            r = _until(r, when)
        out.flown.add(i, r, t)
        if reason is None:
            cx, cy, co, e1, n1, _ = flown_state(
                frame, r, (int(scheduled.x[i]), int(scheduled.y[i]), int(scheduled.o[i]))
            )
            out.x[i], out.y[i], out.o[i], out.east[i], out.north[i] = cx, cy, co, e1, n1
        else:
            out.alive[i] = False
            f = r.flown
            out.flown.lost[vid] = LossRecord(vid, t + 1, when, reason, float(f["east"][-1]),
                                             float(f["north"][-1]), float(f["up"][-1]))
    return out


def plan_adherence(
    frame: GridFrame, scheduled: TeamState, sensed: SensedStep, tolerance_m: float
) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]:
    """Per vehicle: scheduled cell visited, inside its waypoint box, off plan (cell or heading).

    All False for vehicles not alive at the scan instant.
    """
    alive = sensed.alive
    ce, cn = frame.cell_centre(scheduled.x, scheduled.y)
    in_box = alive & (np.maximum(np.abs(sensed.east - ce), np.abs(sensed.north - cn))
                      <= tolerance_m)  # fmt: skip
    visit = alive & (sensed.x == scheduled.x) & (sensed.y == scheduled.y)
    off_plan = alive & ((sensed.x != scheduled.x) | (sensed.y != scheduled.y)
                        | (sensed.o != scheduled.o))  # fmt: skip
    return visit, in_box, off_plan


def _faults_at(faults: dict[int, tuple[int, Fault]], vid: int, step: int) -> tuple[Fault, ...]:
    """Faults switched on for vehicle ``vid`` at ``step * dt`` (the step ``step -> step+1``)."""
    f = faults.get(vid)
    return (f[1],) if f is not None and f[0] == step else ()


def _until(r: StepResult, t_loss: float) -> StepResult:
    """``r`` with its flown samples cut after ``t_loss`` (s); at least one sample is kept."""
    import dataclasses

    keep = r.flown["t"] <= t_loss + 1e-9
    keep[0] = True
    return dataclasses.replace(r, flown={k: v[keep] for k, v in r.flown.items()})


def _loss_of(frame: GridFrame, r: StepResult, t_end: float) -> tuple[str | None, float]:
    """Why (and when, s) a vehicle was lost in its step, or ``(None, t_end)``."""
    if r.lost is not None:
        return r.lost[0], r.lost[1]
    f = r.flown
    if not all(np.all(np.isfinite(f[k])) for k in ("east", "north", "up")):
        return "nan", float(f["t"][-1])
    left = _left_area(frame, f)
    if left is not None:
        return "left area-plus-margin", left
    if f["t"].size == 0 or f["t"][-1] < t_end - 0.5:
        return "stopped early", float(f["t"][-1]) if f["t"].size else t_end
    return None, t_end
