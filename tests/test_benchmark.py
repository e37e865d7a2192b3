"""``uavsearch benchmark`` on a tiny suite: the table, resumption, and refused names."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from scaffold import grid_toml

from bridge.cli.main import main
from bridge.config.scenario import InputError
from bridge.studies.benchmark import run_benchmark

TINY = grid_toml("{name}", 120, lx=7, ly=5, C=0.1, extra="{extra}\n")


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
                                     seeds=2, out=out, workers=1, figure=False)
    assert [p.stat().st_mtime_ns for p in sorted((out / "runs").iterdir())] == stamps
    assert [r["steps_50"] for r in again] == [float(r["steps_50"]) for r in rows]
    assert failed == []


def test_unknown_strategy_is_refused(suite: Path, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="--strategies gredy"):
        run_benchmark(suite=suite, strategies=["gredy"], seeds=1, out=tmp_path / "b")


def test_interval_uses_student_t_beyond_30_degrees_of_freedom() -> None:
    from scipy import stats

    from bridge.studies.stats import interval

    values = [float(v) for v in range(40, 72)]  # 32 seeds: 31 degrees of freedom
    mean, half = interval(values)
    s = float(np.std(values, ddof=1))
    expected = stats.t.ppf(0.975, len(values) - 1) * s / math.sqrt(len(values))
    assert mean == pytest.approx(55.5)
    assert half == pytest.approx(expected, rel=1e-12)
    assert half > 1.02 * 1.96 * s / math.sqrt(len(values))  # the normal quantile is too narrow


def test_benchmark_intervals_at_32_seeds_are_student_t(suite: Path, tmp_path: Path) -> None:
    import json

    from scipy import stats

    (suite / "b.toml").unlink()
    out, rows, _ = run_benchmark(suite=suite, strategies=["random"], seeds=32,
                                 out=tmp_path / "bench", workers=1, figure=False)
    steps = [json.loads(p.read_text())["steps_to_certainty"]["90"]
             for p in sorted((out / "runs").glob("*/summary.json"))]
    assert len(steps) == 32 and None not in steps
    s = float(np.std(steps, ddof=1))
    assert s > 0
    expected = stats.t.ppf(0.975, 31) * s / math.sqrt(32)
    assert rows[0]["seeds"] == 32
    assert rows[0]["ci95_90"] == round(expected, 2)
    assert rows[0]["ci95_90"] != round(1.96 * s / math.sqrt(32), 2)
