"""Bad and borderline inputs: each bad or borderline input is refused in one line naming its field.

Grid cases go through ``uavsearch run`` in-process (a few steps), flight cases through
``uavsearch validate`` (the pre-flight checks); every refusal exits 2 with one ``error:`` line.
"""

from __future__ import annotations

import os
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from toml_writer import dump_toml

from bridge.cli.main import main
from bridge.config.limits import (
    MEMORY_BUDGET_BYTES,
    OPS_PER_SECOND,
    WORK_BUDGET,
    RunSize,
    run_cost,
)
from flight.catalog import available_models
from flight.envelope import SUPPORTED_MODELS, UNTRIMMED_MODELS, measure_trim_range

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def shipped(name: str, steps: int = 3) -> dict[str, Any]:
    """Read a shipped scenario as a dict with ``steps`` set."""
    with (SCENARIOS / f"{name}.toml").open("rb") as f:
        data = tomllib.load(f)
    data["steps"] = steps
    return data


def refusal(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """Run the CLI in-process; assert exit 2 with one ``error:`` line; return that line."""
    status = main(argv)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert status == 2 and len(lines) == 1 and lines[0].startswith("error: "), (status, err)
    assert "Traceback" not in err
    return lines[0]


def _set(data: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    """Set ``a.b.c`` in a nested dict (creating tables), return the dict."""
    *tables, key = path.split(".")
    node = data
    for t in tables:
        node = node.setdefault(t, {})
    node[key] = value
    return data


# ----- grid cases, through `uavsearch run` -----------------------------------------------------

GRID: list[tuple[str, str, Any, str]] = [
    # id, field set in paper-greedy, value, expected refusal (regex)
    ("lx 10^30", "area.lx", 10**30, r"area\.lx = 1000000000000000000000000000000: expected an "
     r"integer number of cells 1\.\.1000000"),
    ("area 10^5 x 10^5", "area.ly", 10**5, r"area\.lx = 20: expected an area of at most 1000000 "
     "cells"),
    ("margin 10^6", "area.margin", 10**6, r"area\.margin = 1000000: expected .*0\.\.1000"),
    ("count 10^12", "team.count", 10**12, r"team\.count = 1000000000000: expected .*1\.\.10000"),
    ("steps 10^12", "steps", 10**12, r"steps = 1000000000000: expected .*1\.\.1000000"),
    ("C 1e-300", "sensor.C", 1e-300, r"sensor\.C = 1e-300: expected a number in \[1e-100, 1\)"),
    ("eta nan", "sensor.eta", float("nan"), r"sensor\.eta = NaN: expected a number in \(0, 1\]"),
    ("seed 10^30", "seed", 10**30, r"seed = 1000000000000000000000000000000: expected"),
    ("hidden 10^7", "learning.hidden", 10**7, r"learning\.hidden = 10000000: expected .*1\.\.64"),
    ("window 10^9", "learning.lm.window", 10**9,
     r"learning\.lm\.window = 1000000000: expected .*1\.\.100000"),
    ("mu_max inf", "learning.lm.mu_max", float("inf"),
     r"learning\.lm\.mu_max = Infinity: expected"),
]


@pytest.mark.parametrize(("field", "value", "expected"), [g[1:] for g in GRID],
                         ids=[g[0] for g in GRID])
def test_grid_example_is_refused_naming_its_field(
    field: str, value: Any, expected: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "s.toml"
    path.write_text(dump_toml(_set(shipped("paper-greedy"), field, value)))
    line = refusal(capsys, ["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    assert re.search(expected, line), line


def test_area_1_x_10_12_and_a_team_of_a_million_are_refused_before_allocating(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = _set(_set(shipped("paper-greedy"), "area.lx", 1), "area.ly", 10**12)
    path = tmp_path / "strip.toml"
    path.write_text(dump_toml(data))
    assert "area.ly = 1000000000000" in refusal(capsys, ["run", str(path), "--quiet"])
    path.write_text(dump_toml(_set(shipped("paper-greedy"), "team.count", 10**6)))
    assert "team.count = 1000000" in refusal(capsys, ["run", str(path), "--quiet"])


def test_a_run_too_big_for_memory_names_the_field_that_dominates(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = shipped("paper-greedy")
    data["area"].update(lx=900, ly=900)
    data["team"]["count"] = 10_000
    data["strategy"] = {"kind": "cooperative", "estimator": "learned"}
    data["steps"] = 3
    data["learning"] = {"mode": "dl", "hidden": 64, "n_train": 1, "lm": {"window": 1000}}
    path = tmp_path / "huge.toml"
    path.write_text(dump_toml(data))
    line = refusal(capsys, ["run", str(path), "--quiet"])
    assert re.search(r"learning\.lm\.window = 1000: expected a run that fits in 2\.0 GiB", line)


@pytest.mark.parametrize(("base", "steps"), [("quickstart", 100_000), ("paper-flight", 20_000)])
def test_a_flown_run_of_days_is_refused_naming_its_steps(
    base: str, steps: int, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A flown step is seconds of JSBSim per aircraft: 10**5 of them are days, not a run."""
    path = tmp_path / "long.toml"
    path.write_text(dump_toml(shipped(base, steps)))
    line = refusal(capsys, ["validate", str(path)])
    assert re.search(rf"steps = {steps}: expected a run of at most 1e\+13 operations, about "
                     r"17 min \(estimated .*, flight ", line), line


def test_the_work_estimate_counts_the_cost_of_a_step_whatever_the_size() -> None:
    """A million steps of a small grid take minutes (0.2-0.3 ms each), not seconds."""
    small = RunSize(flyable_cells=468, searched_cells=384, vehicles=10, steps=10**6)
    seconds = run_cost(small).operations / OPS_PER_SECOND
    assert 200 < seconds < WORK_BUDGET / OPS_PER_SECOND


def test_the_estimate_admits_the_paper_setting_and_refuses_what_cannot_fit() -> None:
    paper = RunSize(flyable_cells=484, searched_cells=400, vehicles=15, steps=500,
                    learner_sets=15, learner_samples=15 * 64, hidden=6, iterations=3)
    assert run_cost(paper).memory_bytes < 1e7 and run_cost(paper).operations < 1e11
    big = RunSize(flyable_cells=10**6, searched_cells=10**6, vehicles=1000, steps=3, flown=True)
    assert run_cost(big).memory_bytes > MEMORY_BUDGET_BYTES


@pytest.mark.parametrize("depth_of", ["table header", "array", "json"])
def test_deep_nesting_is_refused_in_one_line(
    depth_of: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = dump_toml(shipped("paper-greedy"))
    if depth_of == "table header":
        path = tmp_path / "s.toml"
        path.write_text(text + "[" + ".".join(["a"] * 1000) + "]\n")
    elif depth_of == "array":
        path = tmp_path / "s.toml"
        path.write_text(text.replace("\"steps\" = 3", "\"steps\" = " + "[" * 1000 + "]" * 1000))
    else:
        path = tmp_path / "s.json"
        path.write_text('{"steps": ' + "[" * 100_000 + "]" * 100_000 + "}")
    line = refusal(capsys, ["run", str(path), "--quiet"])
    assert "nested" in line and "at most 8 levels" in line, line
    if depth_of == "array":
        assert "steps" in line


def test_a_one_by_one_area_says_it_has_no_room_to_turn(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = shipped("paper-greedy")
    data["area"].update(lx=1, ly=1)
    data["team"]["count"] = 1
    path = tmp_path / "one.toml"
    path.write_text(dump_toml(data))
    line = refusal(capsys, ["run", str(path), "--quiet"])
    assert "team.layout (south-edge)[0]" in line and "turn the heading" not in line, line
    assert "widen area.lx, area.ly or area.margin" in line


def _fifo(tmp_path: Path) -> Path:
    path = tmp_path / "fifo.toml"
    os.mkfifo(path)
    return path


@pytest.mark.parametrize("kind", ["/dev/zero", "fifo", "folder", "too big"])
def test_a_scenario_that_is_not_a_regular_small_file_is_refused(
    kind: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    if kind == "/dev/zero":
        path = Path("/dev/zero")
    elif kind == "fifo":
        path = _fifo(tmp_path)
    elif kind == "folder":
        path = tmp_path
    else:
        path = tmp_path / "big.toml"
        path.write_text(dump_toml(shipped("paper-greedy")) + "#" * (5 * 2**20))
    line = refusal(capsys, ["run", str(path), "--quiet"])
    assert "expected a regular file" in line or "expected a file of at most 4.0 MiB" in line, line


@pytest.mark.parametrize(
    ("mask", "says"),
    [
        (np.array([["a", "b"]]), "holds <U1 values"),
        (np.array([[1, None]], dtype=object), "holds object values"),
        (np.ones((20, 20), dtype=np.complex128), "holds complex128 values"),
        ("/dev/zero", "a regular file"),
        ("fifo", "a regular file"),
        ("folder", "a regular file"),
    ],
    ids=["strings", "objects", "complex", "dev-zero", "fifo", "folder"],
)
def test_a_bad_mask_file_is_refused_naming_prior_mask(
    mask: Any, says: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    if isinstance(mask, np.ndarray):
        where = tmp_path / "mask.npy"
        np.save(where, mask, allow_pickle=True)
    elif mask == "fifo":
        where = tmp_path / "mask.npy"
        os.mkfifo(where)
    elif mask == "folder":
        where = tmp_path / "mask.npy"
        where.mkdir()
    else:
        where = Path(mask)
    data = shipped("paper-greedy")
    data["area"]["prior_mask"] = str(where)
    path = tmp_path / "s.toml"
    path.write_text(dump_toml(data))
    line = refusal(capsys, ["run", str(path), "--quiet"])
    assert "area.prior_mask = " in line and says in line, line


# ----- flight cases, through `uavsearch validate` ----------------------------------------------

FLIGHT: list[tuple[str, str, Any, str]] = [
    ("dt 1 s", "dt_step_s", 1.0,
     r"flight\.dt_step_s = 1\.0: expected a step of 6\.\d\d\.\.11\.\d\d s in 300 m cells"),
    ("dt 100 s", "dt_step_s", 100.0, r"flight\.dt_step_s = 100\.0: expected a step of"),
    ("dt 1e6 s", "dt_step_s", 1e6, r"flight\.dt_step_s = 1000000\.0: expected seconds"),
    ("dt inf", "dt_step_s", float("inf"), r"flight\.dt_step_s = Infinity: expected seconds"),
    ("cell inf", "cell_size_m", float("inf"), r"flight\.cell_size_m = Infinity: expected the "
     r"side of a cell in m, in \(0, 10000\]"),
    ("cell 9 km", "cell_size_m", 9000.0, r"flight\.cell_size_m = 9000\.0: expected at most "
     r"\d+ m for 8 x 6 cells with a margin of 1: area-plus-margin must lie within 100 km"),
    ("footprint inf", "footprint_radius_m", float("inf"), r"flight\.footprint_radius_m = Infinity"),
    ("footprint 1e6", "footprint_radius_m", 1e6, r"flight\.footprint_radius_m = 1000000\.0: "
     r"expected .*0\.\.100000"),
    ("base 10 m", "base_altitude_m", 10.0, r"flight\.base_altitude_m = 10\.0: expected at least "
     r"45 m: aircraft are lost below 20 m"),
    ("top above the ceiling", "layer_spacing_m", 999.0, r"flight\.layer_spacing_m = 999\.0: "
     r"expected a top layer at most 12000 m up"),
    ("spacing inf", "layer_spacing_m", float("inf"), r"flight\.layer_spacing_m = Infinity: "
     r"expected vertical spacing"),
    ("latitude 89.999", "origin_lat", 89.999, r"flight\.origin_lat = 89\.999: expected a latitude "
     r"within \+-8\d\.\d\d deg"),
    ("pc7", "aircraft", "pc7", r'flight\.aircraft = "pc7": expected a model that loads and trims '
     r"in level flight .*these fly: c172x, t6texan2, T37"),
    ("p51d", "aircraft", "p51d", r'flight\.aircraft = "p51d": expected a model that loads and '
     "trims"),
    ("c310", "aircraft", "c310", r'flight\.aircraft = "c310": expected a model that loads and '
     "trims"),
]


@pytest.mark.parametrize(("field", "value", "expected"), [f[1:] for f in FLIGHT],
                         ids=[f[0] for f in FLIGHT])
def test_flight_example_is_refused_before_flight(
    field: str, value: Any, expected: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = shipped("quickstart")
    if field == "layer_spacing_m" and value == 999.0:
        data["team"]["count"] = 13
    data["flight"][field] = value
    path = tmp_path / "q.toml"
    path.write_text(dump_toml(data))
    line = refusal(capsys, ["validate", str(path)])
    assert re.search(expected, line), line


def test_a_wind_shown_as_the_limit_is_accepted(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = shipped("quickstart")
    data["flight"]["wind"] = {"speed_mps": 11.9}
    path = tmp_path / "w.toml"
    path.write_text(dump_toml(data))
    line = refusal(capsys, ["validate", str(path)])
    shown = re.search(r"flight\.wind\.speed_mps = 11\.9: expected at most (\d+\.\d\d) m/s", line)
    assert shown is not None and float(shown.group(1)) < 11.9, line
    data["flight"]["wind"] = {"speed_mps": float(shown.group(1))}
    data["flight"]["cell_size_m"] = 600.0  # the band is one speed at the limit: larger cells
    path.write_text(dump_toml(data))
    assert main(["validate", str(path)]) == 0, capsys.readouterr().err


@pytest.mark.parametrize("folder", ["broken", "empty"])
def test_an_aircraft_folder_that_cannot_fly_is_refused_in_one_line(
    folder: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    models = tmp_path / "models"
    models.mkdir()
    if folder == "broken":
        (models / "bad").mkdir()
        (models / "bad" / "bad.xml").write_text('<?xml version="1.0"?>\n<fdm_config name="bad">\n')
    data = shipped("quickstart")
    data["flight"].update(aircraft="bad", aircraft_dir=str(models))
    path = tmp_path / "q.toml"
    path.write_text(dump_toml(data))
    line = refusal(capsys, ["validate", str(path)])
    if folder == "broken":
        assert 'flight.aircraft = "bad": expected a model that loads and trims' in line, line
        assert "bad.xml" in line
    else:
        assert "flight.aircraft_dir = " in line and "this folder has no models" in line, line


@pytest.mark.parametrize("model", SUPPORTED_MODELS)
def test_every_model_the_readme_lists_as_working_trims(model: str) -> None:
    trim = measure_trim_range(model)
    assert 0 < trim.v_low_mps < trim.v_high_mps and model in available_models()


@pytest.mark.parametrize("model", ["ball", "X15"])
def test_a_model_listed_as_untrimmed_does_not_trim(model: str) -> None:
    assert model in UNTRIMMED_MODELS
    with pytest.raises(RuntimeError, match="trims in level flight at no speed"):
        measure_trim_range(model)


@pytest.mark.parametrize("make", ["fifo", "folder", "huge", "deep"])
def test_experiment_files_are_read_within_the_same_bounds(
    tmp_path: Path, make: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """An experiment file is read as a scenario is: no hang, no blow-up, one line, exit 2."""
    path = tmp_path / "exp.toml"
    if make == "fifo":
        os.mkfifo(path)
    elif make == "folder":
        path.mkdir()
    elif make == "huge":
        path.write_text("# " + "x" * (5 << 20) + "\n", encoding="utf-8")
    else:
        path.write_text("a = " + "[" * 2000 + "]" * 2000 + "\n", encoding="utf-8")
    assert main(["experiment", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {path}: "), err
