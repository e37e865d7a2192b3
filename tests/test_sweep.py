"""Sensors in metres (docs/model/places.md): sweep width and camera field of view to eta."""

import json
import math
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bridge.cli.main import main
from bridge.config.scenario import InputError, load_scenario, scenario_from_dict
from bridge.config.sweep_width import camera_width, eta_of_sweep
from bridge.runners.grid import run_grid

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


def shipped(name: str) -> dict[str, Any]:
    """Read a shipped scenario as a dict."""
    with (SCENARIOS / f"{name}.toml").open("rb") as f:
        return tomllib.load(f)


def with_sensor(name: str, sensor: dict[str, Any], **flight: Any) -> dict[str, Any]:
    """Read a shipped scenario with ``[sensor]`` replaced and ``[flight]`` keys set."""
    data = shipped(name)
    data["sensor"] = sensor
    if flight:
        data["flight"].update(flight)
    return data


def test_a_sweep_width_gives_koopmans_miss_probability() -> None:
    s = scenario_from_dict(with_sensor("quickstart", {"sweep_width_m": 150.0, "C": 0.02}),
                           base_dir=SCENARIOS)
    assert s.flight is not None and s.flight.cell_size_m == 300.0
    assert s.sensor.eta == math.exp(-150.0 / 300.0)  # one pass detects 1 - exp(-W/s) = 39.3 %
    assert eta_of_sweep(300.0, 300.0) == pytest.approx(1 / math.e)
    # two passes with W miss as one pass with 2 W: the map's eta**m is Koopman's law for m passes
    assert eta_of_sweep(150.0, 300.0) ** 2 == pytest.approx(eta_of_sweep(300.0, 300.0), rel=1e-15)


def test_a_camera_uses_the_lowest_layer_and_reports_every_layer() -> None:
    s = scenario_from_dict(with_sensor("quickstart", {"fov_deg": 60.0, "C": 0.02},
                                       base_altitude_m=400.0, layer_spacing_m=50.0),
                           base_dir=SCENARIOS)
    w0 = 2 * 400.0 * math.tan(math.radians(30.0))
    assert camera_width(400.0, 60.0) == pytest.approx(w0) and w0 == pytest.approx(461.88, abs=0.01)
    assert s.sensor.eta == pytest.approx(math.exp(-w0 / 300.0), rel=1e-15)
    sensor = s.resolved()["resolved"]["sensor"]
    assert sensor["from"] == "fov_deg" and sensor["eta"] == s.sensor.eta
    layers = sensor["layers"]
    assert [layer["altitude_m"] for layer in layers] == [400.0, 450.0, 500.0]
    assert [layer["vehicle"] for layer in layers] == [0, 1, 2]
    etas = [layer["eta"] for layer in layers]
    assert etas[0] == s.sensor.eta and etas == sorted(etas, reverse=True)  # higher sees more
    for layer in layers:
        h = layer["altitude_m"]
        assert layer["sweep_width_m"] == pytest.approx(2 * h * math.tan(math.radians(30.0)))
        assert layer["eta"] == pytest.approx(math.exp(-layer["sweep_width_m"] / 300.0))


def test_the_resolved_scenario_records_eta_and_reads_again(tmp_path: Path) -> None:
    s = scenario_from_dict(with_sensor("quickstart", {"sweep_width_m": 200.0, "C": 0.02}),
                           base_dir=SCENARIOS)
    resolved = s.resolved()
    assert resolved["resolved"]["sensor"] == {
        "eta": math.exp(-200.0 / 300.0), "cell_size_m": 300.0, "from": "sweep_width_m",
        "sweep_width_m": 200.0}
    assert resolved["sensor"] == {"sweep_width_m": 200.0, "C": 0.02}  # eta derived when read
    path = tmp_path / "scenario.resolved.json"
    path.write_text(json.dumps(resolved))
    assert load_scenario(path).sensor.eta == s.sensor.eta
    assert s.with_overrides(seed=4).sensor.eta == s.sensor.eta
    plain = load_scenario(SCENARIOS / "quickstart.toml")
    assert plain.resolved()["sensor"] == {"eta": 0.5, "C": 0.02}  # unchanged for an eta
    assert "sensor" not in plain.resolved()["resolved"]


def test_a_sweep_width_runs_as_the_eta_it_gives(tmp_path: Path) -> None:
    """Twins: a place searched with ``sweep_width_m`` equals the same place with its ``eta``."""
    data = shipped("place-flight")
    del data["flight"]
    data.update(steps=15)
    data["sensor"] = {"sweep_width_m": 120.0, "C": 0.02}
    by_width = scenario_from_dict(data, base_dir=SCENARIOS)
    assert by_width.sensor.eta == math.exp(-120.0 / float(data["area"]["cell_size_m"]))
    by_eta = scenario_from_dict(dict(data, sensor={"eta": by_width.sensor.eta, "C": 0.02}),
                                base_dir=SCENARIOS)
    a = run_grid(by_width, tmp_path / "w", progress=False, plots=False)
    b = run_grid(by_eta, tmp_path / "e", progress=False, plots=False)
    for name in ("metrics.csv", "paths.csv"):
        assert (a.path / name).read_bytes() == (b.path / name).read_bytes()
    assert np.array_equal(np.load(a.path / "final_map.npy"), np.load(b.path / "final_map.npy"))


REFUSED: list[tuple[str, str, dict[str, Any], dict[str, Any], str]] = [
    # id, scenario, sensor, flight keys, refusal (regex)
    ("eta and width", "quickstart", {"eta": 0.5, "sweep_width_m": 100.0, "C": 0.02}, {},
     r"sensor\.sweep_width_m = 100\.0: expected exactly one of sensor\.eta"),
    ("width and fov", "quickstart", {"sweep_width_m": 100.0, "fov_deg": 40.0, "C": 0.02}, {},
     r"sensor\.fov_deg = 40\.0: expected exactly one of"),
    ("none", "quickstart", {"C": 0.02}, {}, r"sensor = \{\"C\": 0\.02\}: expected exactly one"),
    ("width without a cell", "paper-greedy", {"sweep_width_m": 100.0, "C": 0.02}, {},
     r"sensor\.sweep_width_m = 100\.0: expected a cell size with it \(flight\.cell_size_m or "
     r"area\.cell_size_m\)"),
    ("fov without flight", "paper-greedy", {"fov_deg": 60.0, "C": 0.02}, {},
     r"sensor\.fov_deg = 60\.0: expected a \[flight\] section with it"),
    ("negative width", "quickstart", {"sweep_width_m": -5.0, "C": 0.02}, {},
     r"sensor\.sweep_width_m = -5\.0: expected a sweep width W in m in \(0, 100000\]"),
    ("fov 180", "quickstart", {"fov_deg": 180.0, "C": 0.02}, {},
     r"sensor\.fov_deg = 180\.0: expected .* in \(0, 179\]"),
    ("width as text", "quickstart", {"sweep_width_m": "wide", "C": 0.02}, {},
     r"sensor\.sweep_width_m = \"wide\": expected a sweep width"),
    ("eta underflows", "quickstart", {"sweep_width_m": 99_000.0, "C": 0.02},
     {"cell_size_m": 100.0}, r"sensor\.sweep_width_m = 99000\.0: expected .*W / s below 745"),
]


@pytest.mark.parametrize(("name", "sensor", "flight", "expected"), [r[1:] for r in REFUSED],
                         ids=[r[0] for r in REFUSED])
def test_bad_sensors_are_refused_in_one_line(
    name: str, sensor: dict[str, Any], flight: dict[str, Any], expected: str, tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    data = with_sensor(name, sensor, **flight)
    path = SCENARIOS / f"{name}.toml"
    with pytest.raises(InputError) as err:
        scenario_from_dict(data, source=str(path), base_dir=SCENARIOS)
    line = str(err.value)
    assert "\n" not in line and re.search(expected, line), line
    resolved = tmp_path / "s.json"  # and through the CLI: exit 2, one line
    resolved.write_text(json.dumps(data | {"area": _absolute(data["area"])}))
    assert main(["validate", str(resolved)]) == 2
    out = capsys.readouterr().err.strip().splitlines()
    assert len(out) == 1 and re.search(expected, out[0]), out


def _absolute(area: dict[str, Any]) -> dict[str, Any]:
    """Make ``[area]``'s file paths absolute (the scenario is written elsewhere)."""
    return {k: str(SCENARIOS / v) if k in ("polygon", "poc", "prior_mask") else v
            for k, v in area.items()}
