"""The rerun recording of a flown run (bridge/views/recording.py), read back with rerun's reader."""

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from bridge.config.scenario import load_scenario
from bridge.loop.closed_loop import fly_search
from bridge.outputs.flight_records import FlightRecord
from bridge.views.plots3d import plot_tracks_3d
from bridge.views.recording import uncertainty_colours, write_recording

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
    } | {f"/world/vehicles/{v}/{part}" for v in (0, 1) for part in ("aircraft", "flown", "planned")}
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


def test_uncertainty_colours_run_from_hot_to_cold() -> None:
    c = uncertainty_colours(np.array([1.0, 0.5, 0.02, 0.001]), 0.02)
    assert c.dtype == np.uint8 and c.shape == (4, 3)
    assert c[0, 0] > c[1, 0] > c[2, 0] and np.array_equal(c[2], c[3])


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
