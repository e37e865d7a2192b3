"""Plan adherence: was each scheduled cell visited, inside its box, and who is off plan."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from bridge.frames import GridFrame
from bridge.loop.sensing import SensedStep
from planner.team import TeamState, queued_state
from planner.viability import Area


def plan_adherence(
    frame: GridFrame, scheduled: TeamState, sensed: SensedStep, tolerance_m: float
) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]:
    """Per vehicle: scheduled cell visited, inside its waypoint box, off plan (cell or heading).

    All False for vehicles not alive at the scan instant.
    """
    alive = sensed.alive
    ce, cn = frame.cell_centre(scheduled.x, scheduled.y)
    in_box = alive & (np.maximum(np.abs(sensed.east - ce), np.abs(sensed.north - cn))
                      <= tolerance_m)  # fmt: skip
    visit = alive & (sensed.x == scheduled.x) & (sensed.y == scheduled.y)
    off_plan = alive & ((sensed.x != scheduled.x) | (sensed.y != scheduled.y)
                        | (sensed.o != scheduled.o))  # fmt: skip
    return visit, in_box, off_plan


def straight_first_queue(state: TeamState, area: Area, which: NDArray[np.bool_]) -> TeamState:
    """Re-queue the moves of vehicles ``which`` as the allowed move nearest to straight.

    Used for aircraft re-planned off plan: their queued moves were decided for the cell they
    missed; from where they really are, straight on (their snapped course) is the move they
    can fly best, and the planner decides freely again from the next step.
    """
    out = state.copy()
    order = np.array([1, 0, 2])
    for j in range(out.plan_ahead):
        xj, yj, oj = queued_state(out, j)
        allowed = area.allowed_moves(xj, yj, oj)
        best = order[np.argmax(allowed[:, order], axis=1)]
        out.planned[:, j] = np.where(which, best, out.planned[:, j])
    return out
