"""Flown experiments and the flyability report, on the smoke study (two c172x, 3 steps)."""

import csv
import json
from pathlib import Path

import pytest

from bridge.studies.experiment import run_experiment
from bridge.studies.experiment_spec import expand, load_experiment
from bridge.studies.flyability import write_flyability_report

SMOKE = Path(__file__).resolve().parents[1] / "scenarios/experiments/flyability-smoke.toml"


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Run the flyability smoke study locally (one process) and write its report."""
    out = tmp_path_factory.mktemp("fly") / "smoke"
    run_experiment(SMOKE, out=out, workers=1)
    write_flyability_report(out)
    return out


def rows(path: Path) -> list[dict[str, str]]:
    """Read a CSV file as dicts."""
    with path.open(encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_every_flown_run_writes_a_run_folder(study: Path) -> None:
    runs = expand(load_experiment(SMOKE), SMOKE.parent)
    assert len(runs) == 4 and all(r.flown for r in runs)
    for run in runs:
        folder = study / "runs" / run.run_id
        summary = json.loads((folder / "summary.json").read_text())
        if run.params["flight.cell_size_m"] == 150.0:  # below validate's smallest cell
            assert summary["status"] == "refused" and "at least" in summary["reason"]
            continue
        assert summary["status"] == "complete" and summary["run_id"] == run.run_id
        assert "separation" in summary["flight"] and summary["steps_run"] == 3
        for name in ("flown_tracks.parquet", "scheduled.csv", "run.rrd", "paths.png"):
            assert (folder / name).is_file(), name
    table = rows(study / "runs.csv")
    assert {r["fly:status"] for r in table} == {"refused", "complete"}


def test_report_gives_points_and_smallest_cell(study: Path) -> None:
    points = rows(study / "flyability.csv")
    assert len(points) == 4
    by = {(p["cell_size_m"], p["wind_mps"]): p for p in points}
    assert by[("150", "0")]["refused"] == "1" and by[("150", "0")]["flyable"] == "False"
    flown = by[("300", "4")]
    assert float(flown["visits_flown_min"]) <= 1.0 and flown["lost"] == "0"
    assert 0.0 < float(flown["max_bank_deg"]) <= float(flown["bank_limit_deg"]) * 1.05
    assert float(flown["min_airspeed_mps"]) > float(flown["stall_mps"])
    smallest = {r["wind_mps"]: r for r in rows(study / "smallest_cell.csv")}
    for wind in ("0", "4"):
        want = "300" if by[("300", wind)]["flyable"] == "True" else ""
        assert smallest[wind]["smallest_flyable_cell_m"] == want
    text = (study / "flyability.md").read_text()
    assert "## Refused before flight" in text and (study / "flyability_c172x.png").is_file()


def test_a_rerun_flies_nothing_again(study: Path) -> None:
    before = {p: p.stat().st_mtime_ns for p in study.glob("runs/*/summary.json")}
    run_experiment(SMOKE, out=study, workers=1)
    after = {p: p.stat().st_mtime_ns for p in study.glob("runs/*/summary.json")}
    assert before == after and len(after) == 4
