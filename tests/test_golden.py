"""Golden outputs: shipped scenarios rerun bit for bit against files recorded before a refactor.

``tests/golden/<case>/`` holds the outputs of ``uavsearch run`` (and ``experiment``) recorded at
a known-good commit. A change that moves code must leave them bit-identical; a change that
alters behaviour on purpose re-records them (``python tests/test_golden.py --record``) and says
so in its commit and issue note. Timing fields (wall-clock seconds) are left out of the
comparison: they are the only part of an output that is not a function of the scenario.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = Path(__file__).resolve().parent / "golden"

CASES: dict[str, list[str]] = {
    "quickstart": ["run", "scenarios/quickstart.toml", "--quiet", "--no-plots"],
    "paper-greedy": ["run", "scenarios/paper-greedy.toml", "--quiet", "--no-plots"],
    "plan-ahead": ["run", "scenarios/plan-ahead.toml", "--quiet", "--no-plots"],
    "targets": ["run", "scenarios/targets.toml", "--quiet", "--no-plots"],
    "smoke": ["experiment", "scenarios/experiments/smoke.toml", "--no-report", "--quiet"],
}
"""Golden case -> ``uavsearch`` arguments (``--out`` is added)."""

FILES: dict[str, tuple[str, ...]] = {
    "quickstart": ("metrics.csv", "paths.csv", "final_map.npy", "summary.json",
                   "flown_tracks.parquet", "planned_tracks.parquet"),
    "paper-greedy": ("metrics.csv", "paths.csv", "final_map.npy", "summary.json"),
    "plan-ahead": ("metrics.csv", "paths.csv", "final_map.npy", "summary.json"),
    "targets": ("metrics.csv", "paths.csv", "final_map.npy", "summary.json", "targets.csv",
                "final_belief.npy"),
    "smoke": ("certainty.csv", "runs.csv", "runs/*/eval.csv", "runs/*/paths.csv",
              "runs/*/train.csv", "runs/*/summary.json"),
}
"""Files compared per case (globs relative to the run or experiment folder)."""

VOLATILE = {"wall_s", "timing", "median_solve_s", "max_solve_s"}
"""Keys of ``summary.json`` holding wall-clock figures, dropped before comparing."""


def produce(case: str, out: Path) -> None:
    """Run ``case`` into ``out`` (a new folder) with the installed ``uavsearch``."""
    exe = Path(sys.executable).with_name("uavsearch")
    cmd = [str(exe), *CASES[case], "--out", str(out)]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} exited {done.returncode}: {done.stderr[-2000:]}")


def _strip(value: Any) -> Any:
    """Drop :data:`VOLATILE` keys from a JSON value, recursively."""
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in value.items() if k not in VOLATILE}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    return value


def _runs_csv(path: Path) -> list[list[str]]:
    """``runs.csv`` rows without the ``wall_s`` column."""
    rows = [line.split(",") for line in path.read_text(encoding="utf-8").splitlines()]
    drop = rows[0].index("wall_s") if rows and "wall_s" in rows[0] else None
    return [[c for j, c in enumerate(r) if j != drop] for r in rows]


def differences(expected: Path, actual: Path) -> str | None:
    """Describe how ``actual`` differs from ``expected`` (same kind of file), or None."""
    if not actual.exists():
        return "missing"
    suffix = expected.suffix
    if suffix == ".npy":
        a, b = np.load(expected), np.load(actual)
        if a.shape != b.shape:
            return f"shape {a.shape} -> {b.shape}"
        if not np.array_equal(a, b):
            return f"largest difference {np.max(np.abs(a - b)):.3g}"
        return None
    if suffix == ".parquet":
        a, b = pq.read_table(expected), pq.read_table(actual)
        if a.column_names != b.column_names or a.num_rows != b.num_rows:
            return f"columns/rows {a.column_names}/{a.num_rows} -> {b.column_names}/{b.num_rows}"
        for name in a.column_names:
            ca, cb = a.column(name).to_numpy(), b.column(name).to_numpy()
            if not np.array_equal(ca, cb):
                diff = np.max(np.abs(ca.astype(float) - cb.astype(float)))
                return f"column {name}: largest difference {diff:.3g}"
        return None
    if suffix == ".json":
        a = _strip(json.loads(expected.read_text(encoding="utf-8")))
        b = _strip(json.loads(actual.read_text(encoding="utf-8")))
        return None if a == b else f"{json.dumps(a)[:300]} -> {json.dumps(b)[:300]}"
    if expected.name == "runs.csv":
        return None if _runs_csv(expected) == _runs_csv(actual) else "rows differ"
    a_text, b_text = expected.read_text(encoding="utf-8"), actual.read_text(encoding="utf-8")
    if a_text == b_text:
        return None
    for k, (la, lb) in enumerate(zip(a_text.splitlines(), b_text.splitlines(), strict=False)):
        if la != lb:
            return f"line {k + 1}: {la!r} -> {lb!r}"
    return "lengths differ"


def golden_files(case: str, folder: Path) -> list[Path]:
    """List the compared files of ``case`` under ``folder``, relative to it, sorted."""
    found = {p.relative_to(folder) for pattern in FILES[case] for p in folder.glob(pattern)}
    return sorted(found)


@pytest.mark.parametrize("case", sorted(CASES))
def test_golden_outputs_are_bit_identical(case: str, tmp_path: Path) -> None:
    expected_dir = GOLDEN / case
    files = golden_files(case, expected_dir)
    assert files, f"no golden files recorded for {case} in {expected_dir}"
    produce(case, tmp_path / case)
    problems = {
        str(f): d
        for f in files
        if (d := differences(expected_dir / f, tmp_path / case / f)) is not None
    }
    assert not problems, f"{case} differs from its golden outputs: {problems}"


def record() -> None:
    """Re-record every case's golden files (run from the repository root)."""
    import tempfile

    for case in CASES:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / case
            produce(case, out)
            target = GOLDEN / case
            shutil.rmtree(target, ignore_errors=True)
            for f in golden_files(case, out):
                (target / f).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(out / f, target / f)
        print(f"recorded {case}: {len(golden_files(case, target))} files")


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        sys.exit("usage: python tests/test_golden.py --record")
    record()
