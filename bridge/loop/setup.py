"""A scenario's ``[flight]`` section resolved for the loop: frame, models, timing, fleet start."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bridge.config.errors import InputError
from bridge.config.scenario import Scenario
from bridge.frames import GridFrame
from bridge.loop.preflight import FlightProfile, ModelProfile, preflight
from flight.envelope import Envelope
from flight.fleet import Executor
from flight.trajectory_settings import TrajectorySettings
from flight.vehicle import Fault, VehicleSetup, Wind
from planner.team import TeamState

KEEP_IN_M = 20.0
"""Distance (m) inside area-plus-margin's edge that references are kept to (the generator's
``keep_in``): an aircraft is lost for leaving that region, and tracking errors are a few m."""

@dataclass(frozen=True)
class FlightSetup:
    """A scenario's ``[flight]`` section resolved for ``n`` vehicles (SI units).

    ``faults``: ``{vehicle id: (step, kind)}`` induced failures; ``losses``: ``{vehicle id:
    step}`` scheduled removals (the grid model's ``[[losses]]``). ``profiles``: each vehicle's
    model as measured by :func:`bridge.loop.preflight.preflight`. ``min_separation_m``: the
    3D distance (m) whose breaches a flown run counts. ``workers`` and ``executor``: the
    processes the fleet flies on, besides this one local processes or Ray actors
    (:class:`flight.fleet.Fleet`).
    """

    frame: GridFrame
    models: tuple[str, ...]
    profiles: tuple[ModelProfile, ...]
    aircraft_dir: str | None
    airspeed_mps: float
    dt_step_s: float
    tolerance_m: float
    footprint_radius_m: float | None
    wind: Wind | None
    workers: int
    faults: dict[int, tuple[int, Fault]]
    losses: dict[int, int]
    trajectory: TrajectorySettings
    min_separation_m: float = 30.0
    executor: Executor = "local"

    @property
    def envelopes(self) -> tuple[Envelope, ...]:
        """Each vehicle's envelope (the scenario's bank limit and nominal speed applied)."""
        return tuple(p.envelope for p in self.profiles)


def flight_setup(
    scenario: Scenario, profile: FlightProfile | None = None, *, workers: int | None = None,
    executor: Executor = "local",
) -> FlightSetup:
    """Resolve ``scenario.flight`` with its pre-flight ``profile`` (run here when not given).

    ``workers``: overrides ``flight.workers``; ``executor``: where the workers besides this
    process fly.

    Raises InputError when the scenario has no ``[flight]`` or fails the pre-flight checks.
    """
    spec = scenario.flight
    if spec is None:
        raise InputError(f"{scenario.name}: no [flight] section, nothing to fly")
    if profile is None:
        profile = preflight(scenario)
    # the model list and the failures were checked against the team when the scenario was read
    models = spec.models_for(scenario.team.n_vehicles)
    faults: dict[int, tuple[int, Fault]] = {f.vehicle: (f.step, f.kind) for f in spec.failures}
    frame = grid_frame(scenario)
    wind = None
    if spec.wind is not None:
        wind = Wind(float(spec.wind.speed_mps), math.radians(float(spec.wind.from_deg)),
                    spec.wind.turbulence, bool(spec.wind.planned))
    return FlightSetup(
        frame=frame,
        models=models,
        profiles=tuple(profile.of(m) for m in models),
        aircraft_dir=spec.aircraft_dir,
        airspeed_mps=profile.airspeed_mps,
        dt_step_s=profile.dt_step_s,
        tolerance_m=float(spec.tolerance_share) * 0.5 * float(spec.cell_size_m),
        footprint_radius_m=None if spec.footprint_radius_m is None else float(
            spec.footprint_radius_m),
        wind=wind,
        workers=int(workers if workers is not None else spec.workers),
        faults=faults,
        losses=dict(scenario.loss_schedule),
        trajectory=profile.trajectory,
        min_separation_m=float(spec.min_separation_m),
        executor=executor,
    )


def grid_frame(scenario: Scenario) -> GridFrame:
    """Place the scenario's grid: a place's corner and rotation, or ``[flight]``'s origin."""
    spec = scenario.flight
    if spec is None:
        raise InputError(f"{scenario.name}: no [flight] section, nothing to fly")
    placed = scenario.area.placed
    lat, lon, rotation = (float(spec.origin_lat), float(spec.origin_lon), 0.0) if (
        placed is None) else (placed.origin_lat, placed.origin_lon, placed.rotation_deg)
    return GridFrame(
        scenario.grid, float(spec.cell_size_m), origin_lat_deg=lat, origin_lon_deg=lon,
        base_altitude_m=float(spec.base_altitude_m), layer_spacing_m=float(spec.layer_spacing_m),
        rotation_deg=rotation,
    )


def keep_in_box(frame: GridFrame) -> tuple[float, float, float, float]:
    """Return the rectangle ``(e_lo, e_hi, n_lo, n_hi)`` (m) references keep in.

    :data:`KEEP_IN_M` inside area-plus-margin (the generator's ``keep_in``).
    """
    e_lo, e_hi, n_lo, n_hi = frame.flyable_bounds()
    return (e_lo + KEEP_IN_M, e_hi - KEEP_IN_M, n_lo + KEEP_IN_M, n_hi - KEEP_IN_M)


def vehicle_setups(setup: FlightSetup, state: TeamState) -> list[VehicleSetup]:
    """Trimmed start of each vehicle: its start cell's centre, its layer, its heading."""
    fr = setup.frame
    e, n = fr.cell_centre(state.x, state.y)
    up = fr.layer_altitude(np.arange(state.n))
    psi = fr.course_of_heading(state.o)
    keep_in = keep_in_box(fr)
    return [
        VehicleSetup(
            vehicle_id=int(state.ids[i]), model=setup.models[i],
            aircraft_dir=setup.aircraft_dir, envelope=setup.profiles[i].envelope,
            trim_range=setup.profiles[i].trim_range, authority=setup.profiles[i].authority,
            origin=(fr.origin_lat_deg, fr.origin_lon_deg, fr.origin_alt_m),
            start=(float(e[i]), float(n[i]), float(up[i])), heading_rad=float(psi[i]),
            airspeed_mps=setup.airspeed_mps, wind=setup.wind, trajectory=setup.trajectory,
            keep_in=keep_in,
        )
        for i in range(state.n)
    ]
