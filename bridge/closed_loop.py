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
   (:mod:`bridge.sensing`); lost aircraft scan nothing;
5. **update**: the map takes those scans only, and the team's state at ``t+1`` becomes each
   aircraft's *flown* cell and heading (see :func:`flown_state`: on plan the scheduled move's
   heading, off plan the flown ground course snapped to the nearest of 8); an aircraft off
   plan is re-planned from there (the planner keeps it viable or picks a viable recovery near
   the edge, and its queued moves become the allowed move nearest to straight on).

Time: one planner step is ``dt_step`` seconds (default ``cell / airspeed``); see
:mod:`bridge.flight_spec` for how diagonal steps are kept on schedule. Aircraft that crash,
stall, return NaN or leave area-plus-margin leave the team with their reason and time; the rest
carry on.
"""

from __future__ import annotations

import math
import re
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bridge.fleet import Fault, Fleet, StepOrder, StepResult, VehicleSetup, Wind
from bridge.flight_outputs import FlightRecord, LossRecord, TrackBuffer
from bridge.flight_spec import TRAJECTORY_SETTINGS as TRAJECTORY_SETTINGS  # re-exported
from bridge.frames import GridFrame, heading_to_radians, radians_to_heading, track_heading
from bridge.scenario import Scenario, ScenarioError
from bridge.sensing import scan_counts
from flight.envelope import Envelope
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

KEEP_IN_M = 20.0
"""Distance (m) inside area-plus-margin's edge that references are kept to (the generator's
``keep_in``): an aircraft is lost for leaving that region, and tracking errors are a few m."""

ProgressFn = Callable[[StepEvent], None]
"""Called after every flown step (and once for step 0, the start)."""


@dataclass(frozen=True)
class FlightSetup:
    """A scenario's ``[flight]`` section resolved for ``n`` vehicles (SI units).

    ``faults``: ``{vehicle id: (step, kind)}`` induced failures; ``losses``: ``{vehicle id:
    step}`` scheduled removals (the grid model's ``[[losses]]``).
    """

    frame: GridFrame
    models: tuple[str, ...]
    envelopes: tuple[Envelope, ...]
    aircraft_dir: str | None
    airspeed_mps: float
    dt_step_s: float
    tolerance_m: float
    footprint_radius_m: float | None
    wind: Wind | None
    workers: int
    faults: dict[int, tuple[int, Fault]]
    losses: dict[int, int]
    trajectory: dict[str, Any]


def flight_setup(scenario: Scenario, *, workers: int | None = None) -> FlightSetup:
    """Resolve ``scenario.flight`` (raises ScenarioError when the scenario has none)."""
    spec = scenario.flight
    if spec is None:
        raise ScenarioError(f"{scenario.name}: no [flight] section, nothing to fly")
    # the model list and the failures were checked against the team when the scenario was read
    models = spec.models_for(scenario.team.n_vehicles)
    faults: dict[int, tuple[int, Fault]] = {f.vehicle: (f.step, f.kind) for f in spec.failures}
    frame = GridFrame(
        scenario.grid, float(spec.cell_size_m), origin_lat_deg=float(spec.origin_lat),
        origin_lon_deg=float(spec.origin_lon), base_altitude_m=float(spec.base_altitude_m),
        layer_spacing_m=float(spec.layer_spacing_m),
    )
    wind = None
    if spec.wind is not None:
        wind = Wind(float(spec.wind.speed_mps), math.radians(float(spec.wind.from_deg)),
                    spec.wind.turbulence, bool(spec.wind.planned))
    return FlightSetup(
        frame=frame,
        models=models,
        envelopes=tuple(spec.envelope(m) for m in models),
        aircraft_dir=spec.aircraft_dir,
        airspeed_mps=spec.nominal_airspeed,
        dt_step_s=spec.dt_step,
        tolerance_m=float(spec.tolerance_share) * 0.5 * float(spec.cell_size_m),
        footprint_radius_m=None if spec.footprint_radius_m is None else float(
            spec.footprint_radius_m),
        wind=wind,
        workers=int(workers if workers is not None else spec.workers),
        faults=faults,
        losses=dict(scenario.loss_schedule),
        trajectory=dict(TRAJECTORY_SETTINGS),
    )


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


def vehicle_setups(setup: FlightSetup, state: TeamState) -> list[VehicleSetup]:
    """Trimmed start of each vehicle: its start cell's centre, its layer, its heading."""
    fr = setup.frame
    e, n = fr.cell_centre(state.x, state.y)
    up = fr.layer_altitude(np.arange(state.n))
    psi = heading_to_radians(state.o)
    e_lo, e_hi, n_lo, n_hi = fr.flyable_bounds()
    keep_in = (e_lo + KEEP_IN_M, e_hi - KEEP_IN_M, n_lo + KEEP_IN_M, n_hi - KEEP_IN_M)
    return [
        VehicleSetup(
            vehicle_id=int(state.ids[i]), model=setup.models[i],
            aircraft_dir=setup.aircraft_dir, envelope=setup.envelopes[i],
            origin=(fr.origin_lat_deg, fr.origin_lon_deg, fr.origin_alt_m),
            start=(float(e[i]), float(n[i]), float(up[i])), heading_rad=float(psi[i]),
            airspeed_mps=setup.airspeed_mps, wind=setup.wind, trajectory=setup.trajectory,
            keep_in=keep_in,
        )
        for i in range(state.n)
    ]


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
) -> FlightRecord:
    """Fly ``scenario`` (its ``[flight]`` section) for ``steps`` steps; returns the record.

    ``log``: filled step by step (each step committed whole once flown), so a caller holding it
    can take :meth:`FlightLog.record` of the finished steps when this raises, e.g. on
    ``KeyboardInterrupt`` or a failing aircraft stack; the aircraft (and worker processes) are
    shut down before the exception leaves.
    """
    from planner.simulation import advance, decide, observation, replace_states, scan_team

    log = FlightLog() if log is None else log
    wall_start = time.perf_counter()
    setup = flight_setup(scenario, workers=workers)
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

    flown: _StepFlown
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
        _StepFlown(frame, n), scheduled.alive.copy(), np.full(n, np.nan), np.full(n, np.nan),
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


def _skip_first(f: dict[str, NDArray[np.float64]], t: int) -> tuple[NDArray[np.float64], ...]:
    """Flown columns in TrackBuffer order; steps after the first drop their shared first sample."""
    s = slice(1, None) if t > 0 and f["t"].size > 1 else slice(None)
    return tuple(f[k][s] for k in ("t", "east", "north", "up", "heading", "bank", "airspeed"))


def _ref_columns(r: dict[str, NDArray[np.float64]]) -> tuple[NDArray[np.float64], ...]:
    return tuple(r[k] for k in ("t", "east", "north", "up", "heading", "bank", "airspeed"))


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


def _reason_kind(reason: str) -> str:
    """Drop the measured figure from a fallback reason, so the summary counts group by kind.

    ``"box missed by 3.1 m"`` -> ``"box missed"``, ``"over budget: 12.3 ms"`` -> ``"over
    budget"``; a solver status (``"solver: Maximum_Iterations_Exceeded"``) is kept whole.
    """
    return re.sub(r"(:| by) -?[\d.]+ m?s?$", "", reason) or "fallback"


def _fallback_summary(
    count: int, reasons: dict[str, int], stats: dict[int, dict[str, float]]
) -> dict[str, Any]:
    solves = sum(s.get("solves", 0.0) for s in stats.values())
    times = [s.get("median_s", 0.0) for s in stats.values()]
    return {
        "solves": int(solves),
        "fallbacks": int(count),
        "share": float(count / solves) if solves else 0.0,
        "reasons": reasons,
        "median_solve_s": float(np.median(times)) if times else 0.0,
        "max_solve_s": float(max((s.get("max_s", 0.0) for s in stats.values()), default=0.0)),
    }


def _envelope_summary(
    reports: list[dict[str, float]], setup: FlightSetup
) -> dict[str, dict[str, float]]:
    """Realised maxima over every step and vehicle, beside the tightest limits."""
    env = min(setup.envelopes, key=lambda e: e.usable_bank_rad)

    def worst(key: str, fn: Callable[[list[float]], float]) -> float:
        vals = [r[key] for r in reports if key in r and math.isfinite(r[key])]
        return float(fn(vals)) if vals else float("nan")

    return {
        "realised": {
            "max_bank_deg": math.degrees(worst("max_bank_rad", max)),
            "max_load_factor": worst("max_load_factor", max),
            "max_turn_rate_deg_s": math.degrees(worst("max_turn_rate_rad_s", max)),
            "min_airspeed_margin_mps": worst("min_airspeed_margin_mps", min),
        },
        "limits": {
            "bank_deg": math.degrees(env.usable_bank_rad),
            "load_factor": env.load_factor_max,
            "stall_mps": min(e.v_min_mps for e in setup.envelopes),
        },
    }


def _cross_track_summary(reports: list[dict[str, float]]) -> dict[str, float]:
    """Cross-track error (m): worst per-step p50/p95/max over every step and vehicle."""
    out: dict[str, float] = {}
    for key in ("cross_track_p50_m", "cross_track_p95_m", "cross_track_max_m"):
        vals = [r[key] for r in reports if key in r and math.isfinite(r[key])]
        if vals:
            short = key.removeprefix("cross_track_").removesuffix("_m")
            out[f"median_of_{short}"] = float(np.median(vals))
            out[f"worst_{short}"] = float(np.max(vals))
    return out


class _StepFlown:
    """What the aircraft flew in one step, gathered before the step is committed to the log."""

    def __init__(self, frame: GridFrame, n: int) -> None:
        self.frame = frame
        self.flown = TrackBuffer()
        self.planned = TrackBuffer()
        self.fallback = np.zeros(n, bool)
        self.reasons: list[str] = []
        self.solve_s = 0.0
        self.fly_s = 0.0
        self.reports: list[dict[str, float]] = []
        self.lost: dict[int, LossRecord] = {}

    def add(self, i: int, r: StepResult, t: int) -> None:
        """Take vehicle ``i``'s result ``r`` of step ``t`` (cut at its loss, if lost)."""
        self.flown.add(self.frame, r.vehicle_id, *_skip_first(r.flown, t))
        self.planned.add(self.frame, r.vehicle_id, *_ref_columns(r.reference))
        if r.fallback:
            self.fallback[i] = True
            self.reasons.append(_reason_kind(r.fallback_reason))
        self.solve_s += r.solve_time_s
        self.fly_s += r.fly_time_s
        if r.report:
            self.reports.append(r.report)


class FlightLog:
    """The record of a flown run being flown; :meth:`record` gives the steps finished so far.

    :func:`fly_search` fills it (:meth:`begin` once, then :meth:`add` per finished step, each
    step whole), so a caller that passed one in keeps the finished steps when the flight is
    interrupted or fails.
    """

    def __init__(self) -> None:
        self.started = False
        self.steps = 0
        self.lost: dict[int, LossRecord] = {}
        self.solver_stats: dict[int, dict[str, float]] = {}
        self.flying_start: float | None = None
        self.flying_end: float | None = None

    def begin(
        self, setup: FlightSetup, scenario: Scenario, ids: NDArray[np.int64], n_steps: int,
        z: NDArray[np.float64], z0_total: float, state: TeamState, wall_start: float,
    ) -> None:
        """Start the log at ``t = 0``: map ``z`` after the start scan, team ``state``."""
        n = state.n
        shape = (n_steps + 1, n)
        self.setup, self.ids, self.wall_start = setup, ids, wall_start
        self.eta, self.C = float(scenario.sensor.eta), float(scenario.sensor.C)
        self.z = [z.copy()]
        self.z0 = z0_total
        self.certainty: list[float] = [1.0 - total_uncertainty(z) / z0_total]
        self.sx, self.sy, self.so = (np.zeros(shape, np.int64) for _ in range(3))
        self.fx, self.fy, self.fo = (np.zeros(shape, np.int64) for _ in range(3))
        for a, b in ((self.sx, state.x), (self.sy, state.y), (self.so, state.o),
                     (self.fx, state.x), (self.fy, state.y), (self.fo, state.o)):
            a[0] = b
        self.alive = np.zeros(shape, bool)
        self.alive[0] = state.alive
        self.visit = np.zeros((n_steps, n), bool)
        self.ordered = np.zeros((n_steps, n), bool)
        self.box = np.zeros((n_steps, n), bool)
        self.replan = np.zeros((n_steps, n), bool)
        self.fb_steps = np.zeros((n_steps, n), bool)
        self.flown_buf, self.planned_buf = TrackBuffer(), TrackBuffer()
        self.reports: list[dict[str, float]] = []
        self.fallback_reasons: dict[str, int] = {}
        self.solve_s = self.fly_s = 0.0
        self.steps = 0
        self.started = True

    def add(
        self, t1: int, z: NDArray[np.float64], sched: TeamState, fx: NDArray[np.int64],
        fy: NDArray[np.int64], fo: NDArray[np.int64], alive: NDArray[np.bool_],
        visit: NDArray[np.bool_], box: NDArray[np.bool_], replan: NDArray[np.bool_],
        flown: _StepFlown, ordered: NDArray[np.bool_],
    ) -> None:
        """Commit finished step ``t1`` (``t1 - 1 -> t1``); the step counts once this returns."""
        self.z.append(z.copy())
        self.certainty.append(1.0 - total_uncertainty(z) / self.z0)
        self.sx[t1], self.sy[t1], self.so[t1] = sched.x, sched.y, sched.o
        self.fx[t1], self.fy[t1], self.fo[t1] = fx, fy, fo
        self.alive[t1] = alive
        self.visit[t1 - 1], self.box[t1 - 1], self.replan[t1 - 1] = visit, box, replan
        self.ordered[t1 - 1] = ordered
        self.fb_steps[t1 - 1] = flown.fallback
        self.flown_buf.extend(flown.flown)
        self.planned_buf.extend(flown.planned)
        for key in flown.reasons:
            self.fallback_reasons[key] = self.fallback_reasons.get(key, 0) + 1
        self.solve_s += flown.solve_s
        self.fly_s += flown.fly_s
        self.reports.extend(flown.reports)
        self.lost.update(flown.lost)
        self.steps = t1

    def record(self) -> FlightRecord:
        """Build the :class:`FlightRecord` of steps ``0 .. self.steps`` (raises before begin)."""
        if not self.started:
            raise RuntimeError("FlightLog.record: the flight never started (nothing flown)")
        k, setup = self.steps, self.setup
        end = self.flying_end if self.flying_end is not None else time.perf_counter()
        start = self.flying_start if self.flying_start is not None else end
        return FlightRecord(
            frame=setup.frame, ids=self.ids, models=setup.models, dt_step_s=setup.dt_step_s,
            eta=self.eta, C=self.C,
            z=np.stack(self.z[: k + 1]), certainty=np.array(self.certainty[: k + 1]),
            scheduled_x=self.sx[: k + 1], scheduled_y=self.sy[: k + 1],
            scheduled_o=self.so[: k + 1], flown_x=self.fx[: k + 1],
            flown_y=self.fy[: k + 1], flown_o=self.fo[: k + 1],
            alive=self.alive[: k + 1], visit_flown=self.visit[:k],
            in_box=self.box[:k], replans=self.replan[:k],
            planned=self.planned_buf.table(), flown=self.flown_buf.table(),
            losses=sorted(self.lost.values(), key=lambda x: (x.time_s, x.vehicle_id)),
            fallbacks=_fallback_summary(int(self.fb_steps[:k].sum()), self.fallback_reasons,
                                        self.solver_stats),
            envelope=_envelope_summary(self.reports, setup),
            cross_track_m=_cross_track_summary(self.reports),
            fallback_steps=self.fb_steps[:k],
            ordered=self.ordered[:k],
            timing={
                "wall_s": time.perf_counter() - self.wall_start,
                "flying_wall_s": end - start,
                "solve_s": self.solve_s,
                "fly_s": self.fly_s,
                "workers": float(setup.workers),
                "aircraft_seconds": float(self.alive[1 : k + 1].sum() * setup.dt_step_s),
            },
        )
