"""Does ``validate --fly`` bound the missions? Its worst figures against a flown experiment's.

For each point of a flown experiment (one variant and grid setting, its seeds apart),
:func:`bound_rows` runs ``validate --fly`` (:func:`bridge.validation.flown_routes.fly_check`) on the
point's scenario and compares its worst bank, minimum airspeed margin and worst p95
cross-track with every seed's flown summary (``flight.envelope.realised`` and
``flight.cross_track_m``, the same keys): a figure is *bounded* when validate's is no better
than every seed's (bank and cross-track at least, airspeed margin at most). Points the
pre-flight checks refuse are left out. :func:`bounded_shares` gives the share of points
bounded per figure (strictly, and within :data:`RESOLUTION`), the table of
``benchmarks/validate_bounds.py``.
"""

from __future__ import annotations

import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from bridge.config.scenario import InputError, scenario_from_dict
from bridge.loop.preflight import preflight
from bridge.outputs.run_folder import SUMMARY_NAME
from bridge.studies.experiment_spec import RunSpec, expand, load_experiment
from bridge.validation.flown_routes import fly_check
from bridge.validation.whole_missions import mission_flights

FIGURES = {
    "max_bank_deg": ("envelope", "max", "bank"),
    "min_airspeed_margin_mps": ("envelope", "min", "airspeed margin"),
    "worst_p95": ("cross_track", "max", "p95 cross-track"),
}
"""Compared figures: summary key -> (section, sense of worst, label)."""

RESOLUTION = {"max_bank_deg": 0.1, "min_airspeed_margin_mps": 0.05, "worst_p95": 0.5}
"""How far validate's figure may fall short and still count as bounded *within resolution*
(deg, m/s, m): one route replayed through validate reproduces a mission's figures to about
this (the planner's cells beyond the route differ, so does the generator's look-ahead)."""


def points(experiment: Path) -> dict[str, list[RunSpec]]:
    """Group the experiment's runs into points (variant and parameters), in file order."""
    out: dict[str, list[RunSpec]] = {}
    for run in expand(load_experiment(experiment), experiment.parent):
        key = json.dumps([run.variant, run.params], sort_keys=True)
        out.setdefault(key, []).append(run)
    return out


def _flown(summary: dict[str, Any], key: str) -> float:
    """Read a flown summary's figure ``key`` (under its ``flight`` section)."""
    flight = summary["flight"]
    if key == "worst_p95":
        return float(flight["cross_track_m"][key])
    return float(flight["envelope"]["realised"][key])


def bound_rows(
    experiment: Path, runs_dir: Path, select: str | None = None, workers: int = 1,
    missions: int = 0,
) -> list[dict[str, Any]]:
    """One row per flown point: validate's and the worst seed's figures and whether bounded.

    ``runs_dir``: the experiment's output folder (``runs/<run_id>/summary.json``);
    ``select``: only points whose variant name contains it; ``workers``: local processes
    validating points side by side (rows stay in the experiment's order); ``missions``: whole
    missions validate flies besides its routes (``validate --missions``).
    """
    todo = [runs for runs in points(experiment).values()
            if select is None or select in runs[0].variant]
    if workers <= 1:
        rows = [point_row(runs, runs_dir, missions) for runs in todo]
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            rows = list(pool.map(point_row, todo, [runs_dir] * len(todo),
                                 [missions] * len(todo)))
    return [r for r in rows if r is not None]


def point_row(
    runs: list[RunSpec], runs_dir: Path, missions: int = 0
) -> dict[str, Any] | None:
    """Validate one point (its seeds' ``runs``) against its flown summaries; None if not flown."""
    first = runs[0]
    summaries = [json.loads((runs_dir / "runs" / r.run_id / SUMMARY_NAME).read_text())
                 for r in runs]
    summaries = [s for s in summaries if s.get("status") != "refused" and s.get("flight")]
    if not summaries:
        return None
    scenario = scenario_from_dict(first.scenario, source=first.run_id, base_dir=first.base_dir)
    try:
        profile = preflight(scenario)
    except InputError:
        return None
    extra = mission_flights(scenario, profile, missions) if missions else None
    checks = fly_check(scenario, profile, extra=extra)
    mine = {
        "max_bank_deg": max(c.max_bank_deg for c in checks),
        "min_airspeed_margin_mps": min(c.min_airspeed_margin_mps for c in checks),
        "worst_p95": max(c.cross_track_p95_m for c in checks),
    }
    row: dict[str, Any] = {"variant": first.variant, "params": first.params,
                           "seeds": len(summaries),
                           "worst_routes": {c.model: c.worst for c in checks}}
    for key, (_, sense, _) in FIGURES.items():
        flown = [_flown(s, key) for s in summaries]
        worst = max(flown) if sense == "max" else min(flown)
        row[f"validate:{key}"] = mine[key]
        row[f"flown:{key}"] = worst
        short = worst - mine[key] if sense == "max" else mine[key] - worst
        row[f"bounded:{key}"] = short <= 0.0
        row[f"near:{key}"] = short <= RESOLUTION[key]
    row["validate:visit_share_flown"] = min(c.visits_flown for c in checks)
    row["flown:visit_share_flown"] = min(float(s["flight"]["visit_share_flown"])
                                         for s in summaries)
    return row


def bounded_shares(rows: list[dict[str, Any]], kind: str = "bounded") -> dict[str, float]:
    """Share of points whose figure validate bounds, per figure and for all three at once.

    ``kind``: ``"bounded"`` (strictly) or ``"near"`` (within :data:`RESOLUTION`).
    """
    if not rows:
        return {}
    out = {key: sum(r[f"{kind}:{key}"] for r in rows) / len(rows) for key in FIGURES}
    out["all"] = sum(all(r[f"{kind}:{k}"] for k in FIGURES) for r in rows) / len(rows)
    return out
