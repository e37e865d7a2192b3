"""Bounds of every scenario size, chosen from what the model or this machine can hold.

Each field of the schema carries a finite range (:mod:`bridge.config.scenario`,
:mod:`bridge.config.flight`); the ones here are shared, or are the reasons for them. Beyond the
per-field ranges, one estimate of the run's memory and one of its work are checked when a
scenario is read, before anything is allocated (:func:`run_cost`), so that no combination of
fields that are each in range can end in a ``MemoryError`` or a run that never finishes.

Measured on this 2-core machine (numpy 2, torch CPU): the viable-set iteration of
:mod:`planner.viability` holds about 1.4 kB per flyable cell (1.39 GB, 8 s for 1002 x 1002).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

MAX_FLYABLE_CELLS = 1_000_000
"""Cells of area-plus-margin, ``(lx + 2 margin) (ly + 2 margin)``: the viable set of 10**6 cells
takes about 1.4 GB and 8 s to find (a 1000 x 1000 area)."""

MAX_SIDE = MAX_FLYABLE_CELLS
"""Largest ``lx``, ``ly`` and cell coordinate (a 1 x 10**6 strip still fits the cell count)."""

MAX_MARGIN = 1000
"""Margin cells: a turn needs at most a few (Prop. 3 holds from 2); 1000 keeps one bound."""

MAX_STEPS = 1_000_000
"""Steps of a search (and ``learning.n_train``, ``n_eval``): the paper needs a few hundred."""

MAX_TEAM = 10_000
"""Vehicles in a team: the planner benchmark runs 8000 at 2 M decisions/s."""

MAX_FLOWN_TEAM = 256
"""Vehicles in a flown team: one JSBSim model each (a few MB and one 120 Hz simulation each)."""

MAX_HIDDEN = 64
"""Tanh units per sub-network (paper: 6): a Levenberg-Marquardt step solves a P x P system per
network, P = 8 hidden + 1, so 64 units already costs 500x the paper's network per step."""

MAX_WINDOW = 100_000
"""``learning.lm.window``, steps of experience per vehicle (default 64)."""

MAX_LM_ITERATIONS = 100
"""``learning.lm.iterations`` per update (default 3)."""

MAX_DAMPING = 1e20
"""Largest Levenberg-Marquardt damping (``mu_*``): beyond it a step is zero in float64."""

MIN_THRESHOLD = 1e-100
"""Smallest ``sensor.C``: the map plot's colour floor ``C**2`` must stay a normal float64."""

MAX_SEED = 2**63 - 1
"""Largest seed: torch's generator takes a 64-bit seed (numpy takes any)."""

MAX_SCENARIO_BYTES = 4 * 2**20
"""Largest scenario file (shipped ones are about 2 kB; 10 000 explicit starts about 0.8 MB)."""

MAX_MASK_BYTES = 64 * 2**20
"""Largest ``prior_mask`` file (10**6 cells as int64 ``.npy`` are 8 MB, as CSV about 2 MB)."""

MAX_DEPTH = 8
"""Deepest nesting of tables and lists in a scenario file (the schema's deepest is 4:
``targets.cells[i][j]``); deeper input is refused before the schema walks it."""

MEMORY_BUDGET_BYTES = 2 * 2**30
"""Estimated memory a run may use (this machine has 2 cores, shared, and about 20 GB free)."""

OPS_PER_SECOND = 1e10
"""The rate (operations per second, one core of this machine) the work estimate counts in."""

WORK_BUDGET = 1e13
"""Estimated elementary operations a run may take (about 17 minutes on this machine)."""

AIRSPEED_GUESS_MPS = 30.0
"""Airspeed a flown run's work is estimated at when the scenario leaves it to the aircraft (a
slow light aircraft's: faster ones fly their cells in less time, so the estimate is high)."""

VIABILITY_BYTES_PER_CELL = 1500
"""Memory of the viable-set iteration per flyable cell (1.4 kB measured, rounded up)."""


@dataclass(frozen=True)
class RunSize:
    """The sizes of a run that set its memory and work (cells, vehicles, steps, learner)."""

    flyable_cells: int
    searched_cells: int
    vehicles: int
    steps: int
    flown: bool = False
    footprint_cells: int = 0
    learner_sets: int = 0
    learner_samples: int = 0
    hidden: int = 0
    iterations: int = 0
    aircraft_seconds: float = 0.0


@dataclass(frozen=True)
class RunCost:
    """Estimated memory (bytes) and work (operations) of a run, each split by what it is for."""

    memory: dict[str, float]
    work: dict[str, float]

    @property
    def memory_bytes(self) -> float:
        """Total estimated memory, bytes."""
        return sum(self.memory.values())

    @property
    def operations(self) -> float:
        """Total estimated work, elementary operations."""
        return sum(self.work.values())


def run_cost(size: RunSize) -> RunCost:
    """Estimate a run's memory and work from its sizes (order of magnitude, rounded up).

    Memory: the viable set (1.5 kB per flyable cell), maps (100 B per cell), the team (1 kB per
    vehicle), a flown run's per-vehicle look table ``(n, lx, ly)`` and footprint offsets, the
    learner's windows and Levenberg-Marquardt Jacobians ``(G, W, P)`` and ``P x P`` systems.
    Work, in operations at :data:`OPS_PER_SECOND`, rounded up from grid runs timed on this
    machine: per step 3e6 (0.2-0.3 ms of Python whatever the size), 50 per flyable cell (5 ns:
    a 200 x 200 area adds 0.2 ms), 5e4 per vehicle (4 us: 150 vehicles add 0.5 ms), the
    learner's ``iterations * G * (2 W P**2 + P**3)`` flops (a DL step of the paper setting
    measured 8.6 ms against 5.7 estimated); a flown run adds 2e7 per aircraft-second (bare
    JSBSim at 120 Hz plus the closed loop's 1.35: about 1.7 ms of CPU per aircraft-second).
    """
    p = 8 * size.hidden + 1 if size.hidden else 0
    nets = 3 * size.learner_sets
    per_net = 3 * size.learner_samples / max(nets, 1)
    memory = {
        "viability": float(VIABILITY_BYTES_PER_CELL * size.flyable_cells),
        "maps": 100.0 * size.flyable_cells,
        "team": 1000.0 * size.vehicles,
        "sensing": float(size.vehicles) * (
            size.searched_cells + 60 * size.footprint_cells if size.flown else 0),
        "learner": 8.0 * (40 * size.learner_samples + 4 * nets * per_net * p + 3 * nets * p * p),
    }
    work = {
        "step": 3e6 * size.steps,
        "map": 50.0 * size.flyable_cells * size.steps,
        "team": 5e4 * size.vehicles * size.steps,
        "learner": float(size.iterations) * nets * (2 * per_net * p * p + p**3) * size.steps,
        "sensing": 10.0 * size.vehicles * size.footprint_cells * size.steps if size.flown else 0,
        "flight": 2e7 * size.aircraft_seconds,
    }
    return RunCost(memory, work)


def footprint_cells(radius_m: float | None, cell_m: float) -> int:
    """Cells a footprint of ``radius_m`` m tests per look: ``(2 ceil(r / s) + 3)**2``, 0 if none."""
    if not radius_m:
        return 0
    return (2 * math.ceil(radius_m / cell_m) + 3) ** 2


def show_bytes(n: float) -> str:
    """Render a byte count shortly (``1.4 GiB``)."""
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("kiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n:.0f} B"
