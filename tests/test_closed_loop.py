"""The flown closed loop end to end on tiny scenarios (real JSBSim, CasADi, planner; no mocks)."""

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from bridge.config.scenario import Scenario, ScenarioError, load_scenario
from bridge.loop.closed_loop import fly_search, grid_only_certainty
from bridge.loop.flight_log import _reason_kind
from bridge.outputs.flight_records import FLIGHT_FILES, TRACK_COLUMNS, FlightRecord
from bridge.runners.flown import run_flight


@pytest.fixture(scope="session")
def tiny(tiny_flight_toml: Callable[..., str]) -> Callable[..., Scenario]:
    """Load this module's flown search (conftest's, seed 3) written into folder ``tmp``."""

    def make(
        tmp: Path, steps: int = 10, count: int = 3, extra: str = "", lx: int = 5, ly: int = 4
    ) -> Scenario:
        path = tmp / "tiny.toml"
        text = tiny_flight_toml("tiny", steps, ly, extra, seed=3, count=count, lx=lx)
        path.write_text(text, encoding="utf-8")
        return load_scenario(path)

    return make


@pytest.fixture(scope="module")
def flown_run(
    tmp_path_factory: pytest.TempPathFactory, tiny: Callable[..., Scenario],
) -> tuple[Path, dict[str, Any], FlightRecord]:
    tmp = tmp_path_factory.mktemp("flown")
    result = run_flight(tiny(tmp), tmp / "run", progress=False)
    return result.out, result.summary, result.record


def test_flies_and_writes_every_output(
    flown_run: tuple[Path, dict[str, Any], FlightRecord],
    read_tracks: Callable[[Path], dict[str, NDArray[Any]]],
) -> None:
    out, _, rec = flown_run
    for name in ("metrics.csv", "paths.csv", "summary.json", "final_map.npy",
                 "scenario.resolved.json", *FLIGHT_FILES.values()):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    written = json.loads((out / "summary.json").read_text())
    f = written["flight"]
    assert written["steps_run"] == 10 and f["scheduled_visits"] == 30
    assert 0.9 <= f["visit_share_flown"] <= 1.0 and 0.0 <= f["visit_share_in_box"] <= 1.0
    env = f["envelope"]
    assert 5.0 < env["realised"]["max_bank_deg"] <= env["limits"]["bank_deg"] * 1.05
    assert 1.0 <= env["realised"]["max_load_factor"] < env["limits"]["load_factor"]
    assert env["realised"]["min_airspeed_margin_mps"] > 0.0
    assert 0.0 <= f["cross_track_m"]["worst_p95"] < 50.0
    assert f["lost"] == [] and f["fallbacks"]["solves"] == 30
    for kind in ("planned", "flown"):
        t = read_tracks(out / FLIGHT_FILES[kind])
        assert tuple(t) == TRACK_COLUMNS
        assert set(t["vehicle_id"].tolist()) == {0, 1, 2}
        assert np.all(np.abs(t["lat"] - 47.3977) < 0.05) and np.all(np.abs(t["lon"] - 8.5456) < 0.1)
        cx, cy = rec.frame.cell_of(t["east"], t["north"])
        np.testing.assert_array_equal(cx, t["cell_x"])
        np.testing.assert_array_equal(cy, t["cell_y"])
        assert t["time"].max() == pytest.approx(10 * rec.dt_step_s, abs=0.1)
        assert np.all((t["up"] > 250.0) & (t["up"] < 420.0))
    # every step flown once per vehicle, ~dt apart
    assert rec.z.shape == (11, 5, 4) and np.all(np.diff(rec.z, axis=0) <= 0.0)
    assert np.all((rec.z >= 0.0) & (rec.z <= 1.0))


def _scanned_where_flown(rec: FlightRecord) -> None:
    """Check the map dropped exactly in the searched cells under live aircraft at scan instants."""
    area = rec.frame.area
    for t in range(1, rec.steps + 1):
        live = rec.alive[t]
        x, y = rec.flown_x[t][live], rec.flown_y[t][live]
        inside = area.inside(x, y)
        expect = np.zeros((area.lx, area.ly), dtype=bool)
        expect[x[inside], y[inside]] = True
        np.testing.assert_array_equal(rec.z[t] < rec.z[t - 1], expect, err_msg=f"step {t}")


def test_map_changes_only_where_aircraft_flew(
    flown_run: tuple[Path, dict[str, Any], FlightRecord],
) -> None:
    _scanned_where_flown(flown_run[2])


def test_sabotaged_aircraft_does_not_scan_its_planned_cells(
    tmp_path: Path, tiny: Callable[..., Scenario],
) -> None:
    # Vehicle 0's guidance fails at step 2: it holds its heading and ignores its waypoints.
    sc = tiny(tmp_path, steps=8, lx=7, ly=6,
              extra='[[flight.failures]]\nvehicle = 0\nstep = 2\nkind = "guidance"\n')
    rec = fly_search(sc)
    _scanned_where_flown(rec)
    area = rec.frame.area
    missed = 0
    for t in range(3, rec.steps + 1):
        if not rec.alive[t - 1, 0]:
            break
        sx, sy = rec.scheduled_x[t, 0], rec.scheduled_y[t, 0]
        flown_by_any = any(
            rec.alive[t, j] and (rec.flown_x[t, j], rec.flown_y[t, j]) == (sx, sy)
            for j in range(3)
        )
        if area.inside(sx, sy) and not flown_by_any:
            missed += 1
            assert rec.z[t, sx, sy] == rec.z[t - 1, sx, sy], f"step {t}: planned cell scanned"
    assert missed >= 1  # the sabotage really took the aircraft off its plan
    assert not rec.visit_flown[2:, 0].all()
    assert rec.visit_flown[:, [1, 2]].mean() > 0.9  # the others keep to theirs


def test_flown_run_is_deterministic(tmp_path: Path, tiny: Callable[..., Scenario]) -> None:
    sc = tiny(tmp_path, steps=5, count=2)
    a, b = fly_search(sc), fly_search(sc)
    np.testing.assert_array_equal(a.z, b.z)
    for k in TRACK_COLUMNS:
        np.testing.assert_array_equal(a.flown[k], b.flown[k], err_msg=k)
        np.testing.assert_array_equal(a.planned[k], b.planned[k], err_msg=k)


def test_flown_run_matches_grid_only_twin_when_every_visit_is_flown(
    flown_run: tuple[Path, dict[str, Any], FlightRecord],
    tmp_path: Path,
    tiny: Callable[..., Scenario],
) -> None:
    rec = flown_run[2]
    assert rec.visit_share == 1.0 and not rec.replans.any()
    grid = grid_only_certainty(tiny(tmp_path))
    np.testing.assert_allclose(rec.certainty, grid, atol=1e-12)


def test_learned_estimator_learns_online_in_a_flown_run_as_on_the_grid(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, tiny: Callable[..., Scenario]
) -> None:
    """Cooperative DL learns online from the cells really flown, as the grid-only twin does.

    Its networks move from their seeded start, and with every visit flown it makes the twin's
    decisions.
    """
    sc = tiny(tmp_path, steps=12, count=3)
    data = sc.model_dump()
    data["strategy"] = {"kind": "cooperative", "estimator": "learned"}
    data["learning"] = {"mode": "dl", "hidden": 3, "lm": {"window": 8, "iterations": 2}}
    import torch

    from bridge.config.scenario import scenario_from_dict
    from planner.learning import LearnedEstimator

    learned = scenario_from_dict(data)
    rec = fly_search(learned)
    assert rec.visit_share == 1.0 and not rec.replans.any()
    np.testing.assert_allclose(rec.certainty, grid_only_certainty(learned), atol=1e-12)
    seen: list[LearnedEstimator] = []
    real = LearnedEstimator.learn

    def counting(self: LearnedEstimator, obs: Any, rng: np.random.Generator) -> None:
        seen.append(self)
        real(self, obs, rng)

    monkeypatch.setattr(LearnedEstimator, "learn", counting)
    fly_search(learned)
    assert len(seen) == learned.steps - 1  # one observation per step once its cells are entered
    from bridge.loop.closed_loop import planner_parts

    start = planner_parts(learned)[3]  # the same seeded initial networks
    assert isinstance(start, LearnedEstimator)
    assert not torch.equal(seen[-1].nets.params, start.nets.params)  # it learned


def test_mid_mission_loss_leaves_the_others_searching(
    tmp_path: Path, tiny: Callable[..., Scenario],
) -> None:
    sc = tiny(tmp_path, steps=9, extra="[[flight.failures]]\nvehicle = 0\nstep = 2\n"
                                       'kind = "guidance"\n')
    rec = fly_search(sc)
    assert [x.vehicle_id for x in rec.losses] == [0]
    loss = rec.losses[0]
    assert loss.reason == "left area-plus-margin" and 2 * rec.dt_step_s < loss.time_s
    after = loss.step
    assert after < rec.steps and not rec.alive[after:, 0].any() and rec.alive[:, 1:].all()
    assert np.all(np.diff(rec.certainty[after:]) > 0.0)  # the rest carry on searching
    flown = rec.flown
    assert flown["time"][flown["vehicle_id"] == 0].max() <= loss.time_s + 1e-6
    # the visit of the step it was lost in was scheduled and missed, and counts so
    assert rec.ordered is not None and rec.ordered[after - 1, 0] and not rec.alive[after, 0]
    assert not rec.visit_flown[after - 1, 0]
    assert rec.scheduled.sum() == rec.alive[1:].sum() + 1
    assert rec.visit_share == pytest.approx(rec.visit_flown[rec.scheduled].mean())


def test_scheduled_loss_is_recorded(tmp_path: Path, tiny: Callable[..., Scenario]) -> None:
    sc = tiny(tmp_path, steps=4, count=2, extra="")
    data = sc.model_dump()
    data["losses"] = [{"vehicle": 1, "step": 2}]
    from bridge.config.scenario import scenario_from_dict

    rec = fly_search(scenario_from_dict(data))
    assert [(x.vehicle_id, x.step, x.reason) for x in rec.losses] == [(1, 2, "scheduled loss")]
    # as in run_search: lost at the start of step 2, so it still scanned its step-2 cell
    assert rec.alive[2, 1] and not rec.alive[3:, 1].any() and rec.alive[:, 0].all()


@pytest.mark.parametrize(
    ("extra", "field", "accepted"),
    [
        ("cell_size_m = 100", "flight.cell_size_m", "smallest cell in which c172x"),
        ('aircraft = "c999"', "flight.aircraft", "c172x"),
        ('aircraft = ["c172x", "c172x"]', "flight.aircraft", "list of 3 names"),
        ("airspeed_mps = 60.0", "flight.airspeed_mps", "a speed in [25.8, 46.2] m/s"),
        ("bank_limit_deg = 70.0", "flight.bank_limit_deg", "at most 45.0 deg"),
        ("colour = 1", "flight.colour", "unknown key"),
        ("[[flight.failures]]\nvehicle = 7\nstep = 2", "flight.failures[0].vehicle", "0..2"),
        ("[flight.wind]\nspeed_mps = 99.0", "flight.wind.speed_mps", "0..40"),
    ],
)
def test_bad_flight_sections_are_refused_naming_the_field(
    tmp_path: Path, extra: str, field: str, accepted: str, tiny_flight_toml: Callable[..., str]
) -> None:
    text = tiny_flight_toml("tiny", 5, 4, seed=3, count=3, lx=5)
    if extra.startswith("cell_size_m"):
        text = text.replace("cell_size_m = 300", extra)
    else:
        text += extra + "\n"
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert field in str(err.value) and accepted in str(err.value), str(err.value)


def test_dt_and_airspeed_are_derived_and_inside_the_envelope(
    tmp_path: Path, tiny: Callable[..., Scenario],
) -> None:
    spec = tiny(tmp_path).flight
    assert spec is not None
    lo, hi = spec.speed_band
    v = spec.nominal_airspeed
    assert lo < v and math.sqrt(2.0) * v < hi
    centred = (lo + hi) / (1.0 + math.sqrt(2.0))  # diagonal as far below hi as V above lo
    assert v <= centred
    # a straight->diagonal switch at 1 m/s^2 falls behind by at most a box half-width (0.6 * 150 m)
    lag_m = ((math.sqrt(2.0) - 1.0) * v) ** 2 / (2.0 * 1.0)
    assert lag_m <= 90.0 + 1e-6
    assert v == pytest.approx(centred) or lag_m == pytest.approx(90.0)  # the fastest such speed
    assert spec.dt_step == pytest.approx(300.0 / v)


def test_cli_validate_and_view(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], tiny_flight_toml: Callable[..., str],
) -> None:
    from bridge.cli.main import main

    good = tmp_path / "good.toml"
    good.write_text(tiny_flight_toml("tiny", 3, 4, seed=3, count=2, lx=4), encoding="utf-8")
    assert main(["validate", str(good)]) == 0
    text = capsys.readouterr().out
    assert "c172x" in text and "smallest flyable cell size for this team: 191 m" in text
    bad = tmp_path / "bad.toml"
    bad.write_text(good.read_text().replace("cell_size_m = 300", "cell_size_m = 150"))
    assert main(["validate", str(bad)]) == 2
    assert "flight.cell_size_m = 150: expected at least 191 m" in capsys.readouterr().err
    run = tmp_path / "run"
    assert main(["run", str(good), "--out", str(run), "--quiet", "--no-plots"]) == 0
    assert (run / "run.rrd").is_file() and (run / "flown_tracks.parquet").is_file()
    assert main(["view", str(run), "--no-spawn"]) == 0
    assert f"rerun {run / 'run.rrd'}" in capsys.readouterr().out
    assert main(["view", str(tmp_path)]) == 2


def test_worker_processes_fly_the_same_run(tmp_path: Path, tiny: Callable[..., Scenario]) -> None:
    sc = tiny(tmp_path, steps=3, count=3)
    a, b = fly_search(sc, workers=1), fly_search(sc, workers=2)
    assert b.timing["workers"] == 2.0
    np.testing.assert_array_equal(a.z, b.z)
    np.testing.assert_array_equal(a.flown["east"], b.flown["east"])
    # every vehicle's solver counters come back, the parent's own share and the worker's
    assert b.fallbacks["solves"] == a.fallbacks["solves"] == 3 * 3


def test_the_calling_process_flies_the_smallest_share(
    tmp_path: Path, tiny: Callable[..., Scenario],
) -> None:
    from bridge.loop.closed_loop import flight_setup, planner_parts, vehicle_setups
    from flight.fleet import Fleet

    sc = tiny(tmp_path, steps=1, count=3)
    fleet = Fleet(vehicle_setups(flight_setup(sc), planner_parts(sc)[0]), workers=2)
    try:
        assert len(fleet._stacks) == 1 and len(fleet._procs) == 1  # 3 on 2: here 1, worker 2
    finally:
        fleet.close()
    assert sorted(fleet.solver_stats()) == [0, 1, 2]


def test_footprint_sensor_scans_every_covered_cell(
    tmp_path: Path, tiny: Callable[..., Scenario],
) -> None:
    sc = tiny(tmp_path, steps=3, count=2, extra="footprint_radius_m = 320.0")
    rec = fly_search(sc)
    fr = rec.frame
    gx, gy = np.meshgrid(np.arange(5), np.arange(4), indexing="ij")
    ce, cn = fr.cell_centre(gx, gy)
    for t in range(1, rec.steps + 1):
        flown = rec.flown
        near = np.zeros((5, 4), dtype=bool)
        for v in (0, 1):  # each aircraft's position at the scan instant t * dt
            sel = np.flatnonzero(flown["vehicle_id"] == v)
            k = sel[np.argmin(np.abs(flown["time"][sel] - t * rec.dt_step_s))]
            near |= np.hypot(ce - flown["east"][k], cn - flown["north"][k]) <= 320.0
        np.testing.assert_array_equal(rec.z[t] < rec.z[t - 1], near, err_msg=f"step {t}")
        assert near.sum() > 2  # more than the cells under the two aircraft


@pytest.mark.parametrize(("reason", "kind"), [
    ("box missed by 3.1 m", "box missed"),
    ("over budget: 12.3 ms", "over budget"),
    ("solver: Maximum_Iterations_Exceeded", "solver: Maximum_Iterations_Exceeded"),
    ("solution outside the envelope", "solution outside the envelope"),
])
def test_fallback_reasons_group_by_kind_not_by_measured_figure(reason: str, kind: str) -> None:
    assert _reason_kind(reason) == kind
