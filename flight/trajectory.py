"""Timed waypoints to flyable references: a receding-horizon CasADi trajectory generator.

Each :meth:`TrajectoryGenerator.plan` call optimises the next ``horizon_waypoints`` waypoints
from the current aircraft state with the model in :mod:`flight.trajectory_model`: every
envelope limit (bank, planned to ``bank_share`` of the usable bank; bank rate, speed band above
stall, load factor, longitudinal acceleration) is a hard bound, the waypoint boxes are soft
with a heavy exact penalty. The solver is built once, and each solve is warm-started from the
previous solution shifted in time.

A solve that fails, comes back outside the envelope, misses a box by more than
``max_box_miss_m``, or takes longer than ``time_budget_s`` is replaced by the safe fallback
(:func:`pursuit_rollout`, a bank- and speed-limited turn toward the next waypoint) with
``fallback=True``; every such event is counted in :attr:`TrajectoryGenerator.stats`.

Diagonal steps (decision): the planner's step lasts one ``dt`` whether the move is straight or
diagonal (``sqrt(2)`` longer between cell centres). The generator keeps both on schedule by
letting the optimiser (a) schedule airspeed within the envelope and the acceleration limit,
looking several steps ahead, and (b) place the aircraft anywhere inside each cell's box at the
scan instant, so corners are cut and a lone diagonal is absorbed by the box. A box that still
cannot be reached is a counted, reported ``box miss`` (soft constraint), not a silent failure.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flight.envelope import Envelope
from flight.pursuit import TWO_PI, pursuit_rollout
from flight.reference import Reference, TimedWaypoints
from flight.trajectory_model import NU, NX, Ocp
from flight.trajectory_settings import FlightLimits, TrajectorySettings, within_limits
from flight.trajectory_solver import (
    OcpSettings,
    PlanInfo,
    SolverStats,
    resolve_solver,
    shared_ocp,
)

PAD_MIN_LEG_M = 1.0
"""A first leg shorter than this (m) is padded along the current heading instead."""


class TrajectoryGenerator:
    """Receding-horizon generator for one aircraft (the warm start is per aircraft).

    Build once per vehicle: ``TrajectoryGenerator(envelope, settings)``; then call
    :meth:`plan` at each replan with the aircraft's state and its upcoming timed waypoints.
    ``wind_en``: the steady wind the references are planned in, ``(east, north)`` m/s, the
    velocity of the air mass (the forecast; gusts and turbulence are left to the tracker). Bank,
    bank rate and speed limits are air-relative, so downwind turns are planned wider.
    ``keep_in``: ``(east_min, east_max, north_min, north_max)`` m, a rectangle every planned
    position stays in (hard bounds at every node after the first; a plan that cannot keep to it
    fails and falls back), e.g. the region an aircraft is lost for leaving.
    """

    def __init__(
        self,
        envelope: Envelope,
        settings: TrajectorySettings | None = None,
        *,
        wind_en: tuple[float, float] = (0.0, 0.0),
        keep_in: tuple[float, float, float, float] | None = None,
    ) -> None:
        self.envelope = envelope
        self.settings = settings or TrajectorySettings()
        self.wind = np.array([float(wind_en[0]), float(wind_en[1])], dtype=np.float64)
        if not np.all(np.isfinite(self.wind)):
            raise ValueError(f"wind_en must be finite, got {wind_en}")
        s = self.settings
        self.limits = FlightLimits.from_envelope(envelope, s)
        lim = self.limits
        self.v_ref = min(max(envelope.v_cruise_mps, lim.v_lo_mps), lim.v_hi_mps)
        self.solver_name = resolve_solver(s.solver)
        self.ocp: Ocp = shared_ocp(OcpSettings.of(s, lim, self.solver_name))
        self._ipopt: Ocp | None = self.ocp if self.solver_name == "ipopt" else None
        self.stats = SolverStats()
        self.last: PlanInfo | None = None
        self._prev: _Solution | None = None
        n = self.ocp.n_int
        self._lbx = self.ocp.pack(
            np.tile(
                np.array([-np.inf, -np.inf, -np.inf, -lim.bank_max_rad, lim.v_lo_mps])[:, None],
                n + 1,
            ),
            np.tile(np.array([-lim.bank_rate_max_rad_s, -lim.accel_max_mps2])[:, None], n),
            np.zeros(s.horizon_waypoints),
        )
        self._ubx = self.ocp.pack(
            np.tile(
                np.array([np.inf, np.inf, np.inf, lim.bank_max_rad, lim.v_hi_mps])[:, None], n + 1
            ),
            np.tile(np.array([lim.bank_rate_max_rad_s, lim.accel_max_mps2])[:, None], n),
            np.full(s.horizon_waypoints, np.inf),
        )
        self.keep_in = keep_in
        if keep_in is not None:
            e_lo, e_hi, n_lo, n_hi = (float(v) for v in keep_in)
            if not (e_lo < e_hi and n_lo < n_hi):
                raise ValueError(f"keep_in must be (east_min, east_max, north_min, north_max) "
                                 f"with min < max, got {keep_in}")  # fmt: skip
            # node k's east and north sit at NX * k and NX * k + 1 of w (X is stored first)
            nodes = NX * np.arange(1, n + 1)
            self._lbx[nodes], self._ubx[nodes] = e_lo, e_hi
            self._lbx[nodes + 1], self._ubx[nodes + 1] = n_lo, n_hi

    def _ipopt_ocp(self) -> Ocp:
        """Return the problem under ipopt, built on first use (retries failed fatrop solves)."""
        if self._ipopt is None:
            self._ipopt = shared_ocp(OcpSettings.of(self.settings, self.limits, "ipopt"))
        return self._ipopt

    def reset(self) -> None:
        """Forget the warm start (the next solve is cold); statistics are kept."""
        self._prev = None

    def clip_state(self, bank: float, airspeed: float) -> tuple[float, float]:
        """Clip an initial bank (rad) and airspeed (m/s) into the envelope the optimiser uses."""
        lim = self.limits
        b_hi, v_lo, v_hi = lim.bank_max_rad, lim.v_lo_mps, lim.v_hi_mps
        # each exactly np.clip(x, lo, hi) for these nonzero bounds, NaN passing through
        return (
            float(-b_hi if bank < -b_hi else (b_hi if bank > b_hi else bank)),
            float(v_lo if airspeed < v_lo else (v_hi if airspeed > v_hi else airspeed)),
        )

    def plan(
        self,
        t0: float,
        east: float,
        north: float,
        heading: float,
        bank: float,
        airspeed: float,
        waypoints: TimedWaypoints,
        *,
        up: float = 0.0,
    ) -> Reference:
        """Plan a reference from the state at ``t0`` (s) through the next waypoints after it.

        State: ``east``, ``north`` m ENU, ``heading`` rad clockwise from north, ``bank`` rad
        (right wing down positive), ``airspeed`` m/s; bank and airspeed outside the usable
        envelope are clipped into it first. ``up``: altitude held by the reference, m. Only
        waypoints with ``time > t0`` are used, the first ``horizon_waypoints`` of them.
        """
        sel = np.flatnonzero(waypoints.time > t0 + 1e-6)[: self.settings.horizon_waypoints]
        if sel.size == 0:
            raise ValueError(
                f"no waypoint after t0 = {t0:.3f} s (last waypoint time "
                f"{float(waypoints.time[-1]) if len(waypoints.time) else float('nan'):.3f} s)"
            )
        bank0, v0 = self.clip_state(bank, airspeed)
        x0 = np.array([east, north, heading, bank0, v0], dtype=np.float64)
        problem = self._problem(t0, x0, waypoints, sel)
        warm = self._prev is not None
        w, lam_x, lam_g, st, elapsed = self._solve(problem, warm)
        xs, us, _ = self.ocp.split(w)
        miss = self._box_miss(xs, problem)
        reason = self._verdict(st, xs, us, miss, elapsed)
        if reason:
            self.stats.fallbacks += 1
            self.stats.fallback_reasons.append(reason)
            self._prev = None
            ref = self._fallback(t0, x0, waypoints, sel, problem, up)
        else:
            if float(miss.max(initial=0.0)) > 1e-3:
                self.stats.box_misses += 1
            self._prev = _Solution(
                t=problem.node_t,
                wp_t=problem.wp_t,
                w=w,
                lam_x=lam_x,
                lam_g=lam_g,
            )
            ref = self._reference(w, problem, up)
        self.last = PlanInfo(
            status=str(st.get("return_status", "unknown")),
            iterations=int(st.get("iter_count", -1)),
            solve_time_s=elapsed,
            warm=warm,
            box_miss_m=miss,
            fallback=bool(reason),
            reason=reason,
        )
        return ref

    def _solve(self, problem: _Problem, warm: bool) -> tuple[
        NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], dict[str, Any], float
    ]:  # fmt: skip
        """Solve from the initial guess (a failed fatrop solve retried by ipopt); record it.

        Returns the solution, its multipliers, the solver's statistics and the wall time (s).
        """
        w0, lam_x0, lam_g0 = self._initial_guess(problem)
        x0 = problem.x0
        t_start = time.perf_counter()
        c_start = time.process_time()
        lbx = self._lbx.copy()
        ubx = self._ubx.copy()
        lbx[:NX] = x0
        ubx[:NX] = x0
        w, lam_x, lam_g, st = self.ocp.solve(
            warm=warm, x0=w0, p=problem.p, lbx=lbx, ubx=ubx, lam_x0=lam_x0, lam_g0=lam_g0
        )
        if not bool(st.get("success", False)) and self.solver_name != "ipopt":
            # fatrop gives up where ipopt still finds the least-miss solution (hard boxes):
            # retry with ipopt from the same guess before anything falls back.
            it0 = int(st.get("iter_count", 0))
            w, lam_x, lam_g, st = self._ipopt_ocp().solve(
                warm=warm, x0=w0, p=problem.p, lbx=lbx, ubx=ubx, lam_x0=lam_x0, lam_g0=lam_g0
            )
            st = dict(st)
            st["iter_count"] = it0 + int(st.get("iter_count", 0))
        elapsed = time.perf_counter() - t_start
        cpu = time.process_time() - c_start
        self.stats.solves += 1
        self.stats.solve_times_s.append(elapsed)
        self.stats.solve_cpu_s.append(cpu)
        self.stats.iterations.append(int(st.get("iter_count", -1)))
        self.stats.warm.append(warm)
        return w, lam_x, lam_g, st, elapsed

    def _verdict(
        self, st: dict[str, Any], xs: NDArray[np.float64], us: NDArray[np.float64],
        miss: NDArray[np.float64], elapsed: float,
    ) -> str:
        """Why a solution must be replaced by the fallback ("" if it need not); counts it."""
        reason = ""
        if not bool(st.get("success", False)):
            self.stats.failures += 1
            reason = f"solver: {st.get('return_status', 'unknown')!s}"
        elif not self._within_envelope(xs, us):
            self.stats.envelope_violations += 1
            reason = "solution outside the envelope"
        elif float(miss.max(initial=0.0)) > self.settings.max_box_miss_m:
            self.stats.infeasible += 1
            reason = f"box missed by {float(miss.max()):.1f} m"
        if elapsed > self.settings.time_budget_s:
            self.stats.over_budget += 1
            reason = reason or f"over budget: {elapsed * 1e3:.1f} ms"
        return reason

    # -- internals -----------------------------------------------------------------------------

    def _problem(
        self, t0: float, x0: NDArray[np.float64], wps: TimedWaypoints, sel: NDArray[np.int64]
    ) -> _Problem:
        """Parameter vector and node times for the selected waypoints, padded to K segments."""
        k = self.settings.horizon_waypoints
        m = self.settings.nodes_per_waypoint
        times = wps.time[sel].astype(np.float64)
        pos = wps.position[sel].astype(np.float64)
        tol = wps.tolerance[sel].astype(np.float64)
        wgt = np.ones(k)
        n_real = sel.size
        if n_real < k:
            # Pad with low-weight boxes continuing the last leg straight, at its pace: a terminal
            # guide, so the last known box is reached heading on, not at any state. With one
            # waypoint the leg starts at the aircraft; a pad along the current heading at v_ref
            # pace instead asked a fast aircraft to slow down, and the pads' quadratic slack then
            # outweighed the real box (a plan 4 m outside a box it could reach).
            last_t = times[-1]
            step = float(times[-1] - (times[-2] if n_real > 1 else t0))
            vec = pos[-1] - (pos[-2] if n_real > 1 else x0[:2])
            if n_real == 1 and float(np.hypot(*vec)) < PAD_MIN_LEG_M:
                vec = self.v_ref * step * np.array([math.sin(x0[2]), math.cos(x0[2])])
            extra = np.arange(1, k - n_real + 1)
            times = np.concatenate([times, last_t + step * extra])
            pos = np.concatenate([pos, pos[-1] + vec[None, :] * extra[:, None]])
            tol = np.concatenate([tol, np.full(k - n_real, tol[-1])])
            wgt[n_real:] = self.settings.pad_weight
        dur = np.diff(np.concatenate([[t0], times]))
        h = np.repeat(dur / m, m)
        node_t = t0 + np.concatenate([[0.0], np.cumsum(h)])
        p = np.concatenate([dur, pos.ravel(), tol, wgt, [self.v_ref], self.wind])
        return _Problem(
            t0=t0, x0=x0, p=p, h=h, node_t=node_t, wp=pos, tol=tol, n_real=n_real, wp_t=times
        )

    def _initial_guess(
        self, pr: _Problem
    ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.float64] | None]:
        """Previous solution shifted to the new node times, else the pursuit rollout."""
        prev = self._prev
        if prev is None:
            xs = pursuit_rollout(pr.x0, pr.node_t, pr.wp, pr.wp_t, self.limits, wind=self.wind)
            us = _controls_from_states(xs, pr.h)
            s = np.zeros(self.settings.horizon_waypoints)
            return self.ocp.pack(xs, us, s), None, None
        pxs, _, ps = self.ocp.split(prev.w)
        # Nodes inside the previous horizon: interpolate; beyond it: roll out pursuit from there.
        inside = pr.node_t <= prev.t[-1] + 1e-9
        xs = np.empty((NX, pr.node_t.size))
        psi_t0 = float(np.interp(pr.t0, prev.t, pxs[2]))
        psi_prev = pxs[2] + TWO_PI * np.round((pr.x0[2] - psi_t0) / TWO_PI)
        for i, row in enumerate((pxs[0], pxs[1], psi_prev, pxs[3], pxs[4])):
            xs[i, inside] = np.interp(pr.node_t[inside], prev.t, row)
        xs[:, 0] = pr.x0
        if not inside.all():
            j = int(np.flatnonzero(~inside)[0]) - 1
            xs[:, j:] = pursuit_rollout(
                xs[:, j], pr.node_t[j:], pr.wp, pr.wp_t, self.limits, wind=self.wind
            )
        us = _controls_from_states(xs, pr.h)
        w0 = self.ocp.pack(xs, us, np.zeros_like(ps))
        lam_x, lam_g = self._shift_duals(prev, pr)
        return w0, lam_x, lam_g

    def _shift_duals(
        self, prev: _Solution, pr: _Problem
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Move the previous multipliers to the new grid.

        Node and interval multipliers by time, box ones by matching waypoint times; 0 where
        nothing matches.
        """
        ocp = self.ocp
        n, k = ocp.n_int, ocp.n_seg
        lx_x, lx_u, lx_s = ocp.split(prev.lam_x)
        lg_dyn = prev.lam_g[: NX * n].reshape(n, NX).T
        lg_box = prev.lam_g[NX * n :].reshape(k, 4).T
        match = np.asarray(np.abs(pr.wp_t[:, None] - prev.wp_t[None, :]) < 1e-6)
        has = np.asarray(match.any(axis=1))
        src = match.argmax(axis=1)
        new_x = _interp_rows(lx_x, prev.t, pr.node_t)
        new_x[:, 0] = 0.0
        new_u = _interp_rows(lx_u, prev.t[:-1], pr.node_t[:-1])
        new_dyn = _interp_rows(lg_dyn, prev.t[:-1], pr.node_t[:-1])
        new_s = np.where(has, lx_s[src], 0.0)
        new_box = np.where(has[None, :], lg_box[:, src], 0.0)
        lam_x = ocp.pack(new_x, new_u, new_s)
        lam_g = np.concatenate([new_dyn.T.ravel(), new_box.T.ravel()])
        return lam_x, lam_g

    def _box_miss(self, xs: NDArray[np.float64], pr: _Problem) -> NDArray[np.float64]:
        """Distance (m) outside each real waypoint's box, Chebyshev, at its node."""
        nodes = self.ocp.waypoint_nodes()[: pr.n_real]
        d = np.abs(xs[0:2, nodes].T - pr.wp[: pr.n_real])
        return np.maximum(d.max(axis=1) - pr.tol[: pr.n_real], 0.0)

    def _within_envelope(self, xs: NDArray[np.float64], us: NDArray[np.float64]) -> bool:
        """Hard limits at every node and control interval, to 1e-6 relative tolerance."""
        return within_limits(xs, us, self.limits)

    def _reference(self, w: NDArray[np.float64], pr: _Problem, up: float) -> Reference:
        """Dense reference at the RK4 substeps of the solved trajectory ``w``."""
        dense = self.ocp.dense_states(w, pr.h, self.wind)
        sub = self.settings.output_substeps
        t = pr.t0 + np.concatenate([[0.0], np.cumsum(np.repeat(pr.h / sub, sub))])
        return _make_reference(t, dense, up, fallback=False, wind=self.wind)

    def _fallback(
        self,
        t0: float,
        x0: NDArray[np.float64],
        wps: TimedWaypoints,
        sel: NDArray[np.int64],
        pr: _Problem,
        up: float,
    ) -> Reference:
        """Safe reference: the pursuit rollout, sampled at the dense output times."""
        sub = self.settings.output_substeps
        t = t0 + np.concatenate([[0.0], np.cumsum(np.repeat(pr.h / sub, sub))])
        xs = pursuit_rollout(x0, t, wps.position[sel], wps.time[sel], self.limits, wind=self.wind)
        return _make_reference(t, xs, up, fallback=True, wind=self.wind)


@dataclass(frozen=True)
class _Problem:
    t0: float
    x0: NDArray[np.float64]
    p: NDArray[np.float64]
    h: NDArray[np.float64]
    node_t: NDArray[np.float64]
    wp: NDArray[np.float64]
    tol: NDArray[np.float64]
    n_real: int
    wp_t: NDArray[np.float64]


@dataclass(frozen=True)
class _Solution:
    t: NDArray[np.float64]
    wp_t: NDArray[np.float64]
    w: NDArray[np.float64]
    lam_x: NDArray[np.float64]
    lam_g: NDArray[np.float64]



def _interp_rows(
    vals: NDArray[np.float64], t_old: NDArray[np.float64], t_new: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Each row of ``vals`` (r, len(t_old)) interpolated at ``t_new``; 0 past ``t_old[-1]``."""
    out = np.zeros((vals.shape[0], t_new.size))
    inside = np.asarray(t_new <= t_old[-1] + 1e-9)
    t_in = t_new[inside]
    for i in range(vals.shape[0]):
        out[i, inside] = np.interp(t_in, t_old, vals[i])
    return out


def _controls_from_states(xs: NDArray[np.float64], h: NDArray[np.float64]) -> NDArray[np.float64]:
    """Piecewise-constant bank rate and acceleration that reproduce bank and speed: (NU, N)."""
    u = np.empty((NU, h.size))
    u[0] = np.diff(xs[3]) / h
    u[1] = np.diff(xs[4]) / h
    return u


def _make_reference(
    t: NDArray[np.float64], xs: NDArray[np.float64], up: float, fallback: bool,
    wind: NDArray[np.float64],
) -> Reference:
    """Build the reference of states ``xs`` (NX, n) at ``t``; in wind it carries the course."""
    course = None
    if np.any(wind != 0.0):
        course = np.mod(np.arctan2(xs[4] * np.sin(xs[2]) + wind[0],
                                   xs[4] * np.cos(xs[2]) + wind[1]), TWO_PI)  # fmt: skip
    return Reference(
        t=np.asarray(t, dtype=np.float64),
        east=xs[0].copy(),
        north=xs[1].copy(),
        up=np.full(t.size, float(up)),
        heading=np.mod(xs[2], TWO_PI),
        bank=xs[3].copy(),
        airspeed=xs[4].copy(),
        fallback=fallback,
        course=course,
    )
