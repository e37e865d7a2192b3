"""The flown closed loop on the paper scenario: speed, overhead over bare JSBSim, coupling fidelity.

Measured side by side in one run (``scenarios/paper-flight.toml``: 15 c172x, 20 x 20 cells):

* **speed**: wall time of the flown run, real-time factor (mission seconds per wall second)
  and aircraft-seconds per wall second, for each worker count asked (``--workers 1 2``);
* **closed-loop overhead** over bare JSBSim stepping of the same aircraft-seconds (the same
  model at the same integration rate, trimmed, controls fixed, no guidance, no trajectory
  generation, one process; its rate measured in CPU time over ``--bare-seconds``
  aircraft-seconds before and after each run, and again interleaved with the run itself,
  ``--interleave-seconds`` after every step, which sees the same machine state as the run),
  target <= 1.5, at equal parallelism: by CPU time (all the
  run's processes' CPU seconds / bare CPU seconds: equal work, independent of other load) and
  by wall time (the run's wall time on W processes over the bare time spread ideally over the
  same W processes). The wall time over one-process bare time is printed too, labelled as not
  like for like when W > 1;
* **coupling fidelity**: share of scheduled cell visits really flown (target >= 99.5 %) and
  steps to 98 % certainty flown vs the grid-only run of the same strategy and seed (target
  within 5 %).

With ``--uncompiled-too`` each worker count is flown twice, side by side: with the trajectory
solver on CasADi's virtual machine, then compiled (:mod:`flight.solver_cache`, the default of
flown runs; compiled beforehand, so no run pays the compiler), and the runs must agree.

Usage: ``python benchmarks/closed_loop.py [--steps N] [--workers 1 2] [--scenario PATH]
[--uncompiled-too]``.
``--steps`` reduces the run (the printout says what was run). The machine's other load shows
in the figures: run it on an idle machine for numbers to quote.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from bridge.config.scenario import load_scenario
from bridge.loop.closed_loop import fly_search, grid_only_certainty
from bridge.loop.preflight import FlightProfile, preflight
from flight.local_frame import LocalFrame
from flight.models import make_fdm, trim_level
from planner.certainty import steps_to

ROOT = Path(__file__).resolve().parents[1]
LABEL = {True: "compiled", False: "VM"}
"""How the printout names a trajectory solver compiled or not."""


def trimmed_fdm(model: str, rate_hz: float, airspeed: float) -> Any:
    """Make a bare JSBSim instance trimmed level at ``airspeed`` 300 m up (controls fixed)."""
    fdm = make_fdm(model, None, rate_hz)
    frame = LocalFrame(47.3977, 8.5456, 0.0)
    lat, lon, alt = frame.to_geodetic(0.0, 0.0, 300.0)
    trim_level(fdm, lat, lon, alt, 0.0, 0.0, airspeed)
    return fdm


def bare_jsbsim_rate(model: str, rate_hz: float, seconds: float, airspeed: float) -> float:
    """Aircraft-seconds of bare JSBSim stepping per CPU second (trimmed, fixed controls).

    CPU time, not wall time, so other load on the machine does not enter the rate.
    """
    fdm = trimmed_fdm(model, rate_hz, airspeed)
    n = int(seconds * rate_hz)
    run = fdm.run
    t0 = time.process_time()
    for _ in range(n):
        run()
    return seconds / (time.process_time() - t0)


class InterleavedBare:
    """Bare JSBSim stepping between the flown run's steps, so both see the same machine.

    Called after every flown step (``fly_search``'s progress hook), it steps one trimmed
    aircraft ``seconds_per_step`` aircraft-seconds with fixed controls and keeps the CPU and
    wall time that took; the benchmark subtracts both from the run's. The machine's speed
    drifts by 15 % and more within a run here, so before/after measurements alone mislead.
    """

    def __init__(self, model: str, rate_hz: float, airspeed: float, seconds_per_step: float):
        self.fdm = trimmed_fdm(model, rate_hz, airspeed)
        self.n = max(1, int(seconds_per_step * rate_hz))
        self.dt = 1.0 / rate_hz
        self.ac_s = 0.0
        self.cpu_s = 0.0
        self.wall_s = 0.0

    def __call__(self, _event: object) -> None:
        """Step the bare aircraft once more (one flown step has finished)."""
        run = self.fdm.run
        w0, c0 = time.perf_counter(), time.process_time()
        for _ in range(self.n):
            run()
        self.cpu_s += time.process_time() - c0
        self.wall_s += time.perf_counter() - w0
        self.ac_s += self.n * self.dt

    @property
    def rate(self) -> float:
        """Aircraft-seconds per CPU second of the interleaved bare stepping."""
        return self.ac_s / self.cpu_s if self.cpu_s > 0 else float("nan")


def cpu_seconds() -> float:
    """CPU seconds used so far by this process and its finished children (user + system)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios/paper-flight.toml")
    parser.add_argument("--steps", type=int, default=None, help="fewer steps than the scenario")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--bare-seconds", type=float, default=600.0)
    parser.add_argument("--interleave-seconds", type=float, default=10.0,
                        help="bare aircraft-seconds stepped after every flown step")
    parser.add_argument("--uncompiled-too", action="store_true",
                        help="also fly each worker count with the solver uncompiled")
    args = parser.parse_args()

    sc = load_scenario(args.scenario, steps=args.steps)
    spec = sc.flight
    if spec is None:
        raise SystemExit(f"{args.scenario} has no [flight] section")
    profile = preflight(sc)  # measured once, outside the timed runs
    n = sc.team.n_vehicles
    print(f"scenario {sc.name}: {n} x {spec.model_names}, {sc.area.lx} x {sc.area.ly} cells of "
          f"{spec.cell_size_m:g} m, {sc.steps} steps of {profile.dt_step_s:.2f} s "
          f"({sc.steps * profile.dt_step_s:.0f} s of mission), strategy {sc.strategy.kind}, "
          f"seed {sc.seed}; {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")

    t0 = time.perf_counter()
    grid = grid_only_certainty(sc)
    grid_s = time.perf_counter() - t0

    rate_hz = 120.0

    def bare() -> float:
        """Mean over the team's models of the best of three short bare measurements."""
        return float(np.mean([
            max(bare_jsbsim_rate(m, rate_hz, args.bare_seconds / 3, profile.airspeed_mps)
                for _ in range(3))
            for m in spec.model_names
        ]))

    # bare stepping is measured just before and just after each flown run (the machine's
    # other load drifts), and each run is compared with the mean of its two neighbours
    def solver(compiled: bool) -> FlightProfile:
        """Return the profile with the trajectory solver compiled or not."""
        return dataclasses.replace(profile, trajectory=dataclasses.replace(
            profile.trajectory, compiled=compiled))

    fly_search(sc, steps=1, workers=1, profile=solver(True))  # compiles, if not cached yet
    runs = [(w, c) for w in args.workers
            for c in ((False, True) if args.uncompiled_too else (profile.trajectory.compiled,))]
    rows = []
    records = []
    rates = [bare()]
    interleaved = []
    for w, compiled in runs:
        side = InterleavedBare(spec.model_names[0], rate_hz, profile.airspeed_mps,
                               args.interleave_seconds)  # fmt: skip
        t0, c0 = time.perf_counter(), cpu_seconds()
        rec = fly_search(sc, workers=w, progress=side, profile=solver(compiled))
        wall = time.perf_counter() - t0 - side.wall_s
        cpu = cpu_seconds() - c0 - side.cpu_s
        rates.append(bare())
        records.append(rec)
        rows.append((w, compiled, wall, cpu, rec, 0.5 * (rates[-2] + rates[-1])))
        interleaved.append(side)

    print()
    print(f"bare JSBSim ({', '.join(spec.model_names)} at {rate_hz:g} Hz, best of 3 x "
          f"{args.bare_seconds / 3:g} aircraft-s, before/after each run): "
          + ", ".join(f"{r:.0f}" for r in rates) + " aircraft-s per CPU s")
    print(f"grid-only run of the same plan: {grid_s:.2f} s wall")
    print()
    print("overhead of the flown run over bare JSBSim stepping of the same aircraft-seconds "
          "(bare s: CPU s of 1 process):")
    print("  ovh CPU  = CPU s of all the run's processes (W workers + parent) / bare s   "
          "[equal work, any parallelism]")
    print("  ovh wall = wall s of the run on W processes / (bare s / W)                  "
          "[both at parallelism W; W = 1: wall / bare s]")
    print("  wall/bare1 = wall s on W processes / bare s on 1 process                    "
          "[NOT like for like when W > 1]")
    print(f"{'workers':>7} {'solver':>8} {'wall s':>8} {'CPU s':>7} {'mission s':>9} "
          f"{'RT factor':>9} {'ac-s/s':>7} {'bare s':>7} {'ovh CPU':>8} {'ovh wall':>8} "
          f"{'wall/bare1':>10} {'solve s':>8} {'fly s':>7}")
    for w, compiled, wall, cpu, rec, bare_rate in rows:
        ac_s = rec.timing["aircraft_seconds"]
        mission = rec.steps * rec.dt_step_s
        bare_s = ac_s / bare_rate
        print(f"{w:7d} {LABEL[compiled]:>8} {wall:8.1f} {cpu:7.1f} {mission:9.0f} "
              f"{mission / wall:9.1f} "
              f"{ac_s / wall:7.0f} {bare_s:7.1f} {cpu / bare_s:8.2f} {wall * w / bare_s:8.2f} "
              f"{wall / bare_s:10.2f} {rec.timing['solve_s']:8.1f} {rec.timing['fly_s']:7.1f}")
    print()
    print(f"the same, against bare stepping interleaved with the run ({args.interleave_seconds:g} "
          "aircraft-s after every step, in the parent process; its time is left out of the run's):")
    print(f"{'workers':>7} {'solver':>8} {'bare ac-s/CPU s':>15} {'bare s':>7} {'ovh CPU':>8} "
          f"{'ovh wall':>8}")
    for (w, compiled, wall, cpu, rec, _), side in zip(rows, interleaved, strict=True):
        bare_s = rec.timing["aircraft_seconds"] / side.rate
        print(f"{w:7d} {LABEL[compiled]:>8} {side.rate:15.0f} {bare_s:7.1f} {cpu / bare_s:8.2f} "
              f"{wall * w / bare_s:8.2f}")
    stats = [r[4].fallbacks for r in rows]
    print("replan solve time (generator's median / max over vehicles, wall ms): "
          + ", ".join(f"{w} workers {LABEL[c]} {1e3 * s['median_solve_s']:.2f} / "
                      f"{1e3 * s['max_solve_s']:.1f}"
                      for (w, c, *_), s in zip(rows, stats, strict=True)))
    if len(rows) > 1:
        base = rows[0][2]
        for w, compiled, wall, *_ in rows[1:]:
            print(f"speed-up of {w} workers {LABEL[compiled]} over {rows[0][0]} "
                  f"{LABEL[rows[0][1]]}: {base / wall:.2f}x")
        r0 = records[0]
        same = all(np.array_equal(r0.z, r.z) and np.array_equal(r0.flown_x, r.flown_x)
                   and np.array_equal(r0.flown_y, r.flown_y)
                   and r0.envelope["realised"] == r.envelope["realised"]
                   and r0.cross_track_m == r.cross_track_m for r in records[1:])
        print(f"flown runs identical across worker counts and solvers: {same}")

    rec = records[0]
    flown98 = steps_to(rec.certainty, 98)
    grid98 = steps_to(grid, 98)
    print()
    print(f"{'coupling fidelity':<40} {'measured':>12} {'target':>10}")
    print(f"{'scheduled cell visits flown':<40} {100 * rec.visit_share:11.2f}% {'>= 99.5%':>10}")
    print(f"{'  inside the waypoint box':<40} {100 * rec.box_share:11.2f}%")
    ratio = (flown98 / grid98) if flown98 is not None and grid98 else float("nan")
    print(f"{'steps to 98 % flown / grid-only':<40} "
          f"{str(flown98) + ' / ' + str(grid98):>12} {'<= 1.05':>10}  (ratio {ratio:.3f})")
    print(f"{'generator fallbacks':<40} {rec.fallbacks['fallbacks']:>5} of "
          f"{rec.fallbacks['solves']} solves")
    print(f"{'aircraft lost':<40} {len(rec.losses):>12}")
    env = rec.envelope["realised"]
    print(f"{'max bank / load factor':<40} {env['max_bank_deg']:7.1f} deg / "
          f"{env['max_load_factor']:.2f} g (limits {rec.envelope['limits']['bank_deg']:.0f} deg"
          f" / {rec.envelope['limits']['load_factor']:.1f} g)")
    print(f"{'cross-track p95 (median / worst step)':<40} "
          f"{rec.cross_track_m.get('median_of_p95', float('nan')):7.2f} / "
          f"{rec.cross_track_m.get('worst_p95', float('nan')):.2f} m")


if __name__ == "__main__":
    main()
