"""``uavsearch benchmark`` on a tiny suite: the table, resumption, and refused names."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from bridge.cli.main import main
from bridge.config.scenario import ScenarioError
from bridge.studies.benchmark import run_benchmark

TINY = """
name = "{name}"
steps = 120
[area]
lx = 7
ly = 5
[sensor]
eta = 0.5
C = 0.1
[team]
count = 3
layout = "south-edge"
[strategy]
kind = "greedy"
{extra}
"""


@pytest.fixture
def suite(tmp_path: Path) -> Path:
    folder = tmp_path / "suite"
    folder.mkdir()
    (folder / "a.toml").write_text(TINY.format(name="tiny-a", extra=""))
    (folder / "b.toml").write_text(
        TINY.format(name="tiny-b", extra="[[losses]]\nvehicle = 2\nstep = 5\n"))
    return folder


def test_benchmark_writes_the_table_and_resumes(suite: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "bench"
    args = ["benchmark", "--suite", str(suite), "--seeds", "2", "--out", str(out), "--workers",
            "1", "--quiet", "--no-plot", "--strategies", "greedy", "claims", "sequential"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "| tiny-a | claims | 2 |" in printed and "reference" in printed
    with (out / "benchmark.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 6
    for r in rows:
        assert r["bound_98"] and 0 < float(r["repeat_share"]) < 1
        assert float(r["decisions_per_s"]) > 0
        if r["reached_98"] == "2":
            assert float(r["ratio_98"]) >= 1.0  # no strategy beats the scan-count bound
    runs = sorted((out / "runs").iterdir())
    assert len(runs) == 12
    stamps = [p.stat().st_mtime_ns for p in runs]
    _, again, failed = run_benchmark(suite=suite, strategies=["greedy", "claims", "sequential"],
                                     seeds=2, out=out, workers=1, progress_bar=False,
                                     figure=False)
    assert [p.stat().st_mtime_ns for p in sorted((out / "runs").iterdir())] == stamps
    assert [r["steps_50"] for r in again] == [float(r["steps_50"]) for r in rows]
    assert failed == []


def test_unknown_strategy_is_refused(suite: Path, tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="--strategies gredy"):
        run_benchmark(suite=suite, strategies=["gredy"], seeds=1, out=tmp_path / "b",
                      progress_bar=False)
