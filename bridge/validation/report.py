"""The validate report as JSON-ready data: ``uavsearch validate --json``.

Flown figures sit under a flown run's ``summary.json`` keys, so the two compare key by key.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from bridge.config.flight import FlightSpec
from bridge.loop.preflight import FlightProfile
from bridge.validation.flown_routes import FlyCheck
from bridge.validation.turn_geometry import ModelCheck


def validate_report(
    spec: FlightSpec, profile: FlightProfile, checks: list[ModelCheck],
    flown: list[FlyCheck] | None, remedies: list[dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """Build the validate report as JSON-ready data, flown figures under a flown summary's keys.

    ``flight.envelope.realised`` / ``flight.envelope.limits``, ``flight.cross_track_m``
    (``worst_p95``, ``worst_max``) and ``flight.visit_share_flown`` hold the worst over the
    models and manoeuvres flown, as in a flown run's ``summary.json``, so the two compare key
    by key; ``models`` holds each model's figures and routes; ``remedies``: what to change.
    """
    out: dict[str, Any] = {
        "cell_size_m": float(spec.cell_size_m), "dt_step_s": profile.dt_step_s,
        "airspeed_mps": profile.airspeed_mps, "wind_mps": profile.wind_mps,
        "layer_spacing_m": float(spec.layer_spacing_m),
        "min_separation_m": float(spec.min_separation_m),
        "smallest_cell_m": max(c.min_cell_m for c in checks),
        "flyable": all(c.flyable for c in checks),
        "models": {c.model: {"min_cell_m": c.min_cell_m, "flyable": c.flyable,
                             "planning_bank_deg": c.bank_deg} for c in checks},
    }
    if flown is None:
        return out
    for c in flown:
        out["models"][c.model]["flown"] = dataclasses.asdict(c)
    out["flight"] = {
        "envelope": {
            "realised": {
                "max_bank_deg": max(c.max_bank_deg for c in flown),
                "max_load_factor": max(c.max_load_factor for c in flown),
                "max_turn_rate_deg_s": max(c.max_turn_rate_deg_s for c in flown),
                "min_airspeed_margin_mps": min(c.min_airspeed_margin_mps for c in flown),
            },
            "limits": {
                "bank_deg": min(c.bank_limit_deg for c in flown),
                "load_factor": min(c.load_factor_limit for c in flown),
                "stall_mps": min(profile.of(c.model).envelope.v_min_mps for c in flown),
            },
        },
        "cross_track_m": {"worst_p95": max(c.cross_track_p95_m for c in flown),
                          "worst_max": max(c.cross_track_max_m for c in flown)},
        "altitude_error_m": {"worst_max": max(c.max_altitude_error_m for c in flown)},
        "vertical_room_m": vertical_room(spec, flown),
        "visit_share_flown": min(c.visits_flown for c in flown),
        "visit_share_in_box": min(c.in_box for c in flown),
        "fallbacks": {"fallbacks": sum(c.fallbacks for c in flown)},
        "lost": [{"model": c.model, "reason": c.lost} for c in flown if c.lost],
        "within_limits": all(c.within_limits for c in flown),
        "worst_routes": {c.model: c.worst for c in flown},
    }
    out["remedies"] = remedies or []
    return out


def flyable_as_configured(checks: list[ModelCheck], flown: list[FlyCheck] | None) -> bool:
    """Give the verdict: each model's cell holds its turns, and each flown model kept its limits."""
    return all(c.flyable for c in checks) and all(c.within_limits for c in flown or [])


def vertical_room(spec: FlightSpec, flown: list[FlyCheck]) -> float:
    """Least vertical distance between adjacent layers if both fly their worst altitude error.

    Aircraft in adjacent layers can pass right over one another (the layers are the paper's
    only separation), so this is what is left of ``layer_spacing_m`` when one flies its worst
    error up and the other down; below ``min_separation_m`` their passes may breach it.
    """
    return float(spec.layer_spacing_m) - 2.0 * max(c.max_altitude_error_m for c in flown)
