"""validate --fly bounds the mission: its manoeuvres are the planner's, its figures no better."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from bridge.cli.main import main
from bridge.config.scenario import load_scenario
from bridge.studies.experiment import run_experiment
from bridge.studies.validate_bounds import FIGURES, bound_rows, bounded_shares
from bridge.validation.flown_routes import FlyCheck, fly_check, manoeuvres
from bridge.validation.manoeuvres import (
    approach_routes,
    edge_area,
    edge_routes,
    open_area,
    open_routes,
    start_routes,
)
from bridge.validation.mined_routes import (
    LEAD,
    WINDOW,
    downwind_headings,
    mined_routes,
    search_seeds,
    severity,
)
from bridge.validation.remedies import remedies, used_up, with_settings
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
              + [(r, edge) for r in approach_routes(edge)]
              + [(r, open_area(1)) for r in open_routes(open_area(1))])
    assert {r.family for r, _ in routes} == {"start", "edge", "reversal", "walk", "open",
                                             "approach"}
    for route, where in routes:
        assert where.is_viable(route.x, route.y, route.o).all(), route.name
        step = np.stack([np.diff(route.x), np.diff(route.y)], 1)
        assert (step == DELTAS[route.o[1:]]).all(), route.name  # move in the new heading
        turn = (np.diff(route.o) + 4) % 8 - 4
        assert (np.abs(turn) <= 1).all(), route.name  # at most 45 degrees per move
    edges = [r for r, _ in routes if r.family == "edge"]
    assert any((r.x < 0).any() or (r.y < 0).any() for r in edges)  # margin cells are flown


def _is_route(area: Area, route: object) -> bool:
    """Whether ``route`` stays viable and moves one cell in its new heading, <= 45 deg a move."""
    x, y, o = route.x, route.y, route.o  # type: ignore[attr-defined]
    step = np.stack([np.diff(x), np.diff(y)], 1)
    turn = (np.diff(o) + 4) % 8 - 4
    return bool(area.is_viable(x, y, o).all() and (step == DELTAS[o[1:]]).all()
                and (np.abs(turn) <= 1).all())


def test_approach_routes_reverse_right_after_the_straight_cells() -> None:
    area = Area(8, 8, 1)
    routes = approach_routes(area)
    assert {r.name.rsplit("-", 1)[1] for r in routes} == {f"{t}{j}" for t in ("left", "right")
                                                          for j in (0, 1, 2)}
    for r in routes:
        turn = (np.diff(r.o) + 4) % 8 - 4
        j = int(r.name[-1])
        first = int(np.flatnonzero(turn)[0])  # the turn off the diagonal run
        assert r.o[0] % 2 == 1 and (turn[:first] == 0).all()
        assert (turn[first + 1 : first + 1 + j] == 0).all(), r.name  # j straight cells
        reversal = turn[first + 1 + j : first + 1 + j + 6]
        assert reversal[0] != 0, r.name  # the reversal begins at once
        sense = int(reversal[0])
        assert (reversal == sense).sum() >= 4 or (r.x < 0).any() or (r.y < 0).any(), r.name
        # the diagonal run is the longest allowed: from one diagonal cell further on, the
        # turn and the j straight cells would not all be allowed moves
        x, y, o = (int(v[first]) for v in (r.x, r.y, r.o))
        assert not _moves_allowed(area, (x, y, o), [1, 1 + int(turn[first])] + [1] * j), r.name


def _moves_allowed(area: Area, state: tuple[int, int, int], moves: list[int]) -> bool:
    """Whether move indices ``moves`` (0 l, 1 f, 2 r) from ``state`` are all allowed."""
    x, y, o = state
    for u in moves:
        if not area.allowed_moves(np.array([x]), np.array([y]), np.array([o]))[0, u]:
            return False
        o = (o + u - 1) % 8
        x, y = x + int(DELTAS[o][0]), y + int(DELTAS[o][1])
    return True


def test_mined_routes_are_the_planners_own_moves_from_other_seeds() -> None:
    scenario = load_scenario(ROOT / "scenarios/flight-wind.toml")
    routes = mined_routes(scenario)
    assert [r.name for r in routes] == [r.name for r in mined_routes(scenario)]
    assert scenario.seed not in search_seeds(scenario.seed)
    assert len(set(search_seeds(scenario.seed))) == len(search_seeds(scenario.seed))
    starts = [r for r in routes if r.name.startswith("mined-start")]
    windows = [r for r in routes if not r.name.startswith("mined-start")]
    assert len(windows) == 24 and starts
    x0, y0, o0 = scenario.start_states
    for r in routes:
        assert r.family == "mined" and r.steps == LEAD + WINDOW
        assert _is_route(scenario.grid, r), r.name
    for r in starts:  # flown from the vehicle's own start state, in its own layer
        assert (r.x[0], r.y[0], r.o[0]) == (x0[r.layer], y0[r.layer], o0[r.layer])
    down = downwind_headings(scenario)
    assert down is not None and down.sum() == 3  # within 67.5 deg of the wind's course
    scores = [severity(scenario.grid, np.stack([r.x, r.y, r.o], 1)[LEAD:], down)
              for r in windows]
    assert scores == sorted(scores, reverse=True)  # the most severe windows, in order


def test_severity_counts_turns_reversals_switches_and_margin_cells() -> None:
    area = Area(4, 4, 1)
    straight = np.array([[0, 1, 2], [1, 1, 2], [2, 1, 2]])  # east, no turn, inside
    assert severity(area, straight) == 0.0
    #   x  y  o: a right turn (2 -> 3, straight to diagonal), then a left (3 -> 2): one
    #   reversal of the turn sense, two switches; the last cell lies in the margin
    zigzag = np.array([[2, 1, 2], [3, 0, 3], [4, 0, 2]])
    assert severity(area, zigzag) == 2 + 2 * 1 + 2 + 1
    east = np.zeros(8, dtype=bool)
    east[2] = True  # the turn into heading 2 (east) is flown downwind: one more
    assert severity(area, zigzag, east) == 2 + 2 * 1 + 2 + 1 + 1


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
    assert used_up(_check(max_bank_deg=44.9), 90.0) == []  # the cap plus overshoot: held
    assert used_up(_check(max_bank_deg=45.2), 90.0) == ["bank"]  # beyond the usable bank
    assert used_up(_check(min_airspeed_margin_mps=2.0), 90.0) == ["airspeed"]  # < 0.1 v_min
    assert used_up(_check(cross_track_p95_m=46.0), 90.0) == ["cross_track"]
    assert used_up(_check(visits_flown=0.99), 90.0) == ["visits"]
    # layers 30 m apart, 30 m to keep: one aircraft 0.5 m up and one 0.5 m down breach it
    assert used_up(_check(max_altitude_error_m=0.5), 90.0, (30.0, 30.0)) == ["separation"]
    assert used_up(_check(max_altitude_error_m=0.5), 90.0, (31.0, 30.0)) == []
    assert used_up(_check(max_altitude_error_m=9.0), 90.0) == []  # one layer: nothing to keep
    assert used_up(_check(lost="edge-h0-right: stall at 20.1 s"), 90.0) == ["lost"]


QUICKSTART = ROOT / "scenarios/quickstart.toml"


def test_a_model_the_autopilot_cannot_keep_level_is_told_to_change_model(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """MD11 (untested, generic gains) passes the geometric checks, then stalls in level flight."""
    text = QUICKSTART.read_text(encoding="utf-8").replace('aircraft = "c172x"', 'aircraft = "MD11"')
    text = text.replace("cell_size_m = 300.0", "cell_size_m = 3620.0").replace("steps = 140",
                                                                               "steps = 8")
    path = tmp_path / "md11.toml"
    path.write_text(text, encoding="utf-8")
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert "note: MD11 is not among the models tuned and tested in flight" in out
    assert main(["validate", "--fly", str(path)]) == 1
    out = capsys.readouterr().out
    lost = re.search(r"lost on (\d+) of (\d+) routes \(stall\)", out)
    assert lost is not None and lost.group(1) == lost.group(2), out
    assert "margin used up: flight.aircraft = MD11: fly another model (MD11 was lost flying " \
           "straight and level" in out
    assert "flight.airspeed_mps" not in out and "flight.cell_size_m" not in out.split("flown:")[1]
    assert out.rstrip().endswith("verdict: NOT flyable as configured")
    # and the mission says so too, with the loss check's figures
    assert main(["run", str(path), "--quiet", "--no-plots", "--out", str(tmp_path / "run")]) == 0
    summary = json.loads((tmp_path / "run" / "summary.json").read_text(encoding="utf-8"))
    assert summary["status"] == "all-lost"
    for loss in summary["flight"]["lost"]:
        assert loss["reason"] == "stall" and re.match(
            r"alpha [\d.]+ deg \(limit [\d.]+\), airspeed [\d.]+ m/s \(limit [\d.]+\) for "
            r"1\.0 s", loss["detail"]), loss


def test_spacing_remedy_keeps_adjacent_layers_apart_at_the_worst_error() -> None:
    scenario = load_scenario(ROOT / "scenarios/flyability-base.toml")
    check = _check(max_altitude_error_m=4.3, worst={"max_altitude_error_m": "edge-h1-left"})
    fixes = remedies(scenario, None, [check])  # type: ignore[arg-type]
    assert [(f.setting, f.current, f.suggested) for f in fixes] == [
        ("flight.layer_spacing_m", 30.0, 39.0)]  # ceil(30 + 2 * 4.3)
    assert "edge-h1-left" in fixes[0].why and "21.4 m apart" in fixes[0].why


def test_with_settings_revalidates_the_changed_scenario() -> None:
    scenario = load_scenario(ROOT / "scenarios/flyability-base.toml")
    changed = with_settings(scenario, {"flight.cell_size_m": 330.0, "area.margin": 2})
    assert changed.flight is not None and changed.flight.cell_size_m == 330.0
    assert changed.area.margin == 2 and changed.grid.margin == 2


@pytest.fixture(scope="module")
def smoke_runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """Fly the flyability smoke experiment in its 4 m/s wind (two c172x, 3 steps, 2 points).

    The still-air points are left to ``benchmarks/validate_bounds.py``: each point validated
    costs about 40 s of flying, and the windy one has the start transient the bound must hold.
    """
    folder = tmp_path_factory.mktemp("bounds")
    text = SMOKE.read_text(encoding="utf-8")
    windy = text.replace('"flight.wind.speed_mps" = [0.0, 4.0]', '"flight.wind.speed_mps" = [4.0]')
    base = SMOKE.parent.parent / "flyability-base.toml"
    windy = windy.replace('"../flyability-base.toml"', f'"{base}"')
    assert windy.count("[4.0]") == 1 and "../" not in windy
    experiment = folder / "flyability-smoke-windy.toml"
    experiment.write_text(windy, encoding="utf-8")
    run_experiment(experiment, out=folder / "smoke", workers=1)
    return experiment, folder / "smoke"


def test_validate_bounds_the_smoke_missions(smoke_runs: tuple[Path, Path]) -> None:
    rows = bound_rows(*smoke_runs)
    assert len(rows) == 1  # the 150 m point is refused before it flies
    for row in rows:
        assert row["validate:max_bank_deg"] >= row["flown:max_bank_deg"]
        assert row["validate:worst_p95"] >= row["flown:worst_p95"]
        # the slowest moment is the start transient (wind switched on after the trim), which
        # the start routes reproduce to about 1e-5 m/s, the look-ahead cells aside
        assert row["near:min_airspeed_margin_mps"]
    assert bounded_shares(rows, "near") == dict.fromkeys([*FIGURES, "all"], 1.0)


def test_whole_missions_at_other_seeds_give_their_flown_summaries(tmp_path: Path) -> None:
    """Each validation mission is the scenario flown at another seed, figures as its summary's."""
    from bridge.loop.preflight import preflight
    from bridge.runners.flown import run_flight
    from bridge.validation.whole_missions import mission_flights, mission_seeds

    scenario = load_scenario(ROOT / "scenarios/flyability-base.toml").with_overrides(steps=3)
    profile = preflight(scenario)
    seeds = mission_seeds(scenario.seed, 2)
    assert scenario.seed not in seeds and len(set(seeds)) == 2
    flights = mission_flights(scenario, profile, 2)["c172x"]
    assert [f.family for f in flights] == ["mission", "mission"]
    assert flights == mission_flights(scenario, profile, 2)["c172x"]  # seeded: the same again
    run = run_flight(scenario.with_overrides(seed=seeds[1]), tmp_path / "run", progress=False,
                     plots=False, recording=False)
    f, summary = flights[1], run.summary["flight"]
    realised = summary["envelope"]["realised"]
    assert f.max_bank_deg == realised["max_bank_deg"]
    assert f.min_airspeed_margin_mps == realised["min_airspeed_margin_mps"]
    assert f.cross_track_p95_m == summary["cross_track_m"]["worst_p95"]
    assert f.steps == summary["scheduled_visits"] and f.visits / f.steps == summary[
        "visit_share_flown"]
    checks = fly_check(scenario, profile, routes=[], extra={"c172x": flights})
    assert checks[0].max_bank_deg == max(x.max_bank_deg for x in flights)
