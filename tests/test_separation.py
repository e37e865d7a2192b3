"""Pairwise separation of flown tracks (vectorised over pairs) and the minimum separation check."""

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from bridge.config.scenario import InputError, load_scenario
from bridge.loop import separation
from bridge.loop.preflight import preflight
from bridge.loop.separation import separation_summary


def tracks(pos: NDArray[np.float64], dt: float = 0.1) -> dict[str, NDArray[Any]]:
    """Make a flown table from positions (n, T, 3) m sampled every ``dt`` s (NaN: no row)."""
    n, t, _ = pos.shape
    vid = np.repeat(np.arange(n), t)
    time = np.tile(np.arange(t) * dt, n)
    flat = pos.reshape(-1, 3)
    keep = ~np.isnan(flat[:, 0])
    return {"vehicle_id": vid[keep], "time": time[keep], "east": flat[keep, 0],
            "north": flat[keep, 1], "up": flat[keep, 2]}


def crossing() -> NDArray[np.float64]:
    """Two aircraft crossing at right angles, 10 m apart vertically, at t = 10 s; a third far."""
    s = np.arange(201) * 0.1
    a = np.stack([50.0 * (s - 10.0), np.zeros_like(s), np.full_like(s, 300.0)], 1)
    b = np.stack([np.zeros_like(s), 50.0 * (s - 10.0), np.full_like(s, 310.0)], 1)
    c = np.stack([np.full_like(s, 5000.0), np.zeros_like(s), np.full_like(s, 330.0)], 1)
    return np.stack([a, b, c])


def test_closest_approach_of_two_crossing_aircraft() -> None:
    out = separation_summary(tracks(crossing()), 30.0)
    assert out["min_3d_m"] == pytest.approx(10.0) and out["min_horizontal_m"] == pytest.approx(0.0)
    at = out["min_3d_at"]
    assert at["pair"] == [0, 1] and at["time_s"] == pytest.approx(10.0)
    assert at["vertical_m"] == pytest.approx(10.0)
    assert out["breaches"] == 1 and out["pairs_breaching"] == 1 and out["events"] == 1
    assert out["pairs"]["0-1"]["breaches"] == 1 and out["pairs"]["0-2"]["breaches"] == 0
    assert out["pairs"]["0-2"]["min_3d_m"] > 4000.0
    assert out["closest_events"] == [at]


def test_two_passes_are_two_breaches_and_losses_end_a_track() -> None:
    pos = crossing()
    pos[1, :, 1] = 60.0 * np.cos(np.arange(201) * 0.1 * 0.6)  # b swings across a's track
    pos[0, :, 0] = 0.0
    pos[2, 150:] = np.nan  # the third aircraft is lost at 15 s
    out = separation_summary(tracks(pos), 30.0)
    assert out["pairs"]["0-1"]["breaches"] >= 2
    d = np.linalg.norm(pos[0] - pos[1], axis=1)
    below = d < 30.0
    runs = int(below[0]) + int(np.count_nonzero(below[1:] & ~below[:-1]))
    assert out["pairs"]["0-1"]["breaches"] == runs


def brute_force(pos: NDArray[np.float64]) -> dict[str, float]:
    """Per-pair minimum 3D distance by a plain loop (the twin of the vectorised one)."""
    out = {}
    for i in range(pos.shape[0]):
        for j in range(i + 1, pos.shape[0]):
            d = np.linalg.norm(pos[i] - pos[j], axis=1)
            out[f"{i}-{j}"] = round(float(np.nanmin(d)), 3)
    return out


def test_vectorised_blocks_agree_with_a_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(3)
    pos = np.cumsum(rng.normal(0.0, 5.0, (6, 400, 3)), axis=1) + rng.uniform(0, 300, (6, 1, 3))
    whole = separation_summary(tracks(pos), 25.0)
    monkeypatch.setattr(separation, "BLOCK_ELEMENTS", 37)  # many blocks, runs split across them
    split = separation_summary(tracks(pos), 25.0)
    assert whole == split
    assert {k: v["min_3d_m"] for k, v in whole["pairs"].items()} == brute_force(pos)


def test_one_aircraft_has_no_pairs() -> None:
    out = separation_summary(tracks(crossing()[:1]), 30.0)
    assert out["min_3d_m"] is None and out["pairs"] == {} and out["breaches"] == 0


def test_layers_closer_than_the_minimum_separation_are_refused(tmp_path: Path) -> None:
    text = (Path(__file__).resolve().parents[1] / "scenarios/quickstart.toml").read_text()
    path = tmp_path / "close.toml"
    path.write_text(text.replace("layer_spacing_m = 30.0", "layer_spacing_m = 20.0"))
    with pytest.raises(InputError, match=r"flight.layer_spacing_m = 20.0: expected at least 30"):
        preflight(load_scenario(path))
    path.write_text(text.replace("layer_spacing_m = 30.0",
                                 "layer_spacing_m = 20.0\nmin_separation_m = 15.0"))
    assert load_scenario(path).flight.min_separation_m == 15.0  # type: ignore[union-attr]


def test_validate_json_uses_the_flown_summary_keys(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The report's keys, from two of the routes flown for real.

    All the routes take a minute; tests/test_validate_bounds.py flies them.
    """
    import bridge.validation.flown_routes as validate
    from bridge.cli.main import main

    every = validate.manoeuvres
    monkeypatch.setattr(validate, "manoeuvres", lambda scenario: every(scenario)[:2])
    root = Path(__file__).resolve().parents[1]
    assert main(["validate", str(root / "scenarios/quickstart.toml"), "--fly", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    golden = json.loads((root / "tests/golden/quickstart/summary.json").read_text())["flight"]
    for section in ("realised", "limits"):
        assert set(report["flight"]["envelope"][section]) == set(golden["envelope"][section])
    assert {"worst_p95", "worst_max"} <= set(golden["cross_track_m"])
    assert set(report["flight"]["cross_track_m"]) == {"worst_p95", "worst_max"}
    assert report["min_separation_m"] == 30.0 and report["layer_spacing_m"] == 30.0
    assert report["flyable"] and report["flight"]["within_limits"]
