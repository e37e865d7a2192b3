"""The claims look-ahead and its sequential reference: allowed moves, symmetry broken, the bound."""

from __future__ import annotations

import numpy as np
import pytest

from planner.claims import ClaimsStrategy, SequentialStrategy
from planner.decision import build_context
from planner.search_time import scan_bound_steps, scans_to_certainty
from planner.simulation import run_search
from planner.team import make_team
from planner.team_step import SearchParams
from planner.uncertainty import initial_map
from planner.viability import Area

AREA = Area(9, 6, 1)


@pytest.mark.parametrize("cls", [ClaimsStrategy, SequentialStrategy])
def test_moves_are_allowed_and_lost_vehicles_fly_straight(cls: type) -> None:
    team = make_team(AREA, np.array([0, 4, 8, 4]), np.array([0, 0, 0, 0]), np.array([0, 0, 0, 0]))
    team.alive[3] = False
    params = SearchParams(AREA, 0.5, 0.02)
    records = list(run_search(team, initial_map(AREA, 0.02), cls(0.5, 3), params,
                              np.random.default_rng(1), 60))
    for rec in records[1:]:
        ctx, moves = rec.info.ctx, rec.info.moves
        assert np.all(ctx.allowed[ctx.alive, moves[ctx.alive]])
        assert moves[3] == 1
    assert records[-1].certainty > 0.8


@pytest.mark.parametrize("cls", [ClaimsStrategy, SequentialStrategy])
def test_two_vehicles_in_one_state_split(cls: type) -> None:
    team = make_team(AREA, np.array([4, 4]), np.array([2, 2]), np.array([0, 0]))
    z = np.ones((AREA.lx, AREA.ly))
    ctx = build_context(team, z, AREA)
    for seed in range(5):
        moves = cls(0.5, 3).decide(ctx, team, np.random.default_rng(seed))
        assert moves[0] != moves[1]


def test_scan_count_bound_at_the_paper_setting() -> None:
    z0 = np.ones((20, 20))
    live = np.full(301, 15)
    assert [scans_to_certainty(z0, 0.5, p) for p in (0.5, 0.75, 0.9, 0.98)] == [
        400, 800, 1360, 2288]
    assert [scan_bound_steps(z0, 0.5, p, live) for p in (0.5, 0.75, 0.9, 0.98)] == [
        26, 53, 90, 152]
    live[20:] = 10  # five lost at step 20: 15 * 20 + 10 (t - 19) >= 2288
    assert scan_bound_steps(z0, 0.5, 0.98, live) == 218
    assert scan_bound_steps(z0, 0.5, 0.98, live[:100]) is None


def test_scan_count_spends_scans_on_the_largest_z_first() -> None:
    z0 = np.array([[1.0, 0.02, 0.02, 0.02]])  # Z0 = 1.06
    assert scans_to_certainty(z0, 0.5, 0.4) == 1  # 0.5 >= 0.424
    assert scans_to_certainty(z0, 0.5, 0.7) == 2  # 0.5 + 0.25 >= 0.742
    assert scans_to_certainty(z0, 1.0, 0.5) is None
