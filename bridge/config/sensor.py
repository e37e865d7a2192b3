"""The ``[sensor]`` section: the miss probability per scan, or the sweep width or camera giving it.

Exactly one of ``eta``, ``sweep_width_m`` and ``fov_deg``; the last two give ``eta`` through
:mod:`bridge.config.sweep_width`, derived before validation (:func:`eta_from_metres`) from the
cell size and, for a camera, the lowest layer's height.
"""

from __future__ import annotations

from typing import Any, get_args

from pydantic import Field, StrictFloat

from bridge.config.base import Number, SectionModel, is_number
from bridge.config.errors import FieldProblem
from bridge.config.flight import MAX_ALTITUDE_M, FlightSpec
from bridge.config.limits import MIN_THRESHOLD
from bridge.config.sweep_width import (
    MAX_FOV_DEG,
    MAX_SWEEP_WIDTH_M,
    EtaSource,
    camera_layers,
    camera_width,
    eta_of_sweep,
)


class SensorSpec(SectionModel):
    """``[sensor]``: the miss probability per scan (or what gives it in metres) and the threshold.

    Exactly one of ``eta``, ``sweep_width_m`` and ``fov_deg``; the last two give ``eta``
    (:mod:`bridge.config.sweep_width`), filled in by :func:`eta_from_metres`.
    """

    eta: StrictFloat = Field(gt=0, le=1, description="a number in (0, 1] (z <- eta**m z, Eq. 2)")
    sweep_width_m: Number | None = Field(
        default=None, gt=0, le=MAX_SWEEP_WIDTH_M,
        description=f"a sweep width W in m in (0, {MAX_SWEEP_WIDTH_M:.0f}] (eta = exp(-W / s) "
        "over a cell of side s)",
    )
    fov_deg: Number | None = Field(
        default=None, gt=0, le=MAX_FOV_DEG,
        description=f"a downward camera's full field of view in degrees in (0, {MAX_FOV_DEG:g}] "
        "(W = 2 h tan(fov / 2) at each layer's height h; needs [flight])",
    )
    C: StrictFloat = Field(
        ge=MIN_THRESHOLD, lt=1,
        description=f"a number in [{MIN_THRESHOLD:g}, 1) (fully searched when z <= C)",
    )


def eta_from_metres(data: dict[str, Any]) -> dict[str, Any]:
    """Derive ``sensor.eta`` in raw scenario data from ``sweep_width_m`` or ``fov_deg``.

    Exactly one of the three is given; ``eta`` itself leaves ``data`` as it is.
    """
    sensor = data["sensor"]
    given = [k for k in get_args(EtaSource) if sensor.get(k) is not None]
    if sensor.get("eta") is not None:
        given.insert(0, "eta")
    if len(given) != 1:
        path, value = (f"sensor.{given[-1]}", sensor[given[-1]]) if given else (
            "sensor", sensor)
        raise FieldProblem(path, value, "exactly one of sensor.eta, sensor.sweep_width_m "
                           "(m) and sensor.fov_deg (deg)")
    key = given[0]
    if key == "eta":
        return data
    value = sensor[key]
    top = MAX_FOV_DEG if key == "fov_deg" else MAX_SWEEP_WIDTH_M
    if not is_number(value) or not 0 < value <= top:
        raise FieldProblem(f"sensor.{key}", value,
                           str(SensorSpec.model_fields[key].description))
    flight = data.get("flight")
    if key == "fov_deg" and not isinstance(flight, dict):
        raise FieldProblem("sensor.fov_deg", value, "a [flight] section with it (each "
                           "layer's height sets the camera's strip)")
    cell = _cell_size(data, key, value)
    width = float(value)
    if key == "fov_deg" and isinstance(flight, dict):
        spec = FlightSpec.model_fields["base_altitude_m"]
        base = flight.get("base_altitude_m", spec.default)
        if not is_number(base) or not 0 < base <= MAX_ALTITUDE_M:
            raise FieldProblem("flight.base_altitude_m", base, str(spec.description))
        width = camera_width(float(base), float(value))
    eta = eta_of_sweep(width, float(cell))
    if not eta > 0:
        raise FieldProblem(f"sensor.{key}", value, f"a sweep width W with eta = exp(-W / s) "
                           f"> 0 in float64 (W / s below 745; here {width / cell:.3g})")
    return dict(data, sensor=dict(sensor, eta=eta))


def _cell_size(data: dict[str, Any], key: str, value: Any) -> Any:
    """Find the cell side ``eta = exp(-W / s)`` needs: ``area.cell_size_m``, else the flight's."""
    area, flight = data.get("area"), data.get("flight")
    where = next((f"{name}.cell_size_m" for name, section in (("area", area),
                  ("flight", flight)) if isinstance(section, dict)
                  and section.get("cell_size_m") is not None), None)
    if where is None:
        raise FieldProblem(f"sensor.{key}", value, "a cell size with it (flight.cell_size_m "
                           "or area.cell_size_m): eta = exp(-W / s) needs the side s")
    section, field = where.split(".")
    cell = data[section][field]
    if not is_number(cell) or not cell > 0:
        raise FieldProblem(where, cell, f"the side of a cell in m (> 0), from which "
                           f"sensor.{key} derives eta")
    return cell


def sensor_resolved(
    sensor: SensorSpec, flight: FlightSpec | None, area_cell_m: float | None, n: int
) -> dict[str, Any] | None:
    """Report the ``eta`` a sweep width or camera gives, with its inputs (None for an ``eta``).

    A camera's ``eta`` is per layer; the planner's is the lowest layer's (vehicle 0), the
    largest miss probability (:mod:`bridge.config.sweep_width`).
    """
    cell = flight.cell_size_m if flight is not None else area_cell_m
    if cell is None or (sensor.sweep_width_m is None and sensor.fov_deg is None):
        return None
    out: dict[str, Any] = {"eta": sensor.eta, "cell_size_m": float(cell)}
    if sensor.sweep_width_m is not None:
        return out | {"from": "sweep_width_m", "sweep_width_m": float(sensor.sweep_width_m)}
    if flight is None or sensor.fov_deg is None:  # refused by validation
        return None
    layers = camera_layers(float(sensor.fov_deg), float(flight.base_altitude_m),
                           float(flight.layer_spacing_m), n, float(cell))
    return out | {"from": "fov_deg", "fov_deg": float(sensor.fov_deg),
                  "planner_eta": "the lowest layer's (vehicle 0): the narrowest strip",
                  "layers": layers}
