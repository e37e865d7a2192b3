"""The rerun recording of a flown run (bridge/views/recording.py), read back with rerun's reader.

Also ``uavsearch view``: it checks the recording reads before opening it, and reports a viewer
that fails.
"""

import dataclasses
import sys
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rerun.chunk import RrdReader

from bridge.cli.main import main
from bridge.config.scenario import load_scenario
from bridge.loop.closed_loop import fly_search
from bridge.loop.flight_record import FlightRecord
from bridge.runners.flown import run_recording_id
from bridge.views.plots3d import plot_tracks_3d
from bridge.views.recording import check_recording, write_recording

FAILING_GUIDANCE = """
[[flight.failures]]
vehicle = 1
step = 1
kind = "guidance"
"""


def recording_entities(path: Path) -> list[str]:
    """List the entity paths stored in an ``.rrd`` file (read back with rerun's chunk reader)."""
    return sorted(str(p) for p in RrdReader(path).store().schema().entity_paths())


def recording_rows(path: Path) -> dict[str, tuple[int, tuple[str, ...]]]:
    """Count the logged rows per entity of an ``.rrd`` file, with the timelines they are on."""
    out: dict[str, tuple[int, set[str]]] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        rows, lines = out.get(str(chunk.entity_path), (0, set()))
        out[str(chunk.entity_path)] = (rows + chunk.num_rows, lines | set(chunk.timeline_names))
    return {k: (n, tuple(sorted(t))) for k, (n, t) in sorted(out.items())}


@pytest.fixture(scope="module")
def record(
    tmp_path_factory: pytest.TempPathFactory, tiny_flight_toml: Callable[..., str]
) -> FlightRecord:
    path = tmp_path_factory.mktemp("rec") / "rec.toml"
    path.write_text(tiny_flight_toml("rec", 8, ly=4, flight=FAILING_GUIDANCE), encoding="utf-8")
    return fly_search(load_scenario(path))


def test_recording_holds_the_expected_entities(record: FlightRecord, tmp_path: Path) -> None:
    assert [x.vehicle_id for x in record.losses] == [1]  # vehicle 1 flies off and is lost
    path = write_recording(record, tmp_path / "run.rrd", recording_id="rec-seed5-test")
    entities = set(recording_entities(path))
    expected = {
        "/world/area",
        "/world/map",
        "/world/waypoints",
        "/metrics/certainty",
        "/world/lost/1",
        "/map/area",
        "/map/margin",
    } | {f"/map/vehicles/{v}/{part}" for v in (0, 1) for part in ("aircraft", "flown")} | {
        f"/world/vehicles/{v}/{part}" for v in (0, 1) for part in ("aircraft", "flown", "planned")}
    assert expected <= entities, expected - entities
    rows = recording_rows(path)
    steps = record.steps
    assert rows["/world/map"][0] == steps + 1 and "step" in rows["/world/map"][1]
    assert "flight_time" in rows["/world/map"][1]
    assert rows["/metrics/certainty"][0] == steps + 1
    assert rows["/world/vehicles/0/flown"][0] == steps
    n0 = int(np.count_nonzero(record.flown["vehicle_id"] == 0))
    assert rows["/world/vehicles/0/aircraft"][0] == n0 + 1  # one row per sample, one static
    assert rows["/world/lost/1"][0] == 1


def test_the_map_view_holds_the_area_and_the_flown_tracks_in_lat_lon(
    record: FlightRecord, tmp_path: Path, read_geo: Callable[[Path], dict[str, list[Any]]]
) -> None:
    from shapely.geometry import Polygon

    keep_out = Polygon([(8.546, 47.398), (8.547, 47.398), (8.547, 47.399)])
    path = write_recording(record, tmp_path / "run.rrd", recording_id="rec-seed5-map",
                           keep_outs_ll=(keep_out,))
    geo = read_geo(path)
    frame, a = record.frame, record.frame.area
    (area,) = geo["/map/area"]  # the lx x ly rectangle's corners, from the south-west one
    e, n, _ = frame.to_enu(area[:, 0], area[:, 1], np.full(5, frame.origin_alt_m))
    lx, ly = a.lx * frame.cell_size_m, a.ly * frame.cell_size_m
    want = np.array([[0, 0], [lx, 0], [lx, ly], [0, ly], [0, 0]], dtype=np.float64)
    assert np.allclose(np.column_stack([e, n]), want, rtol=0, atol=0.01)  # within 1 cm
    (margin,) = geo["/map/margin"]
    assert margin[:, 0].min() < area[:, 0].min() and margin[:, 1].max() > area[:, 1].max()
    (zone,) = geo["/map/keep_out/0"]
    assert np.array_equal(zone, np.asarray(keep_out.exterior.coords)[:, ::-1])
    for vid in (int(i) for i in record.ids):
        rows = record.flown["vehicle_id"] == vid
        flown = np.column_stack([record.flown["lat"][rows], record.flown["lon"][rows]])
        (track,) = geo[f"/map/vehicles/{vid}/flown"]
        assert np.array_equal(track[0], flown[0]) and np.array_equal(track[-1], flown[-1])
        assert {tuple(p) for p in track} <= {tuple(p) for p in flown}  # thinned samples
        points = np.concatenate(geo[f"/map/vehicles/{vid}/aircraft"])
        assert np.array_equal(points, flown)  # every sample, on flight_time
    blueprints = RrdReader(path).blueprints()
    assert len(blueprints) == 1  # the default layout: the 3D view and the map side by side
    views = {str(c.entity_path) for c in RrdReader(path).stream(store=blueprints[0]).to_chunks()}
    assert sum(v.startswith("/view/") and v.count("/") == 2 for v in views) == 3, views
    assert check_recording(path) == "rec-seed5-map"


def test_static_3d_png(record: FlightRecord, tmp_path: Path) -> None:
    out = plot_tracks_3d(record, tmp_path / "tracks3d.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000


def test_3d_png_explains_its_colours_and_marks_lost_aircraft(
    record: FlightRecord, tmp_path: Path
) -> None:
    import matplotlib.pyplot as plt
    from matplotlib.legend import Legend

    from bridge.views.plots3d import tracks_3d_figure

    assert [x.vehicle_id for x in record.losses] == [1]
    fig = tracks_3d_figure(record)
    try:
        (bar,) = [a for a in fig.axes if a.get_label() == "<colorbar>"]
        assert bar.get_yscale() == "log"
        assert bar.get_ylim() == pytest.approx((0.02**2, 1.0))
        assert "C = 0.02" in [t.get_text() for t in bar.yaxis.get_minorticklabels()]
        assert "final uncertainty" in bar.get_ylabel()
        ax = fig.axes[0]
        legends = [c for c in ax.get_children() if isinstance(c, Legend)]
        texts = {t.get_text() for lg in legends for t in lg.get_texts()}
        assert {"flown track", "planned (reference)", "aircraft lost (1)"} <= texts, texts
        assert any(t.startswith("1 (c172x), lost at") for t in texts), texts
        assert any(t.get_text().strip().startswith("1: ") for t in ax.texts)  # its reason
    finally:
        plt.close(fig)
    out = plot_tracks_3d(record, tmp_path / "tracks3d.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_each_recording_carries_its_run_id(record: FlightRecord, tmp_path: Path) -> None:
    ids = {}
    for k in (1, 2):
        path = write_recording(record, tmp_path / f"run{k}.rrd", recording_id=f"rec-seed5-{k}")
        (store,) = RrdReader(path).recordings()
        assert store.application_id == "uavsearch"
        ids[k] = check_recording(path)
    assert ids == {1: "rec-seed5-1", 2: "rec-seed5-2"}  # two runs opened together stay apart
    started = datetime(2025, 5, 6, 7, 8, 9, 123456, tzinfo=UTC)
    scenario = load_scenario(Path(__file__).resolve().parents[1] / "scenarios/paper-greedy.toml")
    assert run_recording_id(scenario, started) == "paper-greedy-seed0-20250506T070809.123456Z"
    assert not [p for p in tmp_path.iterdir() if ".tmp" in p.name]  # written whole, renamed


@pytest.fixture
def rrd(record: FlightRecord, tmp_path: Path) -> Path:
    """Write a good recording into a run folder; its path."""
    run = tmp_path / "run"
    run.mkdir()
    return write_recording(record, run / "run.rrd", recording_id="rec-seed5-view")


@pytest.mark.parametrize("damage", ["empty", "junk", "truncated"])
def test_view_refuses_a_recording_it_cannot_read(
    rrd: Path, damage: str, capsys: pytest.CaptureFixture[str]
) -> None:
    data = rrd.read_bytes()
    rrd.write_bytes({"empty": b"", "junk": b"not a recording" * 20,
                     "truncated": data[: len(data) // 2]}[damage])
    assert main(["view", str(rrd.parent), "--no-spawn"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {rrd}: not a readable rerun recording")


def test_view_reports_a_viewer_that_fails_and_one_that_opens(
    rrd: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import bridge.cli.commands.view as view_command

    monkeypatch.setattr(view_command, "has_display", lambda: True)
    monkeypatch.setattr(view_command, "VIEWER_CHECK_S", 5.0)
    fails = [sys.executable, "-c", "import sys; sys.exit('viewer: no GPU found')"]
    monkeypatch.setattr(view_command, "_viewer_command", lambda: fails)
    assert main(["view", str(rrd.parent)]) == 1
    err = capsys.readouterr().err.strip()
    assert err == (f"error: the rerun viewer did not open {rrd}: it exited with status 1: "
                   "viewer: no GPU found")
    monkeypatch.setattr(view_command, "VIEWER_CHECK_S", 0.3)
    stays = [sys.executable, "-c", "import time; time.sleep(3)"]
    monkeypatch.setattr(view_command, "_viewer_command", lambda: stays)
    assert main(["view", str(rrd.parent)]) == 0
    assert capsys.readouterr().out.strip() == (
        f"opened {rrd} (recording rec-seed5-view) in the rerun viewer")
    assert [p.args for p in view_command.VIEWERS] == [[*stays, str(rrd)]]
    view_command.VIEWERS.pop().wait(timeout=30)  # the viewer outlives the command; reap it here


def test_recording_marks_the_closest_approaches(record: FlightRecord, tmp_path: Path) -> None:
    wide = dataclasses.replace(record, min_separation_m=400.0)  # every pass is an encounter
    listed = wide.separation["closest_events"]
    assert listed and wide.separation["breaches"] >= 1
    path = write_recording(wide, tmp_path / "run.rrd", recording_id="rec-seed5-sep")
    rows = recording_rows(path)
    assert rows["/world/separation"][0] == len(listed)
    assert {"flight_time", "step"} <= set(rows["/world/separation"][1])
