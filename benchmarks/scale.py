"""How the flown loop scales with the team: real-time factor, memory per aircraft, time growth.

Flies ``scenarios/scale-100.toml`` (60 x 60 cells of 300 m, c172x) with the team cut to each
of ``--sizes`` (default 15, 50, 100 aircraft, the same area and layout) on ``--workers``
processes (default 2: the parent flies its share, one worker the rest), ``--steps`` planner
steps each, and prints per size: wall and CPU seconds (all processes), the real-time factor
(mission seconds per wall second), aircraft-seconds per wall second, the peak resident memory
of the run's processes (sampled after every step, from ``/proc``) per aircraft, and the
growth of wall time per step against the smallest team (linear in the team: the ratio of
sizes). Flown runs on Ray actors are not supported (:class:`flight.fleet.Fleet` spreads
aircraft over local processes only; Ray runs whole flown runs in experiments).

Usage: ``python benchmarks/scale.py [--steps N] [--sizes 15 50 100] [--workers W]``.
"""

from __future__ import annotations

import argparse
import os
import time
import tomllib
from pathlib import Path

from bridge.config.scenario import Scenario, scenario_from_dict
from bridge.loop.closed_loop import fly_search
from bridge.loop.flight_log import StepEvent
from bridge.loop.preflight import preflight

ROOT = Path(__file__).resolve().parents[1]
PAGE_KB = os.sysconf("SC_PAGE_SIZE") / 1024.0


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


def children(pid: int) -> list[int]:
    """Process ids whose parent is ``pid`` (from ``/proc/*/stat``)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


class PeakMemory:
    """After every flown step, the resident memory of this process and its children (MB)."""

    def __init__(self) -> None:
        self.peak = 0.0
        self.per_process: list[float] = []

    def __call__(self, _event: StepEvent) -> None:
        """Sample the run's processes once more (a step has been flown)."""
        me = os.getpid()
        sizes = [rss_mb(me), *(rss_mb(c) for c in children(me))]
        if sum(sizes) > self.peak:
            self.peak, self.per_process = sum(sizes), sizes


def cpu_seconds() -> float:
    """CPU seconds of this process and its finished children (user + system)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios/scale-100.toml")
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--sizes", type=int, nargs="+", default=[15, 50, 100])
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()

    print(f"{args.scenario.name}: {args.steps} steps per size on {args.workers} processes; "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    print(f"{'aircraft':>8} {'start s':>8} {'wall s':>7} {'CPU s':>7} {'mission s':>9} "
          f"{'RT factor':>9} {'ac-s/s':>7} {'wall s/step':>11} {'growth':>7} {'size ratio':>10} "
          f"{'RSS MB':>7} {'MB/ac':>6} {'processes MB':>14} {'visits':>7}")
    base: tuple[int, float] | None = None
    for n in args.sizes:
        sc = scenario(args.scenario, n, args.steps)
        profile = preflight(sc)
        mem = PeakMemory()
        first: list[float] = []
        t0, c0 = time.perf_counter(), cpu_seconds()

        def progress(event: StepEvent, mem: PeakMemory = mem, first: list[float] = first) -> None:
            """Time the start (step 0: fleet built) and sample memory after every step."""
            if not first:
                first.append(time.perf_counter())
            mem(event)

        rec = fly_search(sc, workers=args.workers, progress=progress, profile=profile)
        wall, cpu = time.perf_counter() - t0, cpu_seconds() - c0
        start = first[0] - t0
        flying = wall - start
        mission = rec.steps * rec.dt_step_s
        per_step = flying / rec.steps
        if base is None:
            base = (n, per_step)
        print(f"{n:8d} {start:8.1f} {wall:7.1f} {cpu:7.1f} {mission:9.0f} {mission / flying:9.1f} "
              f"{rec.timing['aircraft_seconds'] / flying:7.0f} {per_step:11.2f} "
              f"{per_step / base[1]:7.2f} {n / base[0]:10.2f} {mem.peak:7.0f} "
              f"{mem.peak / n:6.1f} {'+'.join(f'{m:.0f}' for m in mem.per_process):>14} "
              f"{100 * rec.visit_share:6.1f}%")
    print("RT factor and ac-s/s over the flying (wall after the fleet is built); start s: "
          "search built, aircraft trimmed, solvers loaded; growth: wall s per step over the "
          "smallest team's")


if __name__ == "__main__":
    main()
