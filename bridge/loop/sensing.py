"""The sense verb: flown states, losses and scans from what each aircraft really flew in a step.

The map is updated only from these counts (Eqs. 2-3, ``z <- z * eta**count``), so a cell the
plan scheduled but no aircraft flew over keeps its uncertainty.

Default sensor (``footprint_radius_m=None``): one look per vehicle per step, at the cell under
the flown position at the step's scan instant (the end of the step, when the plan has the
aircraft over the centre of the cell it entered). This matches the grid-only model, where each
vehicle scans exactly the cell it entered, so flown and grid-only runs are comparable.

Footprint sensor (``footprint_radius_m=r``): one look per vehicle per step at every cell whose
centre lies within ``r`` m of a flown position (horizontal distance), plus the cell under it.
Passing several positions per vehicle (``(n, k)`` samples along the step's track) gives a swept
footprint; a cell counts once per vehicle per step however many samples see it.

Margin cells are never scanned; lost aircraft and non-finite positions scan nothing.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bridge.frames import GridFrame, track_heading
from bridge.loop.flight_log import StepTracks
from bridge.loop.flight_record import LossRecord
from flight.vehicle import StepResult
from planner.team import TeamState


def scan_counts(
    frame: GridFrame,
    east: ArrayLike,
    north: ArrayLike,
    alive: ArrayLike,
    footprint_radius_m: float | None = None,
) -> NDArray[np.int64]:
    """Count the looks per searched cell, ``(lx, ly)`` int64, from flown positions.

    ``east``, ``north``: ``(n,)`` or ``(n, k)`` m (k samples per vehicle); ``alive``: ``(n,)``
    bool. Each vehicle contributes at most one look to a cell per call.
    """
    looked = scan_looks(frame, east, north, alive, footprint_radius_m)
    return np.asarray(looked.sum(axis=0, dtype=np.int64))


def scan_looks(
    frame: GridFrame,
    east: ArrayLike,
    north: ArrayLike,
    alive: ArrayLike,
    footprint_radius_m: float | None = None,
) -> NDArray[np.bool_]:
    """Which searched cells each vehicle looked at, ``(n, lx, ly)`` bool (see :func:`scan_counts`).

    Kept per vehicle so that each one's share of the uncertainty removed can be told apart.
    """
    e = np.asarray(east, dtype=np.float64)
    nn = np.asarray(north, dtype=np.float64)
    live = np.asarray(alive, dtype=bool)
    if e.ndim == 1:
        e, nn = e[:, None], nn[:, None]
    n = live.shape[0]
    if e.shape != nn.shape or e.shape[0] != n:
        raise ValueError(
            f"positions must be (n,) or (n, k) with n = {n} vehicles, got east {e.shape}, "
            f"north {nn.shape}"
        )
    if footprint_radius_m is not None and not (
        math.isfinite(footprint_radius_m) and footprint_radius_m >= 0.0
    ):
        raise ValueError(f"footprint_radius_m must be >= 0 m, got {footprint_radius_m}")

    area = frame.area
    vehicle = np.broadcast_to(np.arange(n)[:, None], e.shape)
    ok = np.isfinite(e) & np.isfinite(nn) & live[:, None]
    e, nn, vehicle = e[ok], nn[ok], vehicle[ok]
    cx, cy = frame.cell_of(e, nn)
    cells_x, cells_y, who = [cx], [cy], [vehicle]

    if footprint_radius_m:
        s = frame.cell_size_m
        reach = math.ceil(footprint_radius_m / s) + 1
        off = np.arange(-reach, reach + 1)
        ox, oy = (a.ravel() for a in np.meshgrid(off, off, indexing="ij"))
        kx = cx[:, None] + ox[None, :]
        ky = cy[:, None] + oy[None, :]
        ce, cn = frame.cell_centre(kx, ky)
        within = np.hypot(ce - e[:, None], cn - nn[:, None]) <= footprint_radius_m
        cells_x.append(kx[within])
        cells_y.append(ky[within])
        who.append(np.broadcast_to(vehicle[:, None], kx.shape)[within])

    x, y, v = np.concatenate(cells_x), np.concatenate(cells_y), np.concatenate(who)
    inside = area.inside(x, y)
    looked = np.zeros((n, area.lx, area.ly), dtype=bool)
    looked[v[inside], x[inside], y[inside]] = True
    return looked


@dataclass
class SensedStep:
    """What a flown step left for the map and the team: tracks, who is alive, where each is.

    ``east``/``north``: (n,) m at the scan instant (NaN for vehicles not flying); ``x, y, o``:
    (n,) the flown cells and headings (the scheduled ones for vehicles not flying).
    """

    flown: StepTracks
    alive: NDArray[np.bool_]
    east: NDArray[np.float64]
    north: NDArray[np.float64]
    x: NDArray[np.int64]
    y: NDArray[np.int64]
    o: NDArray[np.int64]


def sense_step(
    frame: GridFrame, results: dict[int, StepResult], scheduled: TeamState,
    ids: NDArray[np.int64], t: int, dt: float,
) -> SensedStep:
    """Turn the fleet's results of step ``t`` into flown states and losses (tracks cut there)."""
    n = scheduled.n
    out = SensedStep(
        StepTracks(frame, n), scheduled.alive.copy(), np.full(n, np.nan), np.full(n, np.nan),
        scheduled.x.copy(), scheduled.y.copy(), scheduled.o.copy(),
    )
    for i in range(n):
        vid = int(ids[i])
        if vid not in results:
            continue
        r = results[vid]
        reason, when = _loss_of(frame, r, (t + 1) * dt)
        if reason is not None:  # keep the track up to the loss only
            r = _until(r, when)
        out.flown.add(i, r, t)
        if reason is None:
            cx, cy, co, e1, n1, _ = flown_state(
                frame, r, (int(scheduled.x[i]), int(scheduled.y[i]), int(scheduled.o[i]))
            )
            out.x[i], out.y[i], out.o[i], out.east[i], out.north[i] = cx, cy, co, e1, n1
        else:
            out.alive[i] = False
            f = r.flown
            out.flown.lost[vid] = LossRecord(vid, t + 1, when, reason, float(f["east"][-1]),
                                             float(f["north"][-1]), float(f["up"][-1]),
                                             r.lost_detail)
    return out


def flown_state(
    frame: GridFrame, result: StepResult, scheduled: tuple[int, int, int]
) -> tuple[int, int, int, float, float, float]:
    """Cell, heading and position (m) of a vehicle at the end of its flown step.

    The cell is the one under the last flown sample (the scan instant). The heading is the
    cellular one, the direction of the last move. On plan (the flown cell is the scheduled
    ``(x, y, o)``'s cell) the flown cell step is the scheduled move, so it is the scheduled
    heading. Off plan it is the aircraft's ground course at the scan instant (over its last
    second of flight) snapped to the nearest of 8, so the re-planned moves start the way the
    aircraft is really going.
    """
    f = result.flown
    e1, n1, u1 = float(f["east"][-1]), float(f["north"][-1]), float(f["up"][-1])
    cx, cy = (int(c) for c in frame.cell_of(e1, n1))
    if (cx, cy) == scheduled[:2]:
        return cx, cy, scheduled[2], e1, n1, u1
    back = np.flatnonzero(f["t"] <= f["t"][-1] - 1.0)
    k = int(back[-1]) if back.size else 0
    de, dn = e1 - float(f["east"][k]), n1 - float(f["north"][k])
    o = int(frame.heading_of_course(track_heading(de, dn))) if math.hypot(de, dn) > 1.0 else int(
        frame.heading_of_course(f["heading"][-1]))
    return cx, cy, o, e1, n1, u1


def _left_area(frame: GridFrame, f: dict[str, NDArray[np.float64]]) -> float | None:
    """Time (s) of the first flown sample outside area-plus-margin (or non-finite), or None."""
    out = ~frame.in_flyable(f["east"], f["north"])
    if not out.any():
        return None
    return float(f["t"][int(np.flatnonzero(out)[0])])


def _until(r: StepResult, t_loss: float) -> StepResult:
    """``r`` with its flown samples cut after ``t_loss`` (s); at least one sample is kept."""
    keep = r.flown["t"] <= t_loss + 1e-9
    keep[0] = True
    return dataclasses.replace(r, flown={k: v[keep] for k, v in r.flown.items()})


def _loss_of(frame: GridFrame, r: StepResult, t_end: float) -> tuple[str | None, float]:
    """Why (and when, s) a vehicle was lost in its step, or ``(None, t_end)``."""
    if r.lost is not None:
        return r.lost[0], r.lost[1]
    f = r.flown
    if not all(np.all(np.isfinite(f[k])) for k in ("east", "north", "up")):
        return "nan", float(f["t"][-1])
    left = _left_area(frame, f)
    if left is not None:
        return "left area-plus-margin", left
    if f["t"].size == 0 or f["t"][-1] < t_end - 0.5:
        return "stopped early", float(f["t"][-1]) if f["t"].size else t_end
    return None, t_end


def scan_shares(
    z: NDArray[np.float64], looked: NDArray[np.bool_], eta: float
) -> NDArray[np.float64]:
    """Each vehicle's share of the uncertainty its looks removed, ``(n,)``.

    Eq. 7 with the true occupancy, summed over the cells a vehicle looked at: a cell seen by
    ``m`` vehicles loses ``z (1 - eta**m)``, split evenly among them, so the shares sum to
    ``Z(t) - Z(t+1)``. ``z``: (lx, ly) the map before the scans; ``looked``: from
    :func:`scan_looks`.
    """
    m = looked.sum(axis=0, dtype=np.int64)
    removed = z * (1.0 - np.power(eta, m)) / np.maximum(m, 1)
    return np.asarray((looked * removed[None]).sum(axis=(1, 2)), dtype=np.float64)
