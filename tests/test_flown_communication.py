"""Flown runs under limited communication: slant ranges in metres, the perfect twin, bad input."""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from bridge.config.scenario import InputError, Scenario, load_scenario
from bridge.frames import GridFrame
from bridge.loop.closed_loop import fly_search
from bridge.loop.flight_record import TRACK_COLUMNS, FlightRecord
from bridge.loop.radio import radio_reach
from bridge.outputs.communication import COMM_COLUMNS, COMM_FILE
from bridge.runners.flown import run_flight
from planner.communication import CommStats, CommunicationSettings, GroundStation
from planner.simulation import StepEvent
from planner.viability import Area

STEPS = 8


@pytest.fixture(scope="module")
def flown(
    tmp_path_factory: pytest.TempPathFactory, tiny_flight_toml: Callable[..., str]
) -> Callable[[str], tuple[FlightRecord, list[CommStats]]]:
    """Fly conftest's tiny search (three c172x on 5 x 4 cells) with ``comm`` appended."""
    tmp = tmp_path_factory.mktemp("comms")

    def fly(comm: str) -> tuple[FlightRecord, list[CommStats]]:
        path = tmp / "tiny.toml"
        path.write_text(tiny_flight_toml("tiny", STEPS, 4, comm, seed=3, count=3, lx=5))
        stats: list[CommStats] = []

        def keep(ev: StepEvent) -> None:
            assert ev.comms is not None
            stats.append(ev.comms)

        return fly_search(load_scenario(path), progress=keep), stats

    return fly


def test_range_covering_the_area_flies_the_perfect_run(
    flown: Callable[[str], tuple[FlightRecord, list[CommStats]]],
) -> None:
    """Twin: per-vehicle knowledge with everyone always in range is the shared-map flight."""
    perfect, _ = flown("")
    local, stats = flown("[communication]\nrange_m = 1e6\n")
    assert perfect.visit_share == 1.0 and local.visit_share == 1.0
    np.testing.assert_array_equal(local.z, perfect.z)
    np.testing.assert_array_equal(local.scheduled_x, perfect.scheduled_x)
    np.testing.assert_array_equal(local.scheduled_o, perfect.scheduled_o)
    for k in TRACK_COLUMNS:
        np.testing.assert_array_equal(local.flown[k], perfect.flown[k], err_msg=k)
    for step, s in enumerate(stats):  # every map is the shared one, every message arrives
        assert s.disagreement == 0.0 and s.lost == 0 and s.sent == 6
        assert np.all(s.believed == local.certainty[step])


def test_short_range_changes_decisions_and_still_flies_every_visit(
    flown: Callable[[str], tuple[FlightRecord, list[CommStats]]],
) -> None:
    perfect, _ = flown("")
    local, stats = flown("[communication]\nrange_m = 0\n")
    moved = (local.scheduled_x != perfect.scheduled_x) | (local.scheduled_y != perfect.scheduled_y)
    assert moved.any(), "nobody hears anyone, yet every decision was the shared map's"
    assert local.visit_share == 1.0 and not local.replans.any()
    assert all(s.sent == 0 for s in stats)
    assert max(s.disagreement for s in stats) > 0.0


def test_flown_run_writes_communication_csv(
    tmp_path: Path, tiny_flight_toml: Callable[..., str]
) -> None:
    path = tmp_path / "tiny.toml"
    comm = "[communication]\nrange_m = 500\nloss = 0.5\n"
    path.write_text(tiny_flight_toml("tiny", 4, 4, comm, seed=3, count=3, lx=5))
    result = run_flight(load_scenario(path), tmp_path / "run", progress=False, plots=False,
                        recording=False)
    with (result.out / COMM_FILE).open(encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == COMM_COLUMNS and [int(r["step"]) for r in rows] == list(range(5))
    section = result.summary["communication"]
    assert section["sent"] == section["delivered"] + section["lost"]
    assert section["sent"] == sum(int(r["sent"]) for r in rows)


def test_links_are_slant_ranges_and_the_station_is_on_the_ground() -> None:
    frame = GridFrame(Area(5, 4), 300.0)
    pos = np.array([[0.0, 0.0, 300.0], [700.0, 0.0, 600.0], [np.nan, np.nan, np.nan]])
    station = GroundStation(-0.5, -0.5, 1.0, 400.0)  # cell centre (0, 0) m, on the ground
    reach = radio_reach(CommunicationSettings(1.0, 750.0, station=station), frame, pos)
    assert not reach.peers[0, 1]  # 700 m apart on the level, 762 m slant
    assert reach.station is not None and reach.station.tolist() == [True, False, False]
    reach = radio_reach(CommunicationSettings(1.0, 770.0), frame, pos)
    assert reach.peers[0, 1] and reach.peers[1, 0] and not reach.peers[2].any()


def _refusal(tmp_path: Path, text: str) -> str:
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InputError) as err:
        load_scenario(path)
    message = str(err.value)
    assert "\n" not in message
    return message


@pytest.mark.parametrize(
    ("comm", "field"),
    [
        ("range_m = -1", "communication.range_m"),
        ("range_m = inf", "communication.range_m"),
        ("range_m = nan", "communication.range_m"),
        ("range_m = 600\nrange_cells = 2", "communication.range_m"),
        ("range_cells = 2", "communication.range_cells"),
        ("range_m = 600\n[communication.station]\nx = 0\ny = 0\nrange_m = -5",
         "communication.station.range_m"),
        ("range_m = 600\n[communication.station]\nx = 0\ny = 0\nrange_cells = 2",
         "communication.station.range_cells"),
    ],
)
def test_bad_flown_ranges_are_refused_in_one_line(
    tmp_path: Path, tiny_flight_toml: Callable[..., str], comm: str, field: str
) -> None:
    text = tiny_flight_toml("tiny", 4, flight="", count=2) + f"[communication]\n{comm}\n"
    assert field in _refusal(tmp_path, text)


def test_range_m_needs_a_flight_and_a_footprint_needs_perfect_radios(
    tmp_path: Path, tiny_flight_toml: Callable[..., str]
) -> None:
    grid = tiny_flight_toml("tiny", 4).split("[flight]")[0]
    assert "communication.range_m" in _refusal(tmp_path, grid + "[communication]\nrange_m = 9\n")
    foot = tiny_flight_toml("tiny", 4, flight="footprint_radius_m = 200\n")
    message = _refusal(tmp_path, foot + "[communication]\nrange_m = 600\n")
    assert "flight.footprint_radius_m" in message


def test_shipped_flown_scenario_has_limited_range_in_metres() -> None:
    path = Path(__file__).resolve().parents[1] / "scenarios" / "flight-comms.toml"
    scenario: Scenario = load_scenario(path)
    settings = scenario.communication_settings
    assert scenario.flight is not None and settings is not None and not settings.perfect
    assert settings.range_m == 750.0 and settings.range_cells == 2.5
