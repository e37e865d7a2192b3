"""The record of a flown run as it is flown: each finished step committed whole, summaries.

:func:`bridge.loop.closed_loop.fly_search` fills a :class:`FlightLog` step by step (one
:class:`StepTracks` per step, gathered while the step's results come in), so a caller holding the
log keeps the finished steps when a flight is interrupted or fails; :meth:`FlightLog.record`
builds the :class:`~bridge.loop.flight_record.FlightRecord`
with the summary figures (fallbacks by
kind, realised envelope maxima, cross-track percentiles, timing).
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bridge.config.scenario import Scenario
from bridge.frames import GridFrame
from bridge.loop.flight_record import FlightRecord, LossRecord, TrackBuffer
from bridge.loop.setup import FlightSetup
from flight.vehicle import StepResult
from planner.simulation import StepEvent
from planner.team import TeamState
from planner.uncertainty import total_uncertainty


def _skip_first(f: dict[str, NDArray[np.float64]], t: int) -> tuple[NDArray[np.float64], ...]:
    """Flown columns in TrackBuffer order; steps after the first drop their shared first sample."""
    s = slice(1, None) if t > 0 and f["t"].size > 1 else slice(None)
    return tuple(f[k][s] for k in ("t", "east", "north", "up", "heading", "bank", "airspeed"))


def _ref_columns(r: dict[str, NDArray[np.float64]]) -> tuple[NDArray[np.float64], ...]:
    return tuple(r[k] for k in ("t", "east", "north", "up", "heading", "bank", "airspeed"))


def _reason_kind(reason: str) -> str:
    """Drop the measured figure from a fallback reason, so the summary counts group by kind.

    ``"box missed by 3.1 m"`` -> ``"box missed"``, ``"over budget: 12.3 ms"`` -> ``"over
    budget"``; a solver status (``"solver: Maximum_Iterations_Exceeded"``) is kept whole.
    """
    return re.sub(r"(:| by) -?[\d.]+ m?s?$", "", reason) or "fallback"


def _fallback_summary(
    count: int, reasons: dict[str, int], stats: dict[int, dict[str, float]]
) -> dict[str, Any]:
    solves = sum(s.get("solves", 0.0) for s in stats.values())
    times = [s.get("median_s", 0.0) for s in stats.values()]
    return {
        "solves": int(solves),
        "fallbacks": int(count),
        "share": float(count / solves) if solves else 0.0,
        "reasons": reasons,
        "median_solve_s": float(np.median(times)) if times else 0.0,
        "max_solve_s": float(max((s.get("max_s", 0.0) for s in stats.values()), default=0.0)),
    }


def _envelope_summary(
    reports: list[dict[str, float]], setup: FlightSetup
) -> dict[str, dict[str, float]]:
    """Realised maxima over every step and vehicle, beside the tightest limits."""
    env = min(setup.envelopes, key=lambda e: e.usable_bank_rad)

    def worst(key: str, fn: Callable[[list[float]], float]) -> float:
        vals = [r[key] for r in reports if key in r and math.isfinite(r[key])]
        return float(fn(vals)) if vals else float("nan")

    return {
        "realised": {
            "max_bank_deg": math.degrees(worst("max_bank_rad", max)),
            "max_load_factor": worst("max_load_factor", max),
            "max_turn_rate_deg_s": math.degrees(worst("max_turn_rate_rad_s", max)),
            "min_airspeed_margin_mps": worst("min_airspeed_margin_mps", min),
        },
        "limits": {
            "bank_deg": math.degrees(env.usable_bank_rad),
            "load_factor": env.load_factor_max,
            "stall_mps": min(e.v_min_mps for e in setup.envelopes),
        },
    }


def _cross_track_summary(reports: list[dict[str, float]]) -> dict[str, float]:
    """Cross-track error (m): worst per-step p50/p95/max over every step and vehicle."""
    out: dict[str, float] = {}
    for key in ("cross_track_p50_m", "cross_track_p95_m", "cross_track_max_m"):
        vals = [r[key] for r in reports if key in r and math.isfinite(r[key])]
        if vals:
            short = key.removeprefix("cross_track_").removesuffix("_m")
            out[f"median_of_{short}"] = float(np.median(vals))
            out[f"worst_{short}"] = float(np.max(vals))
    return out


@dataclass(frozen=True, kw_only=True)
class FlownStepRecord(StepEvent):
    """One finished flown step, the loop's record of it: scheduled, flown, scanned, adhered.

    The :class:`~planner.simulation.StepEvent` of the step (``x, y, o``: the flown cells and
    headings; ``rewards``: each vehicle's share of what its flown scans removed, Eq. 7) with
    ``scheduled``: the team at ``t+1`` as planned; ``visit`` / ``in_box`` / ``off_plan``: (n,)
    scheduled cell flown, inside its waypoint box, re-planned from the flown state;
    ``ordered``: (n,) vehicles ordered to fly the step; ``flown``: its tracks and solver figures.
    """

    scheduled: TeamState
    visit: NDArray[np.bool_]
    in_box: NDArray[np.bool_]
    off_plan: NDArray[np.bool_]
    ordered: NDArray[np.bool_]
    flown: StepTracks


class StepTracks:
    """What the aircraft flew in one step, gathered before the step is committed to the log."""

    def __init__(self, frame: GridFrame, n: int) -> None:
        self.frame = frame
        self.flown = TrackBuffer()
        self.planned = TrackBuffer()
        self.fallback = np.zeros(n, bool)
        self.reasons: list[str] = []
        self.solve_s = 0.0
        self.fly_s = 0.0
        self.reports: list[dict[str, float]] = []
        self.report_ids: list[int] = []  # the vehicle of each report
        self.lost: dict[int, LossRecord] = {}

    def add(self, i: int, r: StepResult, t: int) -> None:
        """Take vehicle ``i``'s result ``r`` of step ``t`` (cut at its loss, if lost)."""
        self.flown.add(self.frame, r.vehicle_id, *_skip_first(r.flown, t))
        self.planned.add(self.frame, r.vehicle_id, *_ref_columns(r.reference))
        if r.fallback:
            self.fallback[i] = True
            self.reasons.append(_reason_kind(r.fallback_reason))
        self.solve_s += r.solve_time_s
        self.fly_s += r.fly_time_s
        if r.report:
            self.reports.append(r.report)
            self.report_ids.append(r.vehicle_id)


class FlightLog:
    """The record of a flown run being flown; :meth:`record` gives the steps finished so far.

    :func:`fly_search` fills it (:meth:`begin` once, then :meth:`add` per finished step, each
    step whole), so a caller that passed one in keeps the finished steps when the flight is
    interrupted or fails.
    """

    def __init__(self) -> None:
        self.started = False
        self.steps = 0
        self.lost: dict[int, LossRecord] = {}
        self.solver_stats: dict[int, dict[str, float]] = {}
        self.flying_start: float | None = None
        self.flying_end: float | None = None

    def begin(
        self, setup: FlightSetup, scenario: Scenario, ids: NDArray[np.int64], n_steps: int,
        z: NDArray[np.float64], z0_total: float, state: TeamState, wall_start: float,
    ) -> None:
        """Start the log at ``t = 0``: map ``z`` after the start scan, team ``state``."""
        n = state.n
        shape = (n_steps + 1, n)
        self.setup, self.ids, self.wall_start = setup, ids, wall_start
        self.eta, self.C = float(scenario.sensor.eta), float(scenario.sensor.C)
        self.z = [z.copy()]
        self.z0 = z0_total
        self.certainty: list[float] = [1.0 - total_uncertainty(z) / z0_total]
        self.sx, self.sy, self.so = (np.zeros(shape, np.int64) for _ in range(3))
        self.fx, self.fy, self.fo = (np.zeros(shape, np.int64) for _ in range(3))
        for a, b in ((self.sx, state.x), (self.sy, state.y), (self.so, state.o),
                     (self.fx, state.x), (self.fy, state.y), (self.fo, state.o)):
            a[0] = b
        self.alive = np.zeros(shape, bool)
        self.alive[0] = state.alive
        self.visit = np.zeros((n_steps, n), bool)
        self.ordered = np.zeros((n_steps, n), bool)
        self.box = np.zeros((n_steps, n), bool)
        self.replan = np.zeros((n_steps, n), bool)
        self.fb_steps = np.zeros((n_steps, n), bool)
        self.flown_buf, self.planned_buf = TrackBuffer(), TrackBuffer()
        self.reports: list[dict[str, float]] = []
        self.report_ids: list[int] = []
        self.fallback_reasons: dict[str, int] = {}
        self.solve_s = self.fly_s = 0.0
        self.steps = 0
        self.started = True

    def add(self, step: FlownStepRecord) -> None:
        """Commit a finished step (``step.step - 1 -> step.step``); it counts once this returns."""
        t1, sched, flown = step.step, step.scheduled, step.flown
        self.z.append(step.z.copy())
        self.certainty.append(step.certainty)
        self.sx[t1], self.sy[t1], self.so[t1] = sched.x, sched.y, sched.o
        self.fx[t1], self.fy[t1], self.fo[t1] = step.x, step.y, step.o
        self.alive[t1] = step.alive
        self.visit[t1 - 1], self.box[t1 - 1] = step.visit, step.in_box
        self.replan[t1 - 1], self.ordered[t1 - 1] = step.off_plan, step.ordered
        self.fb_steps[t1 - 1] = flown.fallback
        self.flown_buf.extend(flown.flown)
        self.planned_buf.extend(flown.planned)
        for key in flown.reasons:
            self.fallback_reasons[key] = self.fallback_reasons.get(key, 0) + 1
        self.solve_s += flown.solve_s
        self.fly_s += flown.fly_s
        self.reports.extend(flown.reports)
        self.report_ids.extend(flown.report_ids)
        self.lost.update(flown.lost)
        self.steps = t1

    def record(self) -> FlightRecord:
        """Build the :class:`FlightRecord` of steps ``0 .. self.steps`` (raises before begin)."""
        if not self.started:
            raise RuntimeError("FlightLog.record: the flight never started (nothing flown)")
        k, setup = self.steps, self.setup
        end = self.flying_end if self.flying_end is not None else time.perf_counter()
        start = self.flying_start if self.flying_start is not None else end
        return FlightRecord(
            frame=setup.frame, ids=self.ids, models=setup.models, dt_step_s=setup.dt_step_s,
            eta=self.eta, C=self.C,
            z=np.stack(self.z[: k + 1]), certainty=np.array(self.certainty[: k + 1]),
            scheduled_x=self.sx[: k + 1], scheduled_y=self.sy[: k + 1],
            scheduled_o=self.so[: k + 1], flown_x=self.fx[: k + 1],
            flown_y=self.fy[: k + 1], flown_o=self.fo[: k + 1],
            alive=self.alive[: k + 1], visit_flown=self.visit[:k],
            in_box=self.box[:k], replans=self.replan[:k],
            planned=self.planned_buf.table(), flown=self.flown_buf.table(),
            losses=sorted(self.lost.values(), key=lambda x: (x.time_s, x.vehicle_id)),
            fallbacks=_fallback_summary(int(self.fb_steps[:k].sum()), self.fallback_reasons,
                                        self.solver_stats),
            envelope=_envelope_summary(self.reports, setup),
            cross_track_m=_cross_track_summary(self.reports),
            fallback_steps=self.fb_steps[:k],
            ordered=self.ordered[:k],
            min_separation_m=setup.min_separation_m,
            timing={
                "wall_s": time.perf_counter() - self.wall_start,
                "flying_wall_s": end - start,
                "solve_s": self.solve_s,
                "fly_s": self.fly_s,
                "workers": float(setup.workers),
                "executor": setup.executor,
                "aircraft_seconds": float(self.alive[1 : k + 1].sum() * setup.dt_step_s),
            },
        )
