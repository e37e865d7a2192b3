"""Trajectory generator: envelope at every sample, boxes on time, warm start, counted fallback."""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flight.envelope import G0, Envelope
from flight.reference import Reference, TimedWaypoints
from flight.routes import random_turns, turn_route
from flight.trajectory import TrajectoryGenerator
from flight.trajectory_settings import FlightLimits, TrajectorySettings
from flight.trajectory_solver import OcpSettings, build_problem, shared_ocp

ENV = Envelope("c172x-like", math.radians(30), math.radians(15), 25.0, 60.0, 35.0, 3.8)
# Timing must not decide these tests on a loaded machine: a generous budget. The routes here
# (250 m cells at 35 m/s) were sized for the full usable bank, so these mechanics tests plan to
# all of it; the default planning share is tested on its own below.
SETTINGS = TrajectorySettings(time_budget_s=2.0, bank_share=1.0)
TOL_REL = 1e-6


@pytest.fixture(scope="module")
def gen() -> TrajectoryGenerator:
    return TrajectoryGenerator(ENV, SETTINGS)


def assert_within_envelope(ref: Reference, lim: FlightLimits) -> None:
    """Every sample within bank, load factor, speed; rates between samples within limits."""
    k = 1.0 + TOL_REL
    assert np.all(np.abs(ref.bank) <= lim.bank_max_rad * k), np.abs(ref.bank).max()
    assert np.all(1.0 / np.cos(ref.bank) <= ENV.load_factor_max * k)
    assert np.all(ref.airspeed >= lim.v_lo_mps / k), ref.airspeed.min()
    assert np.all(ref.airspeed <= lim.v_hi_mps * k), ref.airspeed.max()
    dt = np.diff(ref.t)
    assert np.all(dt > 0)
    # Bank and speed are piecewise linear in time, so sample differences give the true rates.
    assert np.all(np.abs(np.diff(ref.bank)) / dt <= lim.bank_rate_max_rad_s * k + 1e-9)
    assert np.all(np.abs(np.diff(ref.airspeed)) / dt <= lim.accel_max_mps2 * k + 1e-9)
    assert np.all((ref.heading >= 0.0) & (ref.heading < 2 * math.pi))


def assert_in_boxes(ref: Reference, wps: TimedWaypoints, slack_m: float = 0.05) -> None:
    """Check the reference is inside each waypoint box in its horizon at the box time."""
    for p, t, tol in zip(wps.position, wps.time, wps.tolerance, strict=True):
        if t <= ref.t[0] + 1e-9 or t > ref.t[-1] + 1e-9:
            continue
        s = ref.sample(float(t))
        off = max(abs(s["east"] - p[0]), abs(s["north"] - p[1]))
        assert off <= tol + slack_m, f"box at t={t:.2f} missed: offset {off:.2f} m > {tol:.2f}"


def flyable_request(
    rng: np.random.Generator, lim: FlightLimits, n_wp: int
) -> tuple[np.ndarray, TimedWaypoints]:
    """Sample a start state and waypoints from a random trajectory that is itself flyable.

    The trajectory is integrated here (Euler, 0.05 s) with bank rate and acceleration inside the
    limits and bank and speed kept off their bounds, so the request is feasible by construction.
    """
    v = rng.uniform(lim.v_lo_mps + 2, lim.v_hi_mps - 2)
    phi = rng.uniform(-0.5, 0.5) * lim.bank_max_rad
    psi = rng.uniform(0, 2 * math.pi)
    x0 = np.array([0.0, 0.0, psi, phi, v])
    durations = rng.uniform(4.0, 9.0, size=n_wp)
    times = np.cumsum(durations)
    e = n = 0.0
    t, dt = 0.0, 0.05
    pos = []
    phi_cmd = rng.uniform(-0.9, 0.9) * lim.bank_max_rad
    v_cmd = rng.uniform(lim.v_lo_mps + 1, lim.v_hi_mps - 1)
    for t_wp in times:
        while t < t_wp - 1e-9:
            if rng.random() < dt / 3.0:
                phi_cmd = rng.uniform(-0.9, 0.9) * lim.bank_max_rad
                v_cmd = rng.uniform(lim.v_lo_mps + 1, lim.v_hi_mps - 1)
            step = min(dt, t_wp - t)
            phi += np.clip(
                phi_cmd - phi,
                -0.9 * lim.bank_rate_max_rad_s * step,
                0.9 * lim.bank_rate_max_rad_s * step,
            )
            v += np.clip(
                v_cmd - v, -0.9 * lim.accel_max_mps2 * step, 0.9 * lim.accel_max_mps2 * step
            )
            psi += G0 * math.tan(phi) / v * step
            e += v * math.sin(psi) * step
            n += v * math.cos(psi) * step
            t += step
        pos.append((e, n))
    tol = rng.uniform(20.0, 80.0, size=n_wp)
    offset = rng.uniform(-0.5, 0.5, size=(n_wp, 2)) * tol[:, None]
    return x0, TimedWaypoints(np.asarray(pos) + offset, times, tol)


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(seed=st.integers(0, 2**31 - 1), n_wp=st.integers(1, 4))
def test_random_flyable_requests_respect_envelope_and_boxes(
    gen: TrajectoryGenerator, seed: int, n_wp: int
) -> None:
    gen.reset()
    x0, wps = flyable_request(np.random.default_rng(seed), gen.limits, n_wp)
    ref = gen.plan(0.0, *x0, wps)
    assert gen.last is not None
    assert not ref.fallback, gen.last.reason
    assert_within_envelope(ref, gen.limits)
    assert_in_boxes(ref, wps)
    assert ref.t[0] == 0.0 and ref.east[0] == x0[0] and ref.north[0] == x0[1]


def test_a_lone_waypoint_ahead_of_a_fast_aircraft_is_reached(gen: TrajectoryGenerator) -> None:
    """A plan reaches a lone box ahead of an aircraft faster than v_ref (seed from hypothesis).

    The pads once ran along the start heading at v_ref pace: the plan passed 4 m outside the box.
    """
    gen.reset()
    x0, wps = flyable_request(np.random.default_rng(1_101_184_730), gen.limits, 1)
    ref = gen.plan(0.0, *x0, wps)
    assert not ref.fallback
    assert_in_boxes(ref, wps)


def route_c172x(turns: list[int]) -> TimedWaypoints:
    return turn_route(np.asarray(turns), 250.0, 250.0 / 35.0)


def test_closed_loop_route_has_no_fallback_and_passes_every_box() -> None:
    gen = TrajectoryGenerator(ENV, SETTINGS)
    rng = np.random.default_rng(7)
    turns = [0, *rng.integers(-1, 2, size=24).tolist()]
    route = route_c172x(turns)
    state = np.array([0.0, 0.0, 0.0, 0.0, 35.0])
    t0 = 0.0
    for i in range(len(turns) - 1):
        ref = gen.plan(t0, *state, route)
        assert not ref.fallback, gen.last.reason if gen.last else ""
        assert_within_envelope(ref, gen.limits)
        assert_in_boxes(ref, route)
        t0 = float(route.time[i])
        s = ref.sample(t0)
        state = np.array([s["east"], s["north"], s["heading"], s["bank"], s["airspeed"]])
    assert gen.stats.fallbacks == 0 and gen.stats.failures == 0
    assert gen.stats.solves == len(turns) - 1


SOLVERS = ["ipopt", "fatrop"]


@pytest.mark.parametrize("solver", SOLVERS)
def test_warm_start_reduces_iterations(solver: str) -> None:
    route = route_c172x([0, 1, 0, -1, -1, 0, 0, 1, 1, 0, -1, 0, 0, 1, 0])
    iters = {}
    warm_flags = {}
    conf = dataclasses.replace(SETTINGS, solver=solver)
    for mode in ("warm", "cold"):
        gen = TrajectoryGenerator(ENV, conf)
        state = np.array([0.0, 0.0, 0.0, 0.0, 35.0])
        t0 = 0.0
        for i in range(len(route.time) - 1):
            if mode == "cold":
                gen.reset()
            ref = gen.plan(t0, *state, route)
            t0 = float(route.time[i])
            s = ref.sample(t0)
            state = np.array([s["east"], s["north"], s["heading"], s["bank"], s["airspeed"]])
        assert gen.stats.fallbacks == 0
        iters[mode] = np.asarray(gen.stats.iterations)
        warm_flags[mode] = list(gen.stats.warm)
    # the warm run really warm-started every solve after its first; the cold one never did
    assert warm_flags["warm"][0] is False and all(warm_flags["warm"][1:])
    assert warm_flags["cold"].count(True) == 0
    assert iters["warm"].sum() < iters["cold"].sum(), iters
    # Re-solving an unchanged problem from its own solution converges at once (ipopt, primal
    # and dual warm start) or at least faster than cold (fatrop restarts its barrier).
    gen = TrajectoryGenerator(ENV, conf)
    gen.plan(0.0, 0.0, 0.0, 0.0, 0.0, 35.0, route)
    cold = gen.stats.iterations[-1]
    gen.plan(0.0, 0.0, 0.0, 0.0, 0.0, 35.0, route)
    assert gen.stats.warm[-1] and gen.stats.iterations[-1] <= (2 if solver == "ipopt" else
                                                               cold - 1) < cold  # fmt: skip


def test_unreachable_waypoints_give_counted_fallback(gen: TrajectoryGenerator) -> None:
    gen.reset()
    before = (gen.stats.fallbacks, gen.stats.infeasible, gen.stats.solves)
    far = TimedWaypoints(
        np.array([[0.0, 2000.0], [0.0, 4000.0]]), np.array([10.0, 20.0]), np.array([50.0, 50.0])
    )
    ref = gen.plan(0.0, 0.0, 0.0, 0.0, 0.0, 35.0, far)
    assert ref.fallback
    assert gen.last is not None and gen.last.fallback and "box missed" in gen.last.reason
    assert (gen.stats.fallbacks, gen.stats.infeasible, gen.stats.solves) == (
        before[0] + 1,
        before[1] + 1,
        before[2] + 1,
    )
    assert gen.stats.fallback_reasons[-1] == gen.last.reason
    assert_within_envelope(ref, gen.limits)
    # The fallback heads for the waypoint, speeding up at the acceleration limit.
    full = min(gen.limits.v_hi_mps, 35.0 + gen.limits.accel_max_mps2 * 20.0)
    assert ref.sample(20.0)["airspeed"] == pytest.approx(full)
    assert ref.north[-1] > ref.north[0] + 500.0


def test_solver_failure_and_overrun_are_counted_fallbacks() -> None:
    route = route_c172x([0, 1, 0])
    failing = TrajectoryGenerator(ENV, TrajectorySettings(max_iter=1, time_budget_s=2.0))
    ref = failing.plan(0.0, 0.0, 0.0, 0.0, 0.0, 35.0, route)
    assert ref.fallback and failing.stats.failures == 1 and failing.stats.fallbacks == 1
    assert failing.last is not None and failing.last.reason.startswith("solver:")
    assert_within_envelope(ref, failing.limits)
    slow = TrajectoryGenerator(ENV, TrajectorySettings(time_budget_s=1e-7))
    ref = slow.plan(0.0, 0.0, 0.0, 0.0, 0.0, 35.0, route)
    assert ref.fallback and slow.stats.over_budget == 1 and slow.stats.fallbacks == 1


def test_state_outside_envelope_is_clipped_and_bad_requests_raise(
    gen: TrajectoryGenerator,
) -> None:
    gen.reset()
    route = route_c172x([0, 0, 0])
    ref = gen.plan(0.0, 0.0, 0.0, 0.0, math.radians(50), 20.0, route)
    assert ref.bank[0] == pytest.approx(gen.limits.bank_max_rad)
    assert ref.airspeed[0] == pytest.approx(gen.limits.v_lo_mps)
    assert_within_envelope(ref, gen.limits)
    with pytest.raises(ValueError, match="no waypoint after t0"):
        gen.plan(100.0, 0.0, 0.0, 0.0, 0.0, 35.0, route)
    with pytest.raises(ValueError, match="horizon_waypoints"):
        TrajectorySettings(horizon_waypoints=0)
    with pytest.raises(ValueError, match="speed band"):
        TrajectoryGenerator(ENV, TrajectorySettings(stall_margin=2.0))
    with pytest.raises(ValueError, match="bank_share"):
        TrajectorySettings(bank_share=1.2)


def test_default_plans_leave_a_bank_margin_for_the_guidance() -> None:
    gen = TrajectoryGenerator(ENV, TrajectorySettings(time_budget_s=2.0))
    # Right turns through tight 10 m boxes want all the bank there is (30 deg with
    # bank_share=1); the default plan stops at the share.
    tight = turn_route(np.array([0, 1, 1, 1]), 250.0, 250.0 / 35.0, tolerance_m=10.0)
    ref = gen.plan(0.0, 0.0, 0.0, 0.0, 0.0, 35.0, tight)
    assert_within_envelope(ref, gen.limits)
    assert np.abs(ref.bank).max() == pytest.approx(0.85 * ENV.usable_bank_rad, rel=1e-6)


# Golden: c172x-like, start north at 35 m/s, waypoints straight, right diagonal, straight
# (250 m cells, dt = 250/35 s); the reference at the three waypoint times.
GOLDEN = np.array(
    [  # east m, north m, heading rad, bank rad, airspeed m/s
        [35.42113, 246.44142, 0.34944, 0.20172, 35.13662],
        [150.00022, 469.69601, 0.51744, -0.03144, 35.20735],
        [261.46727, 694.98831, 0.38997, -0.07123, 35.22119],
    ]
)
GOLDEN_TOL = np.array([0.5, 0.5, 2e-3, 2e-3, 0.02])  # solver tolerance 1e-4, across platforms


@pytest.mark.parametrize("solver", SOLVERS)
def test_golden_short_solve(solver: str) -> None:
    # One golden for both solvers: the twins must agree on the optimum to the solver tolerance.
    gen = TrajectoryGenerator(ENV, dataclasses.replace(SETTINGS, solver=solver))
    assert gen.solver_name == solver
    route = route_c172x([0, 1, -1])
    ref = gen.plan(0.0, 0.0, 0.0, 0.0, 0.0, 35.0, route)
    assert not ref.fallback
    got = np.array(
        [
            [ref.sample(float(t))[k] for k in ("east", "north", "heading", "bank", "airspeed")]
            for t in route.time
        ]
    )
    diff = np.abs(got - GOLDEN)
    worst = np.unravel_index(np.argmax(diff / GOLDEN_TOL), diff.shape)
    assert np.all(diff <= GOLDEN_TOL), (
        f"largest difference {diff[worst]:.3g} at waypoint {worst[0]}, field {worst[1]}; "
        f"got\n{np.array2string(got, precision=6, separator=', ')}"
    )


def test_two_known_waypoints_are_padded_and_flown_without_fallback() -> None:
    # The flown loop at q = 1 knows only the next two cells; the generator pads its 3-waypoint
    # horizon with a low-weight straight continuation. Cells of 300 m at 35 m/s: at least the
    # smallest cell at the planning bank with diagonals flown at sqrt(2) speed (307 m, less a
    # little the boxes absorb), acceleration 1 m/s^2 as the bridge sets it.
    turns = random_turns(32, np.random.default_rng(2))
    turns[0] = 0
    route = turn_route(turns, 300.0, 300.0 / 35.0)
    gen = TrajectoryGenerator(ENV, TrajectorySettings(time_budget_s=2.0, accel_max_mps2=1.0))
    state = np.array([0.0, 0.0, 0.0, 0.0, 35.0])
    t0 = 0.0
    for i in range(30):
        known = TimedWaypoints(route.position[i : i + 2], route.time[i : i + 2],
                               route.tolerance[i : i + 2])  # fmt: skip
        ref = gen.plan(t0, *state, known)
        assert not ref.fallback, gen.last.reason if gen.last else ""
        assert_within_envelope(ref, gen.limits)
        assert_in_boxes(ref, known)
        # the padded leg is planned too: the reference runs past the last known waypoint
        assert ref.t[-1] > known.time[-1] + 1.0
        t0 = float(route.time[i])
        s = ref.sample(t0)
        state = np.array([s["east"], s["north"], s["heading"], s["bank"], s["airspeed"]])
    assert gen.stats.fallbacks == 0 and gen.stats.box_misses == 0


def test_keep_in_rectangle_holds_the_reference_inside_where_it_would_have_overshot() -> None:
    # a right turn of 90 degrees (two 45-degree steps) onto an east leg: unconstrained, the arc
    # swings north of the leg; bounded 10 m short of that swing, the plan keeps inside and
    # still makes the boxes
    route = route_c172x([0, 1, 1, 0, 0])  # north, then north-east, then east at 500 m north
    x0 = np.array([0.0, 0.0, 0.0, 0.0, 35.0])
    free = TrajectoryGenerator(ENV, SETTINGS).plan(0.0, *x0, route)
    top = float(free.north.max())
    assert not free.fallback and top > float(route.position[2, 1])  # swings past the last leg
    keep = (-1e4, 1e4, -1e4, top - 10.0)
    gen = TrajectoryGenerator(ENV, SETTINGS, keep_in=keep)
    ref = gen.plan(0.0, *x0, route)
    assert not ref.fallback, gen.last.reason if gen.last else ""
    assert float(ref.north.max()) <= keep[3] + 2.0  # nodes bound exactly; samples within 2 m
    assert_within_envelope(ref, gen.limits)
    assert_in_boxes(ref, route, slack_m=0.5)
    with pytest.raises(ValueError, match="keep_in"):
        TrajectoryGenerator(ENV, SETTINGS, keep_in=(0.0, -1.0, 0.0, 1.0))


def test_generators_share_the_problem_their_frozen_settings_describe() -> None:
    """One built problem per distinct OcpSettings: equal settings share it, other limits do not."""
    a = TrajectoryGenerator(ENV, SETTINGS)
    assert TrajectoryGenerator(ENV, dataclasses.replace(SETTINGS)).ocp is a.ocp
    # the pad weight and the box-miss limit are per-solve inputs, not part of the problem
    other_solve = dataclasses.replace(SETTINGS, pad_weight=0.5, max_box_miss_m=10.0)
    assert TrajectoryGenerator(ENV, other_solve).ocp is a.ocp
    spec = OcpSettings.of(SETTINGS, a.limits, a.solver_name)
    assert shared_ocp(spec) is a.ocp and spec == OcpSettings.of(SETTINGS, a.limits, a.solver_name)
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.tol = 1.0  # type: ignore[misc]
    narrower = TrajectoryGenerator(ENV, dataclasses.replace(SETTINGS, bank_share=0.9))
    assert narrower.ocp is not a.ocp  # its cost is scaled by another bank limit


@pytest.mark.parametrize("solver", ["fatrop", "ipopt"])
def test_buffered_solve_and_dense_equal_the_python_calls(solver: str) -> None:
    """``Ocp.solve`` and ``Ocp.dense_states`` (CasADi buffers) give what calling through DM does."""
    import casadi

    from flight.trajectory_model import FunctionBuffer

    if not casadi.has_nlpsol(solver):
        pytest.skip(f"no {solver} in this casadi build")
    gen = TrajectoryGenerator(ENV, dataclasses.replace(SETTINGS, solver=solver))
    x0, wps = flyable_request(np.random.default_rng(3), gen.limits, 3)
    gen.plan(0.0, *x0, wps)  # a solution to start the next solve from, multipliers included
    prev = gen._prev
    assert prev is not None
    # a problem of its own: a fatrop memory's later solves depend on which bounds its first
    # solve had (measured), so both ways of calling start from unused memory
    ocp = build_problem(OcpSettings.of(gen.settings, gen.limits, solver))
    lbx, ubx = gen._lbx.copy(), gen._ubx.copy()
    lbx[:5] = ubx[:5] = x0
    p = np.concatenate([np.diff(np.concatenate([[0.0], wps.time])), wps.position.ravel(),
                        wps.tolerance, np.ones(3), [gen.v_ref], gen.wind])  # fmt: skip
    pw, pg, sg = ocp.perm_w, ocp.perm_g, ocp.sign_g
    for warm in (False, True):
        lam = (prev.lam_x, prev.lam_g) if warm else (None, None)
        w, lam_x, lam_g, st = ocp.solve(warm=warm, x0=prev.w, p=p, lbx=lbx, ubx=ubx,
                                        lam_x0=lam[0], lam_g0=lam[1])  # fmt: skip
        f = ocp.warm_solver if warm else ocp.solver
        args = {"x0": prev.w, "p": p, "lbx": lbx, "ubx": ubx, "lbg": ocp.lbg, "ubg": ocp.ubg}
        if warm:
            args |= {"lam_x0": prev.lam_x, "lam_g0": prev.lam_g}
        if pw is not None and pg is not None and sg is not None:
            args = {k: v[pw] if k in ("x0", "lbx", "ubx", "lam_x0") else v for k, v in args.items()}
            args |= {k: args[k][pg] for k in ("lbg", "ubg")}
            if warm:
                args["lam_g0"] = prev.lam_g[pg] * sg
        sol = f(**args)
        out = [np.asarray(sol[k]).ravel() for k in ("x", "lam_x", "lam_g")]
        if pw is not None and pg is not None and sg is not None:
            back = [np.empty_like(o) for o in out]
            back[0][pw], back[1][pw], back[2][pg] = out[0], out[1], out[2] * sg
            out = back
        for a, b in zip((w, lam_x, lam_g), out, strict=True):
            assert np.array_equal(a, b)
        assert st["iter_count"] == f.stats()["iter_count"]
    xs, us, _ = ocp.split(w)
    h = np.repeat(np.diff(np.concatenate([[0.0], wps.time])) / ocp.per_seg, ocp.per_seg)
    dense = np.asarray(ocp.dense(xs, us, h, gen.wind))
    assert np.array_equal(ocp.dense_states(w, h, gen.wind), dense)
    back = pickle.loads(pickle.dumps(ocp))  # its buffers stay behind; the copy makes its own
    assert np.array_equal(back.dense_states(w, h, gen.wind), dense)
    with pytest.raises(ValueError, match=r"input 0 .* takes 65 values, got 64"):
        FunctionBuffer(ocp.dense, (0,)).call([np.zeros(64), us.T.ravel(), h, gen.wind])
