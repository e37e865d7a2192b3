"""The trajectory generator's solver side: the problem it solves, its options, what each solve did.

:class:`OcpSettings` is everything a built problem depends on; :func:`shared_ocp` builds each
problem once per process; :func:`resolve_solver` and the options pick and bound the NLP solver
(fatrop or ipopt); :class:`SolverStats` and :class:`PlanInfo` record the solves.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flight.solver_cache import cache_dir
from flight.trajectory_model import Ocp, OcpWeights, build_ocp
from flight.trajectory_settings import FlightLimits, TrajectorySettings

_OCP_CACHE: dict[OcpSettings, Ocp] = {}
OCP_CACHE_SIZE = 16
"""Built problems kept per process (one per distinct :class:`OcpSettings`)."""


def shared_ocp(spec: OcpSettings) -> Ocp:
    """Return the problem ``spec`` describes, built once per process and then shared.

    Every solve's inputs (guess, parameters, bounds, multipliers) are passed per call, so
    generators sharing a problem solve exactly as with their own; a team of one model builds
    (and JIT-sets up) its solvers once instead of once per aircraft.
    """
    ocp = _OCP_CACHE.get(spec)
    if ocp is None:
        if len(_OCP_CACHE) >= OCP_CACHE_SIZE:
            _OCP_CACHE.pop(next(iter(_OCP_CACHE)))
        ocp = _OCP_CACHE[spec] = build_problem(spec)
    return ocp


def build_problem(spec: OcpSettings) -> Ocp:
    """Build the problem ``spec`` describes (a new one: :func:`shared_ocp` shares them)."""
    return build_ocp(
        n_seg=spec.n_seg, per_seg=spec.per_seg, substeps=spec.substeps,
        dense_substeps=spec.dense_substeps, bank_max=spec.bank_max,
        bank_rate_max=spec.bank_rate_max, accel_max=spec.accel_max, weights=spec.weights,
        solver_options=_solver_options(spec, warm=False),
        warm_options=_solver_options(spec, warm=True), solver=spec.solver,
        compiled_in=cache_dir() if spec.compiled else None,
    )  # fmt: skip


@dataclass(frozen=True)
class OcpSettings:
    """Everything a built problem depends on: the key of the per-process cache (SI units).

    Its shape (``n_seg`` waypoints of ``per_seg`` intervals, ``substeps`` and ``dense_substeps``
    RK4 steps per interval), the limits that scale its cost (``bank_max`` rad,
    ``bank_rate_max`` rad/s, ``accel_max`` m/s^2), the cost ``weights``, the ``solver``
    ("ipopt" or "fatrop") and the settings its options are made of (``max_iter``, ``tol``,
    ``time_budget_s``, ``warm_mu_init``, ``compiled``, as in :class:`TrajectorySettings`).
    """

    n_seg: int
    per_seg: int
    substeps: int
    dense_substeps: int
    bank_max: float
    bank_rate_max: float
    accel_max: float
    weights: OcpWeights
    solver: str
    max_iter: int
    tol: float
    time_budget_s: float
    warm_mu_init: float
    compiled: bool = False

    @classmethod
    def of(cls, settings: TrajectorySettings, limits: FlightLimits, solver: str) -> OcpSettings:
        """Describe the problem of a generator with ``settings`` and ``limits`` under ``solver``."""
        s = settings
        return cls(
            n_seg=s.horizon_waypoints, per_seg=s.nodes_per_waypoint, substeps=s.substeps,
            dense_substeps=s.output_substeps, bank_max=limits.bank_max_rad,
            bank_rate_max=limits.bank_rate_max_rad_s, accel_max=s.accel_max_mps2,
            weights=s.weights, solver=solver, max_iter=s.max_iter, tol=s.tol,
            time_budget_s=s.time_budget_s, warm_mu_init=s.warm_mu_init, compiled=s.compiled,
        )  # fmt: skip


@dataclass
class SolverStats:
    """Counters and per-solve records of one generator; nothing is dropped or hidden.

    ``solves``: optimiser calls. ``failures``: solver did not report success.
    ``over_budget``: solves slower than the budget. ``envelope_violations``: solutions that broke
    a hard limit beyond tolerance. ``infeasible``: solutions missing a box by more than
    ``max_box_miss_m``. ``box_misses``: accepted solutions that missed a box by a smaller
    positive amount (graceful degradation). ``fallbacks``: references replaced by the fallback
    (each with ``fallback_reasons`` entry). Lists hold one entry per solve: wall time (s, the
    budget's clock), process CPU time (s, less sensitive to machine load), iterations, whether
    it was warm-started.
    """

    solves: int = 0
    failures: int = 0
    over_budget: int = 0
    envelope_violations: int = 0
    infeasible: int = 0
    box_misses: int = 0
    fallbacks: int = 0
    solve_times_s: list[float] = field(default_factory=list)
    solve_cpu_s: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    warm: list[bool] = field(default_factory=list)
    fallback_reasons: list[str] = field(default_factory=list)

    def summary(self) -> dict[str, float]:
        """Median, p99 and max solve time (s), mean iterations, and the counters."""
        t = np.asarray(self.solve_times_s) if self.solve_times_s else np.zeros(1)
        it = np.asarray(self.iterations) if self.iterations else np.zeros(1)
        return {
            "solves": float(self.solves),
            "median_s": float(np.median(t)),
            "p99_s": float(np.percentile(t, 99)),
            "max_s": float(np.max(t)),
            "mean_iterations": float(np.mean(it)),
            "failures": float(self.failures),
            "over_budget": float(self.over_budget),
            "envelope_violations": float(self.envelope_violations),
            "infeasible": float(self.infeasible),
            "box_misses": float(self.box_misses),
            "fallbacks": float(self.fallbacks),
        }


@dataclass(frozen=True)
class PlanInfo:
    """What happened in the last :meth:`TrajectoryGenerator.plan` call.

    ``status``: solver return status. ``box_miss_m``: (k,) m outside each optimised box (0
    inside). ``reason``: why the fallback was used ("" when it was not).
    """

    status: str
    iterations: int
    solve_time_s: float
    warm: bool
    box_miss_m: NDArray[np.float64]
    fallback: bool
    reason: str

def resolve_solver(name: str) -> str:
    """Return the NLP plugin ``name`` means: ``"auto"`` is fatrop if casadi ships it, else ipopt."""
    import casadi

    if name == "auto":
        return "fatrop" if casadi.has_nlpsol("fatrop") else "ipopt"
    if not casadi.has_nlpsol(name):
        raise ValueError(f"solver {name!r} is not available in this casadi build")
    return name


def _solver_options(s: OcpSettings, *, warm: bool) -> dict[str, Any]:
    """Quiet, bounded options of ``s.solver`` ("ipopt" or "fatrop") for a cold or a warm start.

    fatrop has no warm-start switches: both of its solvers take the shifted primal guess.
    """
    if s.solver == "fatrop":
        fatrop = {"print_level": 0, "max_iter": s.max_iter, "tol": s.tol}
        return {"print_time": False, "error_on_fail": False, "expand": True, "fatrop": fatrop}
    ipopt: dict[str, Any] = {
        "print_level": 0,
        "sb": "yes",
        "max_iter": s.max_iter,
        "max_wall_time": 4.0 * s.time_budget_s,
        "tol": s.tol,
        "acceptable_tol": 1e2 * s.tol,
        "mu_strategy": "adaptive",
        "linear_solver": "mumps",
    }
    if warm:
        # Start near the shifted optimum: small barrier, duals taken from the last solve. The
        # barrier stays adaptive: with a monotone 1e-4 barrier the solves whose horizon gained
        # a new waypoint (most of them) took 40-50 iterations at the 99th percentile.
        ipopt |= {
            "warm_start_init_point": "yes",
            "mu_init": s.warm_mu_init,
            "warm_start_bound_push": 1e-6,
            "warm_start_bound_frac": 1e-6,
            "warm_start_slack_bound_push": 1e-6,
            "warm_start_slack_bound_frac": 1e-6,
            "warm_start_mult_bound_push": 1e-6,
        }
    return {"print_time": False, "error_on_fail": False, "ipopt": ipopt}
