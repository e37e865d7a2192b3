"""Routes mined from the planner's own grid searches of the scenario, at seeds not its own.

``validate --fly`` bounds a mission by flying the worst manoeuvre sequences the planner can
produce. The geometric families (:mod:`bridge.validation.manoeuvres`) cover the extremes one can
name; these cover the sequences the scenario's own strategy, area, keep-outs and team really
produce: the scenario is searched on the grid (cheap: no flight) at :data:`SEARCHES` seeds
drawn from a stream of its own seed (so never the mission's own plan, except by chance), and
each vehicle's scheduled states are cut into windows. The windows with the most manoeuvring
(:func:`severity`: turns, turn reversals, straight/diagonal switches, margin cells, turns
downwind) are kept, :data:`WINDOWS` of them, each with :data:`LEAD` moves of run-up so the
aircraft arrives in the window in motion, as in a mission; and each search's first
``LEAD + WINDOW`` moves of every vehicle (:data:`START_WINDOWS` vehicles at most), flown from
the start as a mission starts (trimmed in still air, the wind switched on at once): the
slowest moment of a mission in wind is often that start transient, and what follows it
depends on the planner's first moves.

The searches use the scenario's strategy without its training phase (an estimator untrained
still orders moves the planner can produce) and without its scheduled losses.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from bridge.build import build_search
from bridge.config.scenario import Scenario
from bridge.loop.setup import grid_frame
from bridge.validation.manoeuvres import Manoeuvre
from planner.headings import N_HEADINGS
from planner.simulation import run_search
from planner.viability import Area

SEARCHES = 8
"""Grid searches mined per scenario (each at its own seed)."""

SEARCH_STEPS = 120
"""Steps of each mined search (more than a short mission has: the planner may go on)."""

WINDOW = 8
"""Moves of a window that are scored."""

LEAD = 8
"""Moves of run-up flown before each window (not scored): a mission's worst bank may come
from the speed and position a reversal six or seven moves earlier left the aircraft in."""

WINDOWS = 24
"""Windows kept (the most severe; a vehicle's windows do not overlap)."""

START_MOVES = LEAD + WINDOW
"""Moves of each start window, flown from a search's start: the run-up and one window (16)."""

START_WINDOWS = 4
"""Vehicles (spread over the team) whose start windows are flown, per search."""

DOWNWIND_DEG = 67.5
"""A turn counts as downwind when its course is within this of the wind's (the ground speed,
so the bank a turn of the cell's radius needs, is then the highest)."""

SALT = 0x6D696E6564  # "mined"
"""Mixed into the scenario's seed to draw the searches' seeds."""


def search_seeds(seed: int, count: int = SEARCHES) -> list[int]:
    """Seeds of the mined searches: drawn from a stream of ``seed`` and :data:`SALT`."""
    state = np.random.SeedSequence([seed, SALT]).generate_state(count, dtype=np.uint64)
    return [int(s >> np.uint64(1)) for s in state]  # below 2**63, as a scenario's seed must be


def scheduled_states(scenario: Scenario, steps: int) -> list[NDArray[np.int64]]:
    """Each vehicle's states ``(steps+1, 3)`` ``x, y, o`` in a grid search of ``scenario``."""
    parts = build_search(scenario)
    rows = list(run_search(parts.team, parts.z_prior, parts.strategy, parts.params, parts.rng,
                           steps, estimator=parts.estimator,
                           communication=parts.communication))
    states = np.stack([np.stack([r.state.x, r.state.y, r.state.o], 1) for r in rows], 0)
    return [states[:, i, :].astype(np.int64) for i in range(states.shape[1])]


def severity(
    area: Area, states: NDArray[np.int64], downwind: NDArray[np.bool_] | None = None
) -> float:
    """Manoeuvring in a window of states ``(k+1, 3)``: what stresses the flight.

    Each 45-degree turn counts 1, a turn of the other sense than the turn before 2 (the bank
    swings limit to limit), a switch between straight and diagonal headings 1 (the speed
    steps by sqrt 2), each state in a margin cell 1 (the keep-in box and the margin pull),
    each turn into a heading marked in ``downwind`` (8,) one more (the most bank).
    """
    o = states[:, 2]
    turns = ((np.diff(o) + 4) % 8) - 4  # -1, 0, +1 (45-degree turns)
    nz = turns[turns != 0]
    reversals = int(np.count_nonzero(nz[1:] != nz[:-1]))
    switches = int(np.count_nonzero(np.diff(o % 2) != 0))
    x, y = states[:, 0], states[:, 1]
    margin = int(np.count_nonzero((x < 0) | (x >= area.lx) | (y < 0) | (y >= area.ly)))
    down = 0 if downwind is None else int(np.count_nonzero(downwind[o[1:]] & (turns != 0)))
    return float(np.count_nonzero(turns) + 2 * reversals + switches + margin + down)


def downwind_headings(scenario: Scenario) -> NDArray[np.bool_] | None:
    """(8,) headings whose course lies within :data:`DOWNWIND_DEG` of the wind's; None in calm."""
    spec = scenario.flight
    if spec is None or spec.wind is None or float(spec.wind.speed_mps) <= 0.0:
        return None
    towards = math.radians(float(spec.wind.from_deg) + 180.0)
    course = grid_frame(scenario).course_of_heading(np.arange(N_HEADINGS))
    off = np.abs((course - towards + math.pi) % (2.0 * math.pi) - math.pi)
    return np.asarray(off <= math.radians(DOWNWIND_DEG) + 1e-9)


def mined_routes(scenario: Scenario, windows: int = WINDOWS) -> list[Manoeuvre]:
    """Return the start windows, then the ``windows`` most severe windows of the searches.

    Start windows repeated by another search are flown once. Ties among the others keep the
    earlier search, vehicle and step; a vehicle's windows do not overlap.
    """
    area = scenario.grid
    span = LEAD + WINDOW
    down = downwind_headings(scenario)
    n = scenario.team.n_vehicles
    starters = sorted({round(j * (n - 1) / max(START_WINDOWS - 1, 1))
                       for j in range(min(n, START_WINDOWS))})
    found: list[tuple[float, int, int, int, NDArray[np.int64]]] = []
    starts: list[Manoeuvre] = []
    for k, seed in enumerate(search_seeds(scenario.seed)):
        tracks = scheduled_states(scenario.model_copy(update={"seed": seed}), SEARCH_STEPS)
        for i, track in enumerate(tracks):
            if i in starters:
                starts.append(_window(f"mined-start-s{k}-v{i}", track[: START_MOVES + 1], i))
            for t in range(1, track.shape[0] - span):
                found.append((severity(area, track[t + LEAD : t + span + 1], down), k, i, t,
                              track[t : t + span + 1]))
    found.sort(key=lambda f: (-f[0], f[1], f[2], f[3]))
    kept: list[Manoeuvre] = []
    taken: dict[tuple[int, int], list[int]] = {}
    for _score, k, i, t, window in found:
        if len(kept) == windows:
            break
        taken_at = taken.setdefault((k, i), [])
        if any(abs(t - s) < span for s in taken_at):
            continue
        taken_at.append(t)
        kept.append(_window(f"mined-s{k}-v{i}-t{t}", window, i))
    return _distinct(starts) + kept


def _window(name: str, states: NDArray[np.int64], vehicle: int) -> Manoeuvre:
    """Make a window of states ``(k+1, 3)`` of ``vehicle`` a route flown in its layer."""
    return Manoeuvre(name, "mined", states[:, 0].copy(), states[:, 1].copy(),
                     states[:, 2].copy(), layer=vehicle)


def _distinct(routes: list[Manoeuvre]) -> list[Manoeuvre]:
    """``routes`` less those repeating an earlier one's states and layer (first kept)."""
    seen: set[tuple[int, bytes]] = set()
    out = []
    for r in routes:
        key = (r.layer, np.stack([r.x, r.y, r.o]).tobytes())
        if key not in seen:
            seen.add(key)
            out.append(r)
    return out
