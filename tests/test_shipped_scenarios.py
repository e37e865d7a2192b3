"""Every scenario shipped in scenarios/ (top level) loads, and runs a few steps through the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bridge.cli.main import main
from bridge.config.scenario import load_scenario

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"
SHIPPED = sorted(SCENARIO_DIR.glob("*.toml"))
STEPS = 4


def test_scenarios_are_shipped() -> None:
    names = {p.stem for p in SHIPPED}
    assert {
        "paper-greedy",
        "paper-cooperative",
        "random",
        "lawnmower",
        "prior-regions",
        "losses",
        "targets",
        "plan-ahead",
    } <= names


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_scenario_loads_and_is_documented(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    assert text.startswith("#"), "a scenario file starts with a comment saying what it is for"
    assert "uavsearch" in text.split("\n\n")[0], "the top comment says how to run it"
    scenario = load_scenario(path)
    assert scenario.name == path.stem
    assert scenario.team.n_vehicles >= 1 and scenario.steps >= 10


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_scenario_runs_a_few_steps(path: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    status = main(
        ["run", str(path), "--steps", str(STEPS), "--out", str(out), "--quiet", "--no-plots"]
    )
    assert status == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete"
    assert summary["steps_run"] == STEPS
    assert 0.0 < summary["final_certainty"] <= 1.0
    rows = (out / "metrics.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + STEPS + 1  # header, steps 0..STEPS
