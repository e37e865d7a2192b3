"""Checks across sections: what no section can check alone, each with advice on the fix.

Starts against the area, ranges against the run's kind, values against the sensor's threshold.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from bridge.config.area import AreaSpec
from bridge.config.communication import CommunicationSpec
from bridge.config.errors import FieldProblem, show
from bridge.config.flight import FlightSpec
from bridge.config.targets import TargetsSpec
from bridge.config.team import TeamSpec
from planner.communication import CommunicationSettings
from planner.headings import HEADING_NAMES, MOVE_INDEX
from planner.team import make_team
from planner.viability import Area

_Cells = NDArray[np.int64]


def check_interest(area: Area, prior: NDArray[np.float64], C: float) -> None:
    """Refuse keep-outs that leave no cell of interest open (called with keep-outs only)."""
    if not np.any(prior > C):
        raise FieldProblem("area.keep_out", f"{len(area.blocked)} blocked cells",
                           "keep-outs that leave some cell of interest open")


def check_starts(
    area: Area, team: TeamSpec, states: tuple[_Cells, _Cells, _Cells], first_moves: _Cells,
    plan_ahead: int,
) -> None:
    """Every start inside the area and viable, and its first queue of moves viable too."""
    x, y, o = states
    inside = area.inside(x, y)
    viable = area.is_viable(x, y, o)
    first = area.allowed_moves(x, y, o)[:, MOVE_INDEX[team.first_move]]
    where = "team.starts" if team.starts is not None else f"team.layout ({team.layout})"
    for i in range(len(x)):
        state = {"x": int(x[i]), "y": int(y[i]), "heading": HEADING_NAMES[int(o[i])]}
        if not inside[i]:
            raise FieldProblem(
                f"{where}[{i}]",
                state,
                f"a cell with 0 <= x < {area.lx} and 0 <= y < {area.ly} (inside the area)",
            )
        if not viable[i]:
            advice = _start_advice(area, x[i], y[i], layout=team.starts is None)
            raise FieldProblem(f"{where}[{i}]", state, advice)
        if not first[i]:
            raise FieldProblem(
                "team.first_move",
                team.first_move,
                f"a move that keeps vehicle {i} at {show(state)} viable",
            )
    try:  # with q > 1 the first queue is the first move, then straight moves
        make_team(area, x, y, o, first_moves=first_moves, plan_ahead=plan_ahead)
    except ValueError as err:
        raise FieldProblem(
            "team.first_move",
            team.first_move,
            f"a first queue of {plan_ahead} moves (first move, then straight) "
            f"that stays viable: {err}",
        ) from None


def check_prior_values(spec: AreaSpec, C: float) -> None:
    """Every a priori rectangle's value is a start uncertainty in ``[C, 1]``."""
    for i, rect in enumerate(spec.prior):
        if rect.value is not None and not C <= rect.value <= 1:
            raise FieldProblem(
                f"area.prior[{i}].value",
                rect.value,
                f"a start uncertainty in [C, 1] = [{C}, 1]",
            )


def check_targets(targets: TargetsSpec | None, area: Area) -> None:
    """Every target cell lies inside the area."""
    if targets is None:
        return
    for i, (tx, ty) in enumerate(targets.cells):
        if not (0 <= tx < area.lx and 0 <= ty < area.ly):
            raise FieldProblem(
                f"targets.cells[{i}]",
                [tx, ty],
                f"a cell with 0 <= x < {area.lx} and 0 <= y < {area.ly}",
            )


def check_communication(comm: CommunicationSpec | None, area: Area, *, flown: bool) -> None:
    """Refuse a ground station off the map, and ranges in the other run kind's unit."""
    if comm is None:
        return
    st = comm.station
    m = area.margin
    if st is not None and not (-m <= st.x < area.lx + m and -m <= st.y < area.ly + m):
        raise FieldProblem(
            "communication.station", {"x": st.x, "y": st.y},
            f"a cell inside the area plus its margin ({-m} <= x < {area.lx + m}, "
            f"{-m} <= y < {area.ly + m})",
        )
    _check_range_units(comm, flown=flown)


def check_limited(
    settings: CommunicationSettings | None, flight: FlightSpec | None, plan_ahead: int
) -> None:
    """Refuse limited communication where unsupported: a footprint, or plan-ahead."""
    if settings is None or settings.perfect:
        return
    if flight is not None and flight.footprint_radius_m is not None:
        raise FieldProblem(
            "flight.footprint_radius_m", flight.footprint_radius_m,
            "no footprint with limited [communication] (a scan record holds the one cell "
            "under the aircraft)",
        )
    if plan_ahead > 1:
        raise FieldProblem("strategy.plan_ahead", plan_ahead, "1 with limited [communication]")


def _check_range_units(comm: CommunicationSpec, *, flown: bool) -> None:
    """Ranges in metres in flown runs (from flown positions), in cells on the grid."""
    st = comm.station
    pairs = [("communication", comm.range_cells, comm.range_m)]
    if st is not None:
        pairs.append(("communication.station", st.range_cells, st.range_m))
    for where, cells, metres in pairs:
        if not flown and isinstance(metres, int | float):
            raise FieldProblem(f"{where}.range_m", metres,
                               "range_cells in a grid run (range_m needs [flight]: it is "
                               "measured between flown positions)")
        if flown and isinstance(cells, int | float):
            raise FieldProblem(f"{where}.range_cells", cells,
                               "range_m in a flown run (metres between flown positions; "
                               'range_cells only as "unlimited")')


def _viable_advice(area: Area, x: np.int64, y: np.int64) -> str:
    """Say what a start that is not viable needs: another heading here, or another cell."""
    headings = np.arange(8, dtype=np.int64)
    here = area.is_viable(np.full(8, x), np.full(8, y), headings)
    if here.any():
        names = ", ".join(HEADING_NAMES[int(o)] for o in headings[here])
        return (f"a viable state (one that can keep flying inside the area plus a margin of "
                f"{area.margin}); turn the heading towards the area (viable here: {names})")
    if not area.viable.any():
        return (f"an area with room to turn: {area.lx} x {area.ly} cells with a margin of "
                f"{area.margin} hold no state that can keep flying (a 45-degree turn per cell "
                "needs a 3 x 3 block); widen area.lx, area.ly or area.margin")
    return (f"a viable state: no heading can keep flying from this cell inside the area plus "
            f"a margin of {area.margin}; start further inside or widen area.margin")


def _start_advice(area: Area, x: np.int64, y: np.int64, *, layout: bool) -> str:
    """Say what a start that is not viable needs, naming a keep-out within 2 cells of it."""
    m = area.margin
    near = area.blocked_mask[max(0, x + m - 2) : x + m + 3, max(0, y + m - 2) : y + m + 3]
    if not near.any():
        return _viable_advice(area, x, y)
    fix = ("move or shrink area.keep_out (or keep_out_buffer_m), or give team.starts instead of "
           "the layout" if layout else "move or shrink area.keep_out (or keep_out_buffer_m), "
           "or start elsewhere")
    if area.blocked_mask[x + m, y + m]:
        return f"a start in an open cell: ({x}, {y}) is blocked by area.keep_out; {fix}"
    return (f"{_viable_advice(area, x, y)}; area.keep_out blocks {int(near.sum())} cells within 2 "
            f"of ({x}, {y}): {fix}")
