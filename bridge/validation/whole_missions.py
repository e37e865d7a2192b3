"""Whole missions of the scenario flown at other seeds: ``validate --fly --missions N``.

The route families (:mod:`bridge.validation.manoeuvres`, :mod:`bridge.validation.mined_routes`)
fly sequences of a few to sixty moves; a mission's worst moment may depend on everything it flew
before (the speed and position a reversal many cells back left the aircraft in). These are the
scenario itself, flown through the full closed loop (planner, generator, autopilot, map updated
from the flown positions) at ``N`` seeds drawn from a stream of its seed, never its own: a
sample of the missions the scenario gives, not a bound on all of them. Each mission gives one
:class:`~bridge.validation.flown_routes.RouteFlight` per model, over that model's vehicles.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bridge.config.scenario import Scenario
from bridge.loop.closed_loop import fly_search
from bridge.loop.flight_log import FlightLog
from bridge.loop.preflight import FlightProfile
from bridge.validation.flown_routes import RouteFlight, report_figures

SALT = 0x6D697373696F6E  # "mission"
"""Mixed into the scenario's seed to draw the missions' seeds."""


def mission_seeds(seed: int, count: int) -> list[int]:
    """Seeds of the validation missions: drawn from a stream of ``seed`` and :data:`SALT`."""
    state = np.random.SeedSequence([seed, SALT]).generate_state(count, dtype=np.uint64)
    return [int(s >> np.uint64(1)) for s in state]  # below 2**63, as a scenario's seed must be


def mission_flights(
    scenario: Scenario, profile: FlightProfile, count: int,
    progress: Callable[[int], None] | None = None,
) -> dict[str, list[RouteFlight]]:
    """Fly ``count`` missions of ``scenario`` at :func:`mission_seeds`; per model, one each.

    One process (``workers = 1``): the missions are validate's, not a run's. ``progress`` is
    called with the number of missions flown after each.
    """
    out: dict[str, list[RouteFlight]] = {}
    for k, seed in enumerate(mission_seeds(scenario.seed, count)):
        log = FlightLog()
        fly_search(scenario.model_copy(update={"seed": seed}), workers=1, profile=profile,
                   log=log)
        for model, flight in _per_model(f"mission-s{k}", log).items():
            out.setdefault(model, []).append(flight)
        if progress is not None:
            progress(k + 1)
    return out


def _per_model(name: str, log: FlightLog) -> dict[str, RouteFlight]:
    """One :class:`RouteFlight` per model of a flown mission's ``log``, over its vehicles."""
    record = log.record()
    ids = [int(i) for i in record.ids]
    model_of = dict(zip(ids, record.models, strict=True))
    ordered = record.scheduled
    flown = record.flown
    out = {}
    for model in dict.fromkeys(record.models):
        cols = np.array([model_of[i] == model for i in ids])
        reports = [r for r, vid in zip(log.reports, log.report_ids, strict=True)
                   if model_of[vid] == model]
        losses = [x for x in record.losses if model_of[x.vehicle_id] == model]
        mine = np.isin(flown["vehicle_id"], np.asarray(ids)[cols])
        out[model] = RouteFlight(
            name=name, family="mission", steps=int(ordered[:, cols].sum()),
            **report_figures(reports),
            visits=int((record.visit_flown & ordered)[:, cols].sum()),
            in_box=int((record.in_box & ordered)[:, cols].sum()),
            fallbacks=int(record.fallback_steps[:, cols].sum())
            if record.fallback_steps is not None else 0,
            lost="; ".join(f"vehicle {x.vehicle_id}: {x.reason} at {x.time_s:.1f} s"
                           for x in losses) or None,
            max_altitude_error_m=_altitude_error(flown, mine),
            lost_reasons=tuple(x.reason for x in losses),
            lost_at_s=min((x.time_s for x in losses), default=None), lost_straight=False,
        )
    return out


def _altitude_error(flown: dict[str, np.ndarray], rows: np.ndarray) -> float:
    """Largest distance (m) of the vehicles' flown altitude from the layer each started in."""
    worst = 0.0
    vids, up = flown["vehicle_id"][rows], flown["up"][rows]
    for vid in np.unique(vids):
        mine = up[vids == vid]
        if mine.size:
            worst = max(worst, float(np.max(np.abs(mine - mine[0]))))
    return worst
