"""Tracking overhead and tracking quality of the guided JSBSim aircraft.

(a) Overhead: wall time of a guided flight (``Autopilot.fly``, guidance at its default 10 Hz,
and at 20 Hz for comparison; JSBSim at 120 Hz) divided by the wall time of bare
``FGFDMExec.run()`` stepping of the same model for the same aircraft-seconds. Bare and guided
run back to back in each of ``--repeats`` repeats; the headline is the median over repeats of
each repeat's ratio (robust when other jobs share the machine), beside it the same in process
CPU time and the ratio of the best times. Target <= 1.3.

(b) Quality per supported aircraft on a route of 45-degree turns at the smallest flyable cell
size ``min_cell_size(v_cruise, planning bank)`` (random turns, seeded), where the planning bank
is ``TrajectorySettings.bank_share`` (0.85) of the usable bank: references leave the rest to
the guidance, whose bank command saturates at 0.95 of the usable bank:
  - route "arcs": the analytic reference (cell-centre polygon, corners rounded by arcs flown
    at the planning bank, ``flight.arcs``), flown in one go;
  - route "arcs100" (stress row, not a target): arcs at the full usable bank at their own,
    smaller, smallest cell; the guidance has no bank left to correct with there, so the
    cross-track error is large by design, but the bank must still stay within the envelope;
  - route "casadi": the same waypoints, one per cell at ``dt = cell / v_cruise``, replanned
    by ``flight.trajectory.TrajectoryGenerator`` from the flown state at every waypoint time
    and flown until the next one (cross-track against the reference in force).
Printed: p95 cross-track error as a share of the cell (target < 15 %), p95 timing error, max
bank vs the usable bank limit, max load factor vs its limit, min airspeed margin over stall,
and for "casadi" the generator's fallbacks.

    .venv/bin/python benchmarks/tracking.py [--turns 24] [--seed 3] [--seconds 20] [--repeats 15]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from flight.aircraft import Aircraft
from flight.arcs import arc_reference
from flight.checks import cross_track, track_report
from flight.envelope import SUPPORTED_MODELS, envelope_for, min_cell_size
from flight.guidance import Autopilot, FlownTrack
from flight.local_frame import LocalFrame
from flight.reference import Reference
from flight.routes import random_turns, turn_route
from flight.trajectory_settings import FlightLimits, TrajectorySettings

FRAME = LocalFrame(47.0, 8.0, 400.0)
UP = 300.0


def planning_bank(model: str) -> float:
    """Return the bank (rad) references plan to: the generator's share of the usable bank."""
    return FlightLimits.from_envelope(envelope_for(model), TrajectorySettings()).bank_max_rad


_FIELDS = ("t", "east", "north", "up", "heading", "bank", "airspeed", "load_factor", "lat",
           "lon", "alt")  # fmt: skip


def overhead(model: str, seconds: float, repeats: int) -> dict[str, list[tuple[float, float]]]:
    """(wall, CPU) times (s) per repeat of bare stepping and of guided flight at 10 and 20 Hz.

    Each repeat runs the three back to back, so one repeat's ratios see the same machine load.
    """
    env = envelope_for(model)
    v = env.v_cruise_mps
    bank = planning_bank(model)
    cell = min_cell_size(v, bank)
    cells = math.ceil(seconds * v / cell) + 2
    turns = np.tile([0, 1, 0, -1], cells // 4 + 1)[:cells]
    ref = arc_reference(turns, cell, v, bank, up_m=UP)
    runs: dict[str, list[tuple[float, float]]] = {"bare": [], "10 Hz": [], "20 Hz": []}
    for _ in range(repeats):
        ac = Aircraft(model, FRAME)
        ac.trim(0.0, 0.0, UP, 0.0, v)
        fdm, n = ac.fdm, round(seconds / ac.dt)
        w0, c0 = time.perf_counter(), time.process_time()
        for _ in range(n):
            fdm.run()
        runs["bare"].append((time.perf_counter() - w0, time.process_time() - c0))
        for hz in (10.0, 20.0):
            ac = Aircraft(model, FRAME)
            ac.trim(0.0, 0.0, UP, 0.0, v)
            pilot = Autopilot(ac, guidance_hz=hz)
            w0, c0 = time.perf_counter(), time.process_time()
            pilot.fly(ref, seconds)
            runs[f"{hz:.0f} Hz"].append((time.perf_counter() - w0, time.process_time() - c0))
    return runs


def fly_arcs(
    model: str, turns: np.ndarray, full_bank: bool = False
) -> tuple[FlownTrack, Reference, float]:
    """Fly the analytic arc reference of ``turns``; return track, reference and cell (m)."""
    env = envelope_for(model)
    v = env.v_cruise_mps
    bank = env.usable_bank_rad if full_bank else planning_bank(model)
    cell = min_cell_size(v, bank)
    ref = arc_reference(turns, cell, v, bank, up_m=UP)
    ac = Aircraft(model, FRAME)
    ac.trim(0.0, 0.0, UP, 0.0, v)
    return Autopilot(ac).fly(ref, float(ref.t[-1])), ref, cell


def fly_casadi(model: str, turns: np.ndarray) -> tuple[FlownTrack, np.ndarray, np.ndarray, int]:
    """Fly the route replanned by the CasADi generator at every waypoint.

    Returns the joined track, the per-sample cross-track (m) and timing (s) errors against
    the reference in force, and the number of fallbacks.
    """
    from flight.trajectory import TrajectoryGenerator

    env = envelope_for(model)
    v = env.v_cruise_mps
    cell = min_cell_size(v, planning_bank(model))
    route = turn_route(turns, cell, cell / v)
    gen = TrajectoryGenerator(env)
    ac = Aircraft(model, FRAME)
    ac.trim(0.0, 0.0, UP, 0.0, v)
    pilot = Autopilot(ac)
    parts: list[FlownTrack] = []
    dists: list[np.ndarray] = []
    timings: list[np.ndarray] = []
    for t_next in route.time[:-1]:
        s = ac.state
        ref = gen.plan(s.time, s.east, s.north, s.heading, s.roll, s.airspeed, route, up=UP)
        part = pilot.fly(ref, float(t_next))
        if parts:  # the first sample repeats the previous part's last one
            part = FlownTrack(**{f: getattr(part, f)[1:] for f in _FIELDS}, lost=part.lost)
        d, tm = cross_track(part, ref)
        parts.append(part)
        dists.append(d)
        timings.append(tm)
        if part.lost is not None:
            break
    fields = {f: np.concatenate([getattr(p, f) for p in parts]) for f in _FIELDS}
    joined = FlownTrack(**fields, lost=parts[-1].lost)
    return joined, np.concatenate(dists), np.concatenate(timings), gen.stats.fallbacks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--turns", type=int, default=24, help="cells on the route")
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=20.0, help="flight time for (a)")
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--no-casadi", action="store_true", help="skip the CasADi route")
    args = parser.parse_args()

    print("(a) tracking overhead: guided flight / bare FGFDMExec.run(), "
          f"{args.seconds:.0f} s of flight, {args.repeats} back-to-back repeats; ratios: median "
          "over repeats of each repeat's ratio (wall; CPU), and best guided / best bare; "
          "target <= 1.3")  # fmt: skip
    print(f"{'model':>10} {'bare s':>7} | {'10 Hz':>6} {'cpu':>5} {'best':>5} | "
          f"{'20 Hz':>6} {'cpu':>5} {'best':>5}")  # fmt: skip
    for model in SUPPORTED_MODELS:
        runs = overhead(model, args.seconds, args.repeats)
        bare = np.asarray(runs["bare"])
        cols = []
        for key in ("10 Hz", "20 Hz"):
            guided = np.asarray(runs[key])
            ratio = np.median(guided / bare, axis=0)
            best = guided[:, 0].min() / bare[:, 0].min()
            cols.append(f"{ratio[0]:6.2f} {ratio[1]:5.2f} {best:5.2f}")
        print(f"{model:>10} {bare[:, 0].min():7.3f} | {cols[0]} | {cols[1]}")

    rng = np.random.default_rng(args.seed)
    turns = random_turns(args.turns, rng)
    turns[0] = 0
    print(f"\n(b) tracking quality, {args.turns} cells of random 45-degree turns (seed "
          f"{args.seed}) at the smallest flyable cell; target p95 cross-track < 15 %")  # fmt: skip
    print(f"{'model':>10} {'route':>7} {'cell m':>7} {'p95 xt m':>9} {'share':>6} "
          f"{'p95 dt s':>8} {'bank/lim deg':>13} {'n/lim':>10} {'min dv m/s':>10} "
          f"{'fallbk':>6} {'in env':>6} lost")  # fmt: skip
    routes = ["arcs", "arcs100"] if args.no_casadi else ["arcs", "casadi", "arcs100"]
    for model in SUPPORTED_MODELS:
        env = envelope_for(model)
        for route in routes:
            if route.startswith("arcs"):
                flown, ref, cell = fly_arcs(model, turns, full_bank=route == "arcs100")
                rep = track_report(flown, ref, env)
                p95, tp95, fb = rep.cross_track_p95_m, rep.timing_p95_s, "-"
            else:
                cell = min_cell_size(env.v_cruise_mps, planning_bank(model))
                flown, dist, timing, n_fb = fly_casadi(model, turns)
                rep = track_report(flown, None, env)
                p95 = float(np.percentile(dist, 95))
                tp95 = float(np.percentile(np.abs(timing), 95))
                fb = str(n_fb)
            lost = flown.lost.reason if flown.lost else "-"
            print(
                f"{model:>10} {route:>7} {cell:7.1f} {p95:9.1f} {p95 / cell:6.1%} {tp95:8.2f} "
                f"{math.degrees(rep.max_bank_rad):6.1f}/{math.degrees(rep.bank_limit_rad):<6.1f} "
                f"{rep.max_load_factor:4.2f}/{rep.load_factor_limit:<5.2f} "
                f"{rep.min_airspeed_margin_mps:10.1f} {fb:>6} {rep.within_envelope!s:>6} {lost}"
            )


if __name__ == "__main__":
    main()
