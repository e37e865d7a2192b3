"""The trajectory verb's input: each vehicle's scheduled cells as timed waypoints and orders."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from bridge.frames import GridFrame
from flight.reference import TimedWaypoints
from flight.vehicle import Fault, StepOrder
from planner.team import TeamState, queued_state

MARGIN_PULL = 0.15
"""Share of a cell by which waypoints in margin cells are moved towards the searched area."""


def cell_waypoints(
    frame: GridFrame, state: TeamState, t1: int, dt: float, tolerance_m: float
) -> list[TimedWaypoints]:
    """Each vehicle's scheduled cells ``t1 .. t1+q`` as timed waypoints (centres, m; s).

    ``state`` is the team at ``t1`` (its cells) with its queue of ``q`` decided moves. Every
    box is ``tolerance_m``: a looser box for later cells lets the plan aim at a corner the next
    replan, where that cell's box binds, can no longer leave in time. Waypoints in margin
    cells are pulled :data:`MARGIN_PULL` of a cell towards the area (the box stays in the cell).
    """
    q = state.plan_ahead
    xs, ys = [state.x], [state.y]
    for j in range(1, q + 1):
        xj, yj, _ = queued_state(state, j)
        xs.append(xj)
        ys.append(yj)
    e, n = waypoint_centres(frame, np.stack(xs, 1), np.stack(ys, 1))
    times = (t1 + np.arange(q + 1, dtype=np.float64)) * dt
    tol = np.full(q + 1, tolerance_m)
    return [
        TimedWaypoints(np.stack([e[i], n[i]], 1), times, tol) for i in range(state.n)
    ]


def waypoint_centres(
    frame: GridFrame, cx: NDArray[np.int64], cy: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Waypoint ``(east, north)`` (m) of cells ``(cx, cy)``: centres, margin cells pulled in.

    Margin cells (nothing is scanned there; they are room to turn) aim :data:`MARGIN_PULL` of
    a cell towards the area, so the turns flown there keep clear of the flyable region's edge.
    """
    e, n = frame.cell_centre(cx, cy)
    pull = MARGIN_PULL * frame.cell_size_m
    area = frame.area
    e = e + pull * ((cx < 0).astype(float) - (cx >= area.lx).astype(float))
    n = n + pull * ((cy < 0).astype(float) - (cy >= area.ly).astype(float))
    return e, n


def step_orders(
    frame: GridFrame, scheduled: TeamState, t: int, dt: float, tolerance_m: float,
    up: NDArray[np.float64], faults: dict[int, tuple[int, Fault]],
) -> list[StepOrder]:
    """Order every live vehicle through its scheduled cells for the step ``t -> t+1``.

    ``up``: (n,) each vehicle's layer altitude (m); ``faults``: ``{vehicle id: (step, kind)}``,
    a fault switched on at the start of its step.
    """
    wps = cell_waypoints(frame, scheduled, t + 1, dt, tolerance_m)
    ids = scheduled.ids
    return [
        StepOrder(int(ids[i]), wps[i], (t + 1) * dt, float(up[i]),
                  _faults_at(faults, int(ids[i]), t))
        for i in range(scheduled.n) if scheduled.alive[i]
    ]


def _faults_at(faults: dict[int, tuple[int, Fault]], vid: int, step: int) -> tuple[Fault, ...]:
    """Faults switched on for vehicle ``vid`` at ``step * dt`` (the step ``step -> step+1``)."""
    f = faults.get(vid)
    return (f[1],) if f is not None and f[0] == step else ()
