"""The flown closed loop end to end on tiny scenarios (real JSBSim, CasADi, planner; no mocks)."""

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from bridge.config.scenario import InputError, Scenario, load_scenario
from bridge.loop.closed_loop import fly_search, grid_only_certainty
from bridge.loop.flight_log import _reason_kind
from bridge.loop.flight_record import TRACK_COLUMNS, FlightRecord
from bridge.loop.preflight import preflight
from bridge.outputs.flight_files import FLIGHT_FILES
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


def test_learned_estimator_trains_on_the_grid_then_flies_frozen_as_its_grid_twin(
    tmp_path: Path, tiny: Callable[..., Scenario]
) -> None:
    """With [learning] a flown run is the protocol's evaluation phase, as in every runner.

    The networks are trained on the grid first (they leave their seeded start), then fly
    frozen; with every visit flown the flight makes the grid twin's decisions, for
    ``steps`` (= ``learning.n_eval``) steps.
    """
    sc = tiny(tmp_path, steps=12, count=3)
    data = sc.model_dump()
    data["strategy"] = {"kind": "cooperative", "estimator": "learned"}
    data["steps"] = 10
    data["learning"] = {"mode": "dl", "hidden": 3, "n_train": 15, "lm": {"window": 8,
                                                                         "iterations": 2}}
    import torch

    from bridge.build import build_search
    from bridge.config.scenario import scenario_from_dict
    from planner.learning import LearnedEstimator

    learned = scenario_from_dict(data)
    parts = build_search(learned)
    start = parts.estimator
    assert isinstance(start, LearnedEstimator)
    weights0 = start.nets.params.clone()
    assert len(parts.train()) == 16 and not start.learning  # trained (steps 0..15), then frozen
    trained = start.nets.params.clone()
    assert not torch.equal(trained, weights0)  # it learned in the training phase
    rec = fly_search(learned, parts=parts)
    assert rec.steps == 10 and rec.visit_share == 1.0 and not rec.replans.any()
    assert torch.equal(start.nets.params, trained)  # and not while flying
    np.testing.assert_allclose(rec.certainty, grid_only_certainty(learned), atol=1e-12)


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


@pytest.mark.parametrize("step", [1, 2, 4])
def test_scheduled_loss_takes_effect_at_the_same_step_as_on_the_grid(
    tmp_path: Path, step: int, tiny: Callable[..., Scenario]
) -> None:
    """A loss at step s removes the vehicle before the step reaching s, flown as on the grid.

    At the first, a middle and the last step: the flown team's alive flags and certainty
    equal the grid run's, and the loss is recorded at step s, at the start of that step.
    """
    from bridge.build import build_search
    from bridge.config.scenario import scenario_from_dict
    from planner.simulation import run_search

    data = tiny(tmp_path, steps=4, count=2, extra="").model_dump()
    data["losses"] = [{"vehicle": 1, "step": step}]
    sc = scenario_from_dict(data)
    rec = fly_search(sc)
    parts = build_search(sc)
    grid = list(run_search(parts.team, parts.z_prior, parts.strategy, parts.params, parts.rng,
                           parts.steps, losses=parts.losses))
    assert [(x.vehicle_id, x.step, x.reason) for x in rec.losses] == [(1, step, "scheduled loss")]
    assert rec.losses[0].time_s == pytest.approx((step - 1) * rec.dt_step_s)
    np.testing.assert_array_equal(rec.alive, np.stack([r.state.alive for r in grid]))
    assert not rec.alive[step:, 1].any() and rec.alive[:step, 1].all()
    np.testing.assert_allclose(rec.certainty, [r.certainty for r in grid], atol=1e-12)


@pytest.mark.parametrize(
    ("extra", "field", "accepted"),
    [
        ("cell_size_m = 100", "flight.cell_size_m", "smallest cell in which c172x"),
        ('aircraft = "c999"', "flight.aircraft", "c172x"),
        ('aircraft = ["c172x", "c172x"]', "flight.aircraft", "list of 3 names"),
        ("airspeed_mps = 60.0", "flight.airspeed_mps", "a speed in [25.84, 46.15] m/s"),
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
    with pytest.raises(InputError) as err:  # refused when read, or else before flight
        preflight(load_scenario(path))
    assert field in str(err.value) and accepted in str(err.value), str(err.value)


def test_dt_and_airspeed_are_derived_and_inside_the_envelope(
    tmp_path: Path, tiny: Callable[..., Scenario]
) -> None:
    profile = preflight(tiny(tmp_path))
    lo, hi = profile.speed_band
    v = profile.airspeed_mps
    assert lo < v and math.sqrt(2.0) * v < hi
    centred = (lo + hi) / (1.0 + math.sqrt(2.0))  # diagonal as far below hi as V above lo
    assert v <= centred
    # ... capped so a straight->diagonal switch lags at most one box half-width (0.6 * 150 m)
    assert v == pytest.approx(min(centred, math.sqrt(2.0 * 1.0 * 90.0) / (math.sqrt(2.0) - 1)))
    assert profile.dt_step_s == pytest.approx(300.0 / v)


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
    tmp_path: Path, tiny: Callable[..., Scenario]
) -> None:
    from bridge.build import build_team
    from bridge.loop.setup import flight_setup, vehicle_setups
    from flight.fleet import Fleet

    sc = tiny(tmp_path, steps=1, count=3)
    fleet = Fleet(vehicle_setups(flight_setup(sc), build_team(sc)), workers=2)
    try:
        assert fleet.shares == (1, 2)  # 3 on 2: here 1, the worker 2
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


def test_flown_run_senses_targets_from_flown_scans_as_its_grid_twin(
    tmp_path: Path, tiny: Callable[..., Scenario]
) -> None:
    """``[targets]`` in a flown run: detected from the flown scans, written as on the grid.

    With every visit flown the flown scans are the grid's, so the targets' table and the
    summary's targets section equal the grid run's, draw for draw.
    """
    from bridge.runners.grid import run_grid

    sc = tiny(tmp_path, steps=10, count=2,
                   extra="[targets]\ncells = [[1, 1], [3, 2]]\np_detect = 0.9\n")
    flown = run_flight(sc, tmp_path / "flown", progress=False, plots=False, recording=False)
    assert flown.record.visit_share == 1.0
    grid_sc = sc.model_copy(update={"flight": None})
    grid = run_grid(grid_sc, tmp_path / "grid", progress=False, plots=False)
    assert flown.summary["targets"] == grid.summary["targets"]
    assert flown.summary["targets"]["count"] == 2
    for name in ("targets.csv",):
        assert (tmp_path / "flown" / name).read_text() == (tmp_path / "grid" / name).read_text()
    np.testing.assert_array_equal(np.load(tmp_path / "flown" / "final_belief.npy"),
                                  np.load(tmp_path / "grid" / "final_belief.npy"))


def test_summary_reports_separation_and_scheduled_cells(
    flown_run: tuple[Path, dict[str, Any], FlightRecord],
    read_tracks: Callable[[Path], dict[str, NDArray[Any]]],
) -> None:
    out, _, rec = flown_run
    sep = json.loads((out / "summary.json").read_text())["flight"]["separation"]
    assert sep["min_separation_m"] == 30.0 and set(sep["pairs"]) == {"0-1", "0-2", "1-2"}
    t = read_tracks(out / FLIGHT_FILES["flown"])
    pos = {v: np.stack([t[k][t["vehicle_id"] == v] for k in ("east", "north", "up")], 1)
           for v in range(3)}
    d01 = np.linalg.norm(pos[0] - pos[1], axis=1)
    assert sep["pairs"]["0-1"]["min_3d_m"] == pytest.approx(d01.min(), abs=1e-3)
    assert sep["min_3d_m"] == min(p["min_3d_m"] for p in sep["pairs"].values())
    assert sep["min_3d_m"] >= 25.0  # adjacent layers 30 m apart
    rows = np.loadtxt(out / FLIGHT_FILES["scheduled"], delimiter=",", skiprows=1, dtype=np.int64)
    header = (out / FLIGHT_FILES["scheduled"]).read_text().splitlines()[0].split(",")
    col = {name: rows[:, header.index(name)] for name in header}
    assert rows.shape[0] == 10 * 3
    np.testing.assert_array_equal(col["x"].reshape(10, 3), rec.scheduled_x[1:])
    np.testing.assert_array_equal(col["flown_y"].reshape(10, 3), rec.flown_y[1:])
    np.testing.assert_array_equal(col["visit_flown"].reshape(10, 3), rec.visit_flown)


def test_vehicles_keep_one_colour_across_plots(
    flown_run: tuple[Path, dict[str, Any], FlightRecord],
) -> None:
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_rgb
    from matplotlib.legend import Legend

    from bridge.views.palette import vehicle_colours
    from bridge.views.plots import paths_figure
    from bridge.views.plots3d import tracks_3d_figure

    out, _, rec = flown_run
    want = {f"{v} (c172x)": tuple(vehicle_colours(3)[v] / 255.0) for v in range(3)}

    def legend_colours(legends: list[Legend]) -> dict[str, tuple[float, ...]]:
        return {t.get_text(): to_rgb(h.get_color()) for lg in legends
                for t, h in zip(lg.get_texts(), lg.legend_handles, strict=True)
                if t.get_text() in want}

    paths = paths_figure(out)
    fig3d = tracks_3d_figure(rec)
    try:
        in_paths = legend_colours(paths.legends)
        ax = fig3d.axes[0]
        in_3d = legend_colours([c for c in ax.get_children() if isinstance(c, Legend)])
    finally:
        plt.close(fig3d)
    for found in (in_paths, in_3d):
        assert set(found) == set(want)
        assert all(np.allclose(found[k], want[k]) for k in want), (found, want)
