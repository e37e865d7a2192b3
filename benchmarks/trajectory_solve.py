"""Trajectory generator solve times over a 200-waypoint random route of 45-degree turns.

Closed loop with the generator alone: at each waypoint's scheduled time the aircraft state is
taken from the previous reference (optionally perturbed, standing in for tracking error) and the
next ``horizon_waypoints`` waypoints are replanned. The same route is run warm-started (the
normal mode) and cold (warm start forgotten before every solve), side by side; and both again
with only the next 2 waypoints known at each replan (what the flown loop knows at q = 1).
Printed: median,
p99 and max solve time per replan (wall, ms; and process CPU time, which a loaded machine
disturbs less), the whole ``plan`` call time, iterations,
failures, fallbacks and box misses; and how often a purely straight-line schedule (centre to
centre at ``distance / dt``) would need speeds outside the envelope or accelerations beyond the
limit, which is why diagonal steps are scheduled by the optimiser inside boxes instead.

Default aircraft: a c172x-like envelope built directly (30 deg bank, 15 deg/s, stall 25 m/s,
v_max 60 m/s, 3.8 g) at 35 m/s with 300 m cells (dt = cell / speed), 1 m/s^2 and a 0.25 s
budget: the settings the flown loop uses, on cells that are flyable at the planning bank
(250 m cells at 0.5 m/s^2 are below the diagonal minimum, and fallbacks cascade there).
``--model c172x`` uses the measured ``envelope_for`` and its cruise speed instead; ``--speed``
sets the straight-step speed (``dt = cell / speed``).

    .venv/bin/python benchmarks/trajectory_solve.py [--waypoints 200] [--seed 1] [--noise 1]
        [--cell 300] [--accel 1.0] [--budget 0.25]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from flight.envelope import Envelope, envelope_for, min_cell_size
from flight.reference import TimedWaypoints
from flight.routes import random_turns, straight_line_speeds, turn_route
from flight.trajectory import TrajectoryGenerator
from flight.trajectory_settings import TrajectorySettings


def fly(
    gen: TrajectoryGenerator,
    route: TimedWaypoints,
    v0: float,
    *,
    cold: bool,
    noise: float,
    rng: np.random.Generator,
    known: int | None = None,
) -> tuple[list[float], float, int]:
    """Replan at every waypoint time: plan wall times (s), max centre offset (m), first fallback.

    ``known``: how many upcoming waypoints the generator is told at each replan (None: all;
    2 is what the flown loop knows at q = 1, the cells entered at t+1 and t+2). The first
    fallback is the index of the first replan that fell back (the number of replans if none);
    after one, the aircraft here stays off the fixed schedule, so later ones tend to follow
    (the flown loop instead replans its cells from where the aircraft is).
    """
    state = np.array([0.0, 0.0, 0.0, 0.0, v0])
    t0 = 0.0
    plan_times: list[float] = []
    worst = 0.0
    first = len(route.time) - 1
    scale = np.array([5.0, 5.0, math.radians(2.0), math.radians(2.0), 0.5]) * noise
    for i in range(len(route.time) - 1):
        if cold:
            gen.reset()
        wps = route
        if known is not None:
            upto = slice(i, i + known)
            wps = TimedWaypoints(route.position[upto], route.time[upto], route.tolerance[upto])
        start = time.perf_counter()
        ref = gen.plan(t0, *state, wps)
        plan_times.append(time.perf_counter() - start)
        if ref.fallback:
            first = min(first, i)
        t0 = float(route.time[i])
        s = ref.sample(t0)
        state = np.array([s["east"], s["north"], s["heading"], s["bank"], s["airspeed"]])
        worst = max(worst, float(np.abs(state[:2] - route.position[i]).max()))
        state = state + scale * rng.standard_normal(5)
    return plan_times, worst, first


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--waypoints", type=int, default=200)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--cell", type=float, default=300.0, help="cell size, m")
    parser.add_argument("--model", default=None, help="use envelope_for(MODEL) and its cruise")
    parser.add_argument("--speed", type=float, default=None, help="straight-step speed, m/s")
    parser.add_argument("--noise", type=float, default=1.0, help="tracking-error scale (0 = none)")
    parser.add_argument("--accel", type=float, default=1.0, help="accel_max_mps2, m/s^2")
    parser.add_argument("--budget", type=float, default=0.25, help="time_budget_s per solve, s")
    args = parser.parse_args()

    if args.model:
        env = envelope_for(args.model)
        speed = env.v_cruise_mps
    else:
        env = Envelope("c172x-like", math.radians(30), math.radians(15), 25.0, 60.0, 35.0, 3.8)
        speed = 35.0
    if args.speed is not None:
        speed = args.speed
    settings = TrajectorySettings(accel_max_mps2=args.accel, time_budget_s=args.budget)
    dt = args.cell / speed
    turns = random_turns(args.waypoints, np.random.default_rng(args.seed))
    turns[0] = 0  # the first move is straight (the planner's default first move)
    route = turn_route(turns, args.cell, dt)
    bank = env.usable_bank_rad
    plan_bank = TrajectoryGenerator(env, settings).limits.bank_max_rad
    print(
        f"{env.model}: speed {speed:.1f} m/s, cell {args.cell:.0f} m, dt {dt:.2f} s, usable bank "
        f"{math.degrees(bank):.0f} deg (planning {math.degrees(plan_bank):.1f}), min cell at the "
        f"planning bank {min_cell_size(speed, plan_bank):.0f} m straight / "
        f"{min_cell_size(math.sqrt(2) * speed, plan_bank, diagonal=True):.0f} m diagonal at "
        f"sqrt(2) speed; accel {settings.accel_max_mps2} m/s^2; "
        f"horizon {settings.horizon_waypoints} waypoints x {settings.nodes_per_waypoint} intervals"
    )

    rows = {}
    modes = {"warm": None, "cold": None, "warm 2 known": 2, "cold 2 known": 2}
    for mode, known in modes.items():
        gen = TrajectoryGenerator(env, settings)
        plan_t, worst, first = fly(
            gen,
            route,
            speed,
            cold=mode.startswith("cold"),
            noise=args.noise,
            rng=np.random.default_rng(args.seed + 1),
            known=known,
        )
        st = gen.stats
        solve = np.asarray(st.solve_times_s) * 1e3
        cpu = np.asarray(st.solve_cpu_s) * 1e3
        rows[mode] = {
            "median ms": float(np.median(solve)),
            "p99 ms": float(np.percentile(solve, 99)),
            "max ms": float(np.max(solve)),
            "cpu median ms": float(np.median(cpu)),
            "cpu p99 ms": float(np.percentile(cpu, 99)),
            "plan median ms": float(np.median(plan_t) * 1e3),
            "mean iter": float(np.mean(st.iterations)),
            "max iter": float(np.max(st.iterations)),
            "solves": float(st.solves),
            "failures": float(st.failures),
            "over budget": float(st.over_budget),
            "fallbacks": float(st.fallbacks),
            "first fallback": float(first),
            "infeasible": float(st.infeasible),
            "box misses": float(st.box_misses),
            "worst offset m": worst,
        }
        if st.fallback_reasons:
            kinds = sorted({r.split(" by ")[0] for r in st.fallback_reasons})
            print(f"  {mode} fallback reasons: {kinds}")

    print(
        f"\nall known = the next {settings.horizon_waypoints} waypoints; 2 known = only the next"
        " two (the flown loop at q = 1), the rest of the horizon padded by the generator"
    )
    print(
        f"{'':>16} {'warm':>10} {'cold':>10} {'cold/warm':>10} {'warm 2kn':>10} {'cold 2kn':>10} "
        f"{'cold/warm':>10}"
    )
    for key in rows["warm"]:
        cells = []
        for w_mode, c_mode in (("warm", "cold"), ("warm 2 known", "cold 2 known")):
            w, c = rows[w_mode][key], rows[c_mode][key]
            ratio = f"{c / w:10.2f}" if w > 0 else f"{'-':>10}"
            cells.append(f"{w:10.2f} {c:10.2f} {ratio}")
        print(f"{key:>16} {' '.join(cells)}")

    lim = TrajectoryGenerator(env, settings).limits
    sp = straight_line_speeds(route, (0.0, 0.0), 0.0)
    outside = (sp < lim.v_lo_mps) | (sp > lim.v_hi_mps)
    accel = np.abs(np.diff(np.concatenate([[speed], sp]))) / dt
    print(
        f"\nstraight-line schedule over {sp.size} legs: speeds {sp.min():.1f}-{sp.max():.1f} m/s; "
        f"outside [{lim.v_lo_mps:.1f}, {lim.v_hi_mps:.1f}] m/s: {outside.sum()} "
        f"({100 * outside.mean():.0f} %); speed steps needing > {lim.accel_max_mps2} m/s^2: "
        f"{(accel > lim.accel_max_mps2).sum()} ({100 * (accel > lim.accel_max_mps2).mean():.0f} %)"
    )


if __name__ == "__main__":
    main()
