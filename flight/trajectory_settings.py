"""What a reference must keep to: the trajectory generator's settings and the hard limits.

:class:`TrajectorySettings` configures :class:`flight.trajectory.TrajectoryGenerator`;
:class:`FlightLimits` are the envelope limits it plans within (planned to ``bank_share`` of the
usable bank), and :func:`within_limits` checks a planned trajectory against them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from flight.envelope import Envelope
from flight.trajectory_model import OcpWeights


@dataclass(frozen=True)
class TrajectorySettings:
    """Settings of the generator (SI units).

    ``horizon_waypoints``: waypoints optimised per replan (K); 3 is needed to schedule speed for
    diagonal steps (with 2 the c172x-like route misses boxes). ``nodes_per_waypoint``: shooting
    intervals per waypoint step (M). ``substeps``: RK4 steps per interval in the optimiser.
    ``output_substeps``: reference samples per interval. ``accel_max_mps2``: longitudinal
    acceleration limit; the default 0.5 m/s^2 (about 0.05 g) is conservative for light
    aircraft, whose excess thrust at cruise and drag at idle are both worth roughly 0.1 g.
    ``stall_margin``: airspeed is kept at or above ``v_min * (1 + stall_margin)``.
    ``time_budget_s``: wall time allowed per solve.
    ``max_iter``: solver iteration cap. ``max_box_miss_m``: largest box miss (m beyond the
    tolerance) accepted from the optimiser; more is treated as infeasible and falls back.
    ``tol``: the solver's convergence tolerance (ipopt and fatrop). ``warm_mu_init``: initial
    barrier parameter of a warm-started ipopt solve (adaptive barrier thereafter).
    ``pad_weight``: weight (relative to a real waypoint's 1) of the boxes that pad a horizon
    when fewer than ``horizon_waypoints`` waypoints are known: each continues the last known leg
    (with one waypoint, the leg from the aircraft) straight, one more leg at the same pace, with
    the last known tolerance, so the last known box is reached heading on and turn-ready instead
    of in whatever state ends the horizon cheapest (the flown loop at q = 1 knows only two cells
    ahead). ``bank_share``: share of the
    envelope's usable bank the reference may use (default 0.85); the rest is left to the
    tracking guidance, whose bank command saturates at ``AutopilotGains.bank_share`` (0.95) of
    the usable bank, so that the flown bank stays within the envelope. Size cells for the
    planned bank:
    ``min_cell_size(v, FlightLimits.from_envelope(env, settings).bank_max_rad)``.
    ``compiled``: solve with the problem compiled to C and cached on disk
    (:mod:`flight.solver_cache`; the same solutions, less CPU per solve, a few seconds of
    compiling the first time a problem is met on a machine).
    """

    horizon_waypoints: int = 3
    nodes_per_waypoint: int = 4
    substeps: int = 1
    output_substeps: int = 4
    accel_max_mps2: float = 0.5
    stall_margin: float = 0.2
    time_budget_s: float = 0.05
    max_iter: int = 100
    max_box_miss_m: float = 50.0
    tol: float = 1e-4
    warm_mu_init: float = 1e-3
    weights: OcpWeights = field(default_factory=OcpWeights)
    bank_share: float = 0.85
    pad_weight: float = 0.1
    solver: str = "auto"
    compiled: bool = False

    def __post_init__(self) -> None:
        if self.horizon_waypoints < 1:
            raise ValueError(f"horizon_waypoints must be >= 1, got {self.horizon_waypoints}")
        if self.nodes_per_waypoint < 2:
            raise ValueError(f"nodes_per_waypoint must be >= 2, got {self.nodes_per_waypoint}")
        if self.substeps < 1 or self.output_substeps < 1:
            raise ValueError(
                f"substeps and output_substeps must be >= 1, got {self.substeps}, "
                f"{self.output_substeps}"
            )
        if self.accel_max_mps2 <= 0.0:
            raise ValueError(f"accel_max_mps2 must be positive, got {self.accel_max_mps2}")
        if self.stall_margin < 0.0:
            raise ValueError(f"stall_margin must be >= 0, got {self.stall_margin}")
        if self.time_budget_s <= 0.0:
            raise ValueError(f"time_budget_s must be positive, got {self.time_budget_s}")
        if self.max_iter < 1:
            raise ValueError(f"max_iter must be >= 1, got {self.max_iter}")
        if self.max_box_miss_m < 0.0:
            raise ValueError(f"max_box_miss_m must be >= 0, got {self.max_box_miss_m}")
        if not 0.0 < self.tol < 1.0:
            raise ValueError(f"tol must be in (0, 1), got {self.tol}")
        if self.pad_weight < 0.0:
            raise ValueError(f"pad_weight must be >= 0, got {self.pad_weight}")
        if self.solver not in ("auto", "fatrop", "ipopt"):
            raise ValueError(f"solver must be 'auto', 'fatrop' or 'ipopt', got {self.solver!r}")
        if not 0.0 < self.bank_share <= 1.0:
            raise ValueError(f"bank_share must be in (0, 1], got {self.bank_share}")


@dataclass(frozen=True)
class FlightLimits:
    """The hard limits a reference satisfies, derived from an envelope and the settings.

    ``bank_max_rad``: ``bank_share`` of the usable bank (bank and load-factor limits), the
    planning bank; ``bank_rate_max_rad_s``;
    ``v_lo_mps = v_min * (1 + stall_margin)``; ``v_hi_mps = v_max``; ``accel_max_mps2``.
    """

    bank_max_rad: float
    bank_rate_max_rad_s: float
    v_lo_mps: float
    v_hi_mps: float
    accel_max_mps2: float

    @classmethod
    def from_envelope(cls, envelope: Envelope, settings: TrajectorySettings) -> FlightLimits:
        """Limits for ``envelope`` under ``settings``; raises if no speed band is left."""
        v_lo = envelope.v_min_mps * (1.0 + settings.stall_margin)
        if v_lo >= envelope.v_max_mps:
            raise ValueError(
                f"stall_margin {settings.stall_margin} leaves no speed band: v_min*(1+margin) = "
                f"{v_lo:.1f} m/s >= v_max = {envelope.v_max_mps:.1f} m/s"
            )
        return cls(
            bank_max_rad=settings.bank_share * envelope.usable_bank_rad,
            bank_rate_max_rad_s=envelope.bank_rate_max_rad_s,
            v_lo_mps=v_lo,
            v_hi_mps=envelope.v_max_mps,
            accel_max_mps2=settings.accel_max_mps2,
        )


def within_limits(
    xs: NDArray[np.float64], us: NDArray[np.float64], limits: FlightLimits, rel_tol: float = 1e-6
) -> bool:
    """Whether states (NX, n) and controls (NU, n-1) respect every hard limit to ``rel_tol``."""
    lim = limits
    k = 1.0 + rel_tol
    return bool(
        np.isfinite(xs).all()
        and np.isfinite(us).all()
        and (np.abs(xs[3]) <= lim.bank_max_rad * k).all()
        and (xs[4] >= lim.v_lo_mps / k).all()
        and (xs[4] <= lim.v_hi_mps * k).all()
        and (np.abs(us[0]) <= lim.bank_rate_max_rad_s * k).all()
        and (np.abs(us[1]) <= lim.accel_max_mps2 * k).all()
    )
