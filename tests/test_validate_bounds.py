"""validate --fly bounds the mission: its manoeuvres are the planner's, its figures no better."""

from pathlib import Path

import numpy as np
import pytest

from bridge.config.scenario import load_scenario
from bridge.loop.manoeuvres import edge_area, edge_routes, open_area, open_routes, start_routes
from bridge.loop.remedies import used_up, with_settings
from bridge.loop.validate import FlyCheck, manoeuvres
from bridge.studies.bounds import FIGURES, bound_rows, bounded_shares
from bridge.studies.experiment import run_experiment
from planner.headings import DELTAS
from planner.viability import Area

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "scenarios/experiments/flyability-smoke.toml"


@pytest.mark.parametrize("area", [Area(6, 5, 1), Area(4, 3, 2), Area(20, 9, 1)])
def test_every_route_is_a_sequence_of_allowed_planner_moves(area: Area) -> None:
    rng = np.random.default_rng(0)
    edge = edge_area(area)
    starts = (np.array([0, area.lx - 1]), np.array([0, 0]), np.array([0, 0]))
    routes = ([(r, area) for r in start_routes(area, starts)]
              + [(r, edge) for r in edge_routes(edge, 3, rng)]
              + [(r, open_area(1)) for r in open_routes(open_area(1))])
    assert {r.family for r, _ in routes} == {"start", "edge", "reversal", "walk", "open"}
    for route, where in routes:
        assert where.is_viable(route.x, route.y, route.o).all(), route.name
        step = np.stack([np.diff(route.x), np.diff(route.y)], 1)
        assert (step == DELTAS[route.o[1:]]).all(), route.name  # move in the new heading
        turn = (np.diff(route.o) + 4) % 8 - 4
        assert (np.abs(turn) <= 1).all(), route.name  # at most 45 degrees per move
    edges = [r for r, _ in routes if r.family == "edge"]
    assert any((r.x < 0).any() or (r.y < 0).any() for r in edges)  # margin cells are flown


def test_manoeuvres_reach_every_corner_of_the_margin() -> None:
    scenario = load_scenario(ROOT / "scenarios/flyability-base.toml")
    area = scenario.grid
    cells = {(int(x), int(y)) for r, _ in manoeuvres(scenario) for x, y in zip(r.x, r.y,
                                                                                strict=True)}
    m = area.margin
    for cx in (-m, area.lx + m - 1):
        for cy in (-m, area.ly + m - 1):
            near = {(cx + dx, cy + dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)}
            assert cells & near, (cx, cy)


def _check(**figures: float) -> FlyCheck:
    base = dict(model="c172x", steps=10, max_bank_deg=30.0, bank_limit_deg=45.0,
                max_load_factor=1.3, load_factor_limit=3.8, max_turn_rate_deg_s=10.0,
                turn_rate_limit_deg_s=26.0, min_airspeed_margin_mps=8.0, stall_mps=21.5,
                cross_track_p95_m=5.0, cross_track_max_m=6.0, visits_flown=1.0, in_box=1.0,
                fallbacks=0, lost=None, worst={}, routes=())
    base.update(figures)
    return FlyCheck(**base)  # type: ignore[arg-type]


def test_used_up_names_each_margin_at_its_threshold() -> None:
    assert used_up(_check(), box_m=90.0) == []
    assert used_up(_check(max_bank_deg=43.5), 90.0) == ["bank"]
    assert used_up(_check(min_airspeed_margin_mps=2.0), 90.0) == ["airspeed"]  # < 0.1 v_min
    assert used_up(_check(cross_track_p95_m=46.0), 90.0) == ["cross_track"]
    assert used_up(_check(visits_flown=0.99), 90.0) == ["visits"]


def test_with_settings_revalidates_the_changed_scenario() -> None:
    scenario = load_scenario(ROOT / "scenarios/flyability-base.toml")
    changed = with_settings(scenario, {"flight.cell_size_m": 330.0, "area.margin": 2})
    assert changed.flight is not None and changed.flight.cell_size_m == 330.0
    assert changed.area.margin == 2 and changed.grid.margin == 2


@pytest.fixture(scope="module")
def smoke_runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Fly the flyability smoke experiment (two c172x, 3 steps, 4 points)."""
    out = tmp_path_factory.mktemp("bounds") / "smoke"
    run_experiment(SMOKE, out=out, progress_bar=False, workers=1)
    return out


def test_validate_bounds_the_smoke_missions(smoke_runs: Path) -> None:
    rows = bound_rows(SMOKE, smoke_runs)
    assert len(rows) == 2  # the 150 m points are refused before they fly
    for row in rows:
        assert row["validate:max_bank_deg"] >= row["flown:max_bank_deg"]
        assert row["validate:worst_p95"] >= row["flown:worst_p95"]
        # the slowest moment is the start transient (wind switched on after the trim), which
        # the start routes reproduce to about 1e-5 m/s, the look-ahead cells aside
        assert row["near:min_airspeed_margin_mps"]
    assert bounded_shares(rows, "near") == dict.fromkeys([*FIGURES, "all"], 1.0)
