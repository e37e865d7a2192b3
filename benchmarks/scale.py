"""How the flown loop scales with the team: real-time factor, memory per aircraft, time growth.

Flies ``scenarios/scale-100.toml`` (60 x 60 cells of 300 m, c172x) with the team cut to each
of ``--sizes`` (default 15, 50, 100 aircraft, the same area and layout) on ``--workers``
(default 2: the parent flies its share, one worker the rest), ``--steps`` planner steps each,
on each of ``--executors`` (default both, side by side: for each size local worker processes,
then Ray actors, so both see the same machine state), and prints per run: wall and CPU
seconds, the real-time factor (mission seconds per wall second), aircraft-seconds per wall
second, the peak resident memory of the run's processes per aircraft, and the growth of wall
time per step against the smallest team on the same executor (linear in the team: the ratio
of sizes); for Ray, also its wall time per step against the processes' at that size.

How it is measured (from ``/proc``, after every flown step, keeping the step whose sum is
largest): the run's processes are this one and its fleet workers. Local workers are this
process's children started by :mod:`flight.worker_process`; Ray actors are found among its
descendants (Ray's raylet starts them) by their process title, ``ray::WorkerShare``. The rest of
the Ray session (GCS, raylet, agents, idle workers), started once before the first run (its
start time printed once, not in any run's), is a fixed cost shown apart ("Ray MB") and not
counted per aircraft. With Ray among the executors this process has Ray's driver loaded in every
row, local ones included (run ``--executors local`` alone for the local figures without it). CPU
seconds: this process and its finished children (local workers are joined when
the fleet closes); for Ray, this process plus the actors' user and system time at the last
step (since each actor's process started).

Usage: ``python benchmarks/scale.py [--steps N] [--sizes 15 50 100] [--workers W]
[--executors local ray]``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from bridge.config.scenario import Scenario, scenario_from_dict
from bridge.loop.closed_loop import fly_search
from bridge.loop.preflight import preflight
from bridge.runners.executors import ray_session
from flight.fleet import EXECUTORS, Executor
from flight.worker_process import BOOT
from planner.simulation import StepEvent

ROOT = Path(__file__).resolve().parents[1]
PAGE_KB = os.sysconf("SC_PAGE_SIZE") / 1024.0
TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")
ACTOR_TITLE = b"ray::WorkerShare"
"""How a Ray actor flying a fleet share names its process (Ray's ``ray::<class>``)."""
WORKER_MARK = BOOT.encode()
"""In the command line of a local worker process (the program it runs)."""


def scenario(path: Path, n: int, steps: int) -> Scenario:
    """Load the scale scenario with its team cut to ``n`` aircraft and ``steps`` steps."""
    data = tomllib.loads(path.read_text())
    data["team"]["count"] = n
    data["steps"] = steps
    data["name"] = f"{data['name']}-{n}"
    return scenario_from_dict(data, source=str(path), base_dir=path.parent)


def rss_mb(pid: int) -> float:
    """Resident memory (MB) of process ``pid`` (0 if it is gone)."""
    try:
        pages = int(Path(f"/proc/{pid}/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return 0.0
    return pages * PAGE_KB / 1024.0


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far (0 if it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return 0.0
    return (int(fields[11]) + int(fields[12])) * TICK_S  # utime, stime (fields 14, 15)


def parents() -> dict[int, int]:
    """Every process id with its parent's (from ``/proc/*/stat``)."""
    out = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            out[int(stat.parent.name)] = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
    return out


def descendants(pid: int, ppid: dict[int, int]) -> list[int]:
    """Process ids below ``pid`` (children, their children, ...) in the map ``ppid``."""
    below: dict[int, list[int]] = {}
    for child, parent in ppid.items():
        below.setdefault(parent, []).append(child)
    out, todo = [], list(below.get(pid, []))
    while todo:
        p = todo.pop()
        out.append(p)
        todo.extend(below.get(p, []))
    return out


def cmdline(pid: int) -> bytes:
    """Read the command line of ``pid`` as its title shows it (empty if it is gone)."""
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def fleet_workers(executor: Executor, me: int, ppid: dict[int, int]) -> list[int]:
    """List the processes flying the fleet shares of ``me``: worker children, or Ray actors."""
    if executor == "ray":
        return [p for p in descendants(me, ppid) if cmdline(p).startswith(ACTOR_TITLE)]
    return [p for p, parent in ppid.items() if parent == me and WORKER_MARK in cmdline(p)]


@dataclass
class PeakMemory:
    """After every flown step, the resident memory (MB) of the run's processes at their peak.

    ``ray_mb``: the rest of this process's descendants then (the Ray session's processes).
    ``actors_cpu_s``: the Ray actors' CPU seconds at the last step.
    """

    executor: Executor
    peak: float = 0.0
    per_process: list[float] = field(default_factory=list)
    ray_mb: float = 0.0
    actors_cpu_s: float = 0.0

    def __call__(self, _event: StepEvent) -> None:
        """Sample the run's processes once more (a step has been flown)."""
        me, ppid = os.getpid(), parents()
        workers = fleet_workers(self.executor, me, ppid)
        sizes = [rss_mb(me), *(rss_mb(p) for p in workers)]
        if self.executor == "ray":
            self.actors_cpu_s = sum(cpu_s(p) for p in workers)
        if sum(sizes) > self.peak:
            rest = [p for p in descendants(me, ppid) if p not in workers]
            self.ray_mb = sum(rss_mb(p) for p in rest) if self.executor == "ray" else 0.0
            self.peak, self.per_process = sum(sizes), sizes


def cpu_seconds() -> float:
    """CPU seconds of this process and its finished children (user + system)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


@dataclass(frozen=True)
class Figures:
    """One run's figures (s, MB)."""

    start_s: float
    wall_s: float
    cpu_s: float
    mission_s: float
    flying_s: float
    aircraft_s: float
    steps: int
    visit_share: float
    memory: PeakMemory

    @property
    def per_step_s(self) -> float:
        """Wall seconds per flown step (the fleet built)."""
        return self.flying_s / self.steps


def fly(sc: Scenario, workers: int, executor: Executor) -> Figures:
    """Fly ``sc`` on ``workers`` of ``executor``, sampling memory after every step."""
    profile = preflight(sc)
    mem = PeakMemory(executor)
    first: list[float] = []
    t0, c0 = time.perf_counter(), cpu_seconds()

    def progress(event: StepEvent) -> None:
        """Time the start (step 0: fleet built) and sample memory after every step."""
        if not first:
            first.append(time.perf_counter())
        mem(event)

    rec = fly_search(sc, workers=workers, executor=executor, progress=progress, profile=profile)
    wall, cpu = time.perf_counter() - t0, cpu_seconds() - c0 + mem.actors_cpu_s
    start = first[0] - t0
    return Figures(start, wall, cpu, rec.steps * rec.dt_step_s, wall - start,
                   float(rec.timing["aircraft_seconds"]), rec.steps, rec.visit_share, mem)


HEADER = (f"{'executor':>8} {'aircraft':>8} {'start s':>8} {'wall s':>7} {'CPU s':>7} "
          f"{'mission s':>9} {'RT factor':>9} {'ac-s/s':>7} {'wall s/step':>11} {'growth':>7} "
          f"{'size ratio':>10} {'RSS MB':>7} {'MB/ac':>6} {'processes MB':>14} {'Ray MB':>7} "
          f"{'vs local':>8} {'visits':>7}")


def row(executor: str, n: int, f: Figures, base: tuple[int, float], local: Figures | None) -> str:
    """One line of the table: ``base`` the smallest team's size and wall s per step."""
    vs = f"{f.per_step_s / local.per_step_s:8.2f}" if local is not None else f"{'':>8}"
    ray = f"{f.memory.ray_mb:7.0f}" if executor == "ray" else f"{'':>7}"
    m = f.memory
    return (f"{executor:>8} {n:8d} {f.start_s:8.1f} {f.wall_s:7.1f} {f.cpu_s:7.1f} "
            f"{f.mission_s:9.0f} {f.mission_s / f.flying_s:9.1f} {f.aircraft_s / f.flying_s:7.0f} "
            f"{f.per_step_s:11.2f} {f.per_step_s / base[1]:7.2f} {n / base[0]:10.2f} "
            f"{m.peak:7.0f} {m.peak / n:6.1f} {'+'.join(f'{x:.0f}' for x in m.per_process):>14} "
            f"{ray} {vs} {100 * f.visit_share:6.1f}%")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios/scale-100.toml")
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--sizes", type=int, nargs="+", default=[15, 50, 100])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--executors", choices=EXECUTORS, nargs="+", default=list(EXECUTORS))
    args = parser.parse_args()

    print(f"{args.scenario.name}: {args.steps} steps per size on {args.workers} workers "
          f"({', '.join(args.executors)}); {os.cpu_count()} cores, load average "
          f"{os.getloadavg()[0]:.2f}")
    with contextlib.ExitStack() as stack:
        if "ray" in args.executors:
            t0 = time.perf_counter()
            stack.enter_context(ray_session(args.workers))
            print(f"Ray session started in {time.perf_counter() - t0:.1f} s (in no run's figures)")
        print(HEADER)
        base: dict[str, tuple[int, float]] = {}
        for n in args.sizes:
            done: dict[str, Figures] = {}
            for executor in args.executors:
                f = fly(scenario(args.scenario, n, args.steps), args.workers, executor)
                base.setdefault(executor, (n, f.per_step_s))
                local = done.get("local") if executor == "ray" else None
                print(row(executor, n, f, base[executor], local), flush=True)
                done[executor] = f
    print("RT factor and ac-s/s over the flying (wall after the fleet is built); start s: "
          "search built, aircraft trimmed, solvers loaded (on Ray: actors started too); "
          "growth: wall s per step over the smallest team's on the same executor; vs local: "
          "Ray's wall s per step over the local processes' at that size; processes MB: this "
          "process + each worker")


if __name__ == "__main__":
    main()
