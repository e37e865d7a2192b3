"""Golden outputs: shipped scenarios rerun and compared with files recorded at a known-good commit.

``tests/golden/<case>/`` holds the outputs of ``uavsearch run`` (and ``experiment``) for each
case of :data:`CASES`. Two comparisons use them:

- **portable** (``tests/test_golden.py``, any machine): every discrete value (cells, headings,
  alive flags, steps, counts, statuses, texts, integer columns) must be equal; every float must
  lie within its quantity's tolerance (:data:`TOLERANCES`). Floating-point results differ in
  their last bits between machines (libm variants picked by CPU, numpy's SIMD dispatch, torch's
  kernels, the compiler that built the solver), so bit equality would test one machine.
- **bit-identical** (``python tests/golden_tool.py --against COMMIT``, same machine): records
  COMMIT's cases in a git worktree and compares the current tree's outputs bit for bit. This is
  the check for a refactor that must not change behaviour; see ``docs/development.md``.

``python tests/golden_tool.py --record`` re-records the files (a deliberate change of behaviour, in
its own commit); ``--spread`` measures each float quantity's deviation under the numerics
variants of :data:`NUMERICS`, from which the tolerances were chosen.

A numeric difference can in principle flip a discrete decision (a tie between equal rewards, a
flown position on a cell boundary). The comparison does not forgive that: a flipped cell, step
or count fails it. No flip was seen under any variant of :data:`NUMERICS`.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq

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
"""Keys of ``summary.json`` and columns of ``runs.csv`` holding wall-clock figures: dropped."""


@dataclass(frozen=True)
class Tol:
    """A float passes when ``|actual - expected| <= abs + rel * |expected|``.

    With a ``period`` (an angle's 2 pi) the difference is taken around the circle, so a
    heading of 6.2831 against 0.0001 rad is 0.0003 apart, not 6.28.
    """

    abs: float = 0.0
    rel: float = 0.0
    period: float = 0.0

    def delta(self, expected: float, actual: float) -> float:
        """``|actual - expected|``, around the circle when there is a period (finite values)."""
        d = actual - expected
        return abs(math.remainder(d, self.period) if self.period else d)

    def holds(self, expected: float, actual: float) -> bool:
        """Whether ``actual`` is within this tolerance of ``expected`` (NaN matches NaN)."""
        if math.isnan(expected) or math.isnan(actual):
            return math.isnan(expected) and math.isnan(actual)
        if math.isinf(expected) or math.isinf(actual):
            return expected == actual
        return self.delta(expected, actual) <= self.abs + self.rel * abs(expected)


_TRACK = "*_tracks.parquet:"
_FLIGHT = "summary.json:flight."

TOLERANCES: tuple[tuple[str, Tol], ...] = (
    # Each is at least 10 x the largest spread measured by `golden_tool.py --spread` and at
    # least the difference to another machine's recording; tests/test_golden.py has the table.
    (_TRACK + "lat", Tol(abs=2e-7)),  # degrees, about 2 cm
    (_TRACK + "lon", Tol(abs=2e-7)),
    (_TRACK + "east", Tol(abs=1e-2)),  # m
    (_TRACK + "north", Tol(abs=2e-2)),
    (_TRACK + "up", Tol(abs=2e-2)),
    (_TRACK + "alt", Tol(abs=2e-2)),
    (_TRACK + "airspeed", Tol(abs=5e-3)),  # m/s
    (_TRACK + "bank", Tol(abs=2e-4)),  # rad
    (_TRACK + "heading", Tol(abs=2e-4, period=2 * math.pi)),
    (_FLIGHT + "cross_track_m.*", Tol(abs=3e-7)),  # m
    (_FLIGHT + "envelope.realised.max_bank_deg", Tol(abs=6e-4)),
    (_FLIGHT + "envelope.realised.max_load_factor", Tol(abs=1e-5)),
    (_FLIGHT + "envelope.realised.max_turn_rate_deg_s", Tol(abs=2e-4)),
    (_FLIGHT + "envelope.realised.min_airspeed_margin_mps", Tol(abs=1e-7)),
    # Separation is written rounded to 1 mm and 0.1 s (the sample of the closest approach):
    # the tracks' tolerance plus one rounding unit, and one sample either way.
    (_FLIGHT + "separation.*time_s", Tol(abs=0.1 + 1e-9)),
    (_FLIGHT + "separation.*_m", Tol(abs=2e-2 + 1e-3)),
    ("*mae*", Tol(abs=1e-12)),  # the learned predictors' errors (torch kernels)
    ("*", Tol(rel=1e-9)),  # every other float: no spread measured; ulps of sums aside
)
"""Quantity pattern -> tolerance, first match wins. A quantity is ``file:field``: the file as
its :data:`FILES` pattern, the field a column, or a JSON path with list indices as ``[]``."""


def tolerance(quantity: str) -> Tol:
    """Return the tolerance of ``quantity``: the first of :data:`TOLERANCES` matching it."""
    return next(t for pattern, t in TOLERANCES if fnmatchcase(quantity, pattern))


@dataclass
class Deviation:
    """The largest deviation of one float quantity over all its values."""

    abs: float = 0.0
    rel: float = 0.0
    values: int = 0
    failed: int = 0
    worst: str = ""

    def add(self, quantity: str, where: str, expected: float, actual: float) -> None:
        """Count one value pair; remember the worst (a NaN or inf mismatch is the worst)."""
        self.values += 1
        tol = tolerance(quantity)
        pair = f"{where}: {expected!r} -> {actual!r}"
        if not tol.holds(expected, actual):
            self.failed += 1
        if math.isfinite(expected) and math.isfinite(actual):
            d = tol.delta(expected, actual)
            rel = d / abs(expected) if expected else (math.inf if d else 0.0)
            self.abs = max(self.abs, d)
            if rel > self.rel:
                self.rel, self.worst = rel, pair
        elif not tol.holds(expected, actual):
            self.rel, self.worst = math.inf, pair


@dataclass
class Comparison:
    """What differs between two output folders: discrete mismatches and float deviations."""

    discrete: list[str] = field(default_factory=list)
    floats: dict[str, Deviation] = field(default_factory=dict)

    def value(self, quantity: str, where: str, expected: Any, actual: Any) -> None:
        """Compare one value: floats by tolerance, everything else exactly."""
        if _is_float(expected, actual):
            dev = self.floats.setdefault(quantity, Deviation())
            dev.add(quantity, where, float(expected), float(actual))
        elif expected != actual or type(expected) is not type(actual):
            self.discrete.append(f"{where}: {expected!r} -> {actual!r}")

    def problems(self) -> list[str]:
        """Every discrete mismatch, and every float quantity with values out of tolerance."""
        out = list(self.discrete[:20])
        if len(self.discrete) > 20:
            out.append(f"... and {len(self.discrete) - 20} more discrete mismatches")
        for q, d in sorted(self.floats.items()):
            if d.failed:
                out.append(f"{q}: {d.failed} of {d.values} values beyond {tolerance(q)} "
                           f"(largest abs {d.abs:.3g}, rel {d.rel:.3g}; worst {d.worst})")
        return out


def _is_float(a: Any, b: Any) -> bool:
    """Whether a pair is compared as floats: both numbers, one of them a float."""
    numbers = all(isinstance(v, int | float) and not isinstance(v, bool) for v in (a, b))
    return numbers and (isinstance(a, float) or isinstance(b, float))


def _cell(text: str) -> Any:
    """Read a CSV cell as int, float or (else) its text; integers stay discrete."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _flat(value: Any, path: str = "") -> Iterator[tuple[str, str, Any]]:
    """Leaves of a JSON value as ``(quantity path, exact path, value)``, indices as ``[]``."""
    if isinstance(value, dict):
        for k, v in value.items():
            if k not in VOLATILE:
                key = f"{path}.{k}" if path else str(k)
                for q, where, leaf in _flat(v, key):
                    yield q, where, leaf
    elif isinstance(value, list):
        for i, v in enumerate(value):
            for q, where, leaf in _flat(v, f"{path}[{i}]"):
                yield q.replace(f"{path}[{i}]", f"{path}[]", 1), where, leaf
        if not value:
            yield path, path, []
    else:
        yield path, path, value


def _compare_json(c: Comparison, pattern: str, name: str, a: Path, b: Path) -> None:
    left = {where: (q, v) for q, where, v in _flat(json.loads(a.read_text(encoding="utf-8")))}
    right = {where: v for _, where, v in _flat(json.loads(b.read_text(encoding="utf-8")))}
    for where in sorted(left.keys() ^ right.keys()):
        c.discrete.append(f"{name}: {where} only in {'expected' if where in left else 'actual'}")
    for where in sorted(left.keys() & right.keys()):
        q, v = left[where]
        c.value(f"{pattern}:{q}", f"{name}:{where}", v, right[where])


def _read_csv(path: Path) -> list[list[str]]:
    with path.open(newline="", encoding="utf-8") as f:
        return list(csv.reader(f))


def _compare_csv(c: Comparison, pattern: str, name: str, a: Path, b: Path) -> None:
    left, right = _read_csv(a), _read_csv(b)
    if not left or not right or left[0] != right[0] or len(left) != len(right):
        c.discrete.append(f"{name}: header or row count {left[:1]}/{len(left)} -> "
                          f"{right[:1]}/{len(right)}")
        return
    header = left[0]
    for k, (ra, rb) in enumerate(zip(left[1:], right[1:], strict=True), start=2):
        for col, va, vb in zip(header, ra, rb, strict=True):
            if col not in VOLATILE:
                c.value(f"{pattern}:{col}", f"{name}:{k}:{col}", _cell(va), _cell(vb))


def _compare_arrays(c: Comparison, quantity: str, where: str, a: Any, b: Any) -> None:
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype.kind != b.dtype.kind:
        c.discrete.append(f"{where}: {a.dtype}{a.shape} -> {b.dtype}{b.shape}")
    elif a.dtype.kind != "f":
        bad = np.flatnonzero(a.ravel() != b.ravel())
        if bad.size:
            c.discrete.append(f"{where}: {bad.size} values differ, first at flat index {bad[0]}")
    else:
        dev = c.floats.setdefault(quantity, Deviation())
        for i, (x, y) in enumerate(zip(a.ravel().tolist(), b.ravel().tolist(), strict=True)):
            dev.add(quantity, f"{where}[{i}]", x, y)


def _compare_file(c: Comparison, pattern: str, name: str, a: Path, b: Path) -> None:
    if not b.exists():
        c.discrete.append(f"{name}: missing")
    elif a.suffix == ".npy":
        _compare_arrays(c, pattern, name, np.load(a), np.load(b))
    elif a.suffix == ".parquet":
        ta, tb = pq.read_table(a), pq.read_table(b)
        if ta.column_names != tb.column_names:
            c.discrete.append(f"{name}: columns {ta.column_names} -> {tb.column_names}")
            return
        for col in ta.column_names:
            _compare_arrays(c, f"{pattern}:{col}", f"{name}:{col}",
                            ta.column(col).to_numpy(), tb.column(col).to_numpy())
    elif a.suffix == ".json":
        _compare_json(c, pattern, name, a, b)
    else:
        _compare_csv(c, pattern, name, a, b)


def compare(case: str, expected: Path, actual: Path) -> Comparison:
    """Compare ``actual``'s outputs of ``case`` with ``expected``'s, file by file."""
    c = Comparison()
    names = golden_files(case, expected)
    if not names:
        c.discrete.append(f"no golden files of {case} in {expected}")
    extra = sorted(set(golden_files(case, actual)) - set(names))
    c.discrete.extend(f"{n}: not in the golden files" for n in extra)
    for name, pattern in names.items():
        _compare_file(c, pattern, str(name), expected / name, actual / name)
    return c


def file_differences(expected: Path, actual: Path) -> str | None:
    """How ``actual`` differs from ``expected`` in any bit (wall-clock fields aside), or None."""
    if not (expected.exists() and actual.exists()):
        return "missing on one side"
    c = Comparison()
    _compare_file(c, "", expected.name, expected, actual)
    moved = [d for d in c.floats.values() if d.abs or d.rel or d.failed]  # failed: NaN, inf
    if not (c.discrete or moved):
        return None
    worst = max(moved, key=lambda d: d.rel, default=None)
    return "; ".join(c.discrete[:3] + ([worst.worst] if worst else []))


def bit_differences(case: str, expected: Path, actual: Path) -> list[str]:
    """Describe the files of ``case`` that differ in any bit: the same-machine check."""
    names = sorted(set(golden_files(case, expected)) | set(golden_files(case, actual)))
    return [f"{n}: {d}" for n in names
            if (d := file_differences(expected / n, actual / n)) is not None]


def golden_files(case: str, folder: Path) -> dict[Path, str]:
    """Map the compared files of ``case`` under ``folder`` (relative, sorted) to their pattern."""
    found = {p.relative_to(folder): pattern
             for pattern in FILES[case] for p in folder.glob(pattern)}
    return dict(sorted(found.items()))


def produce(case: str, out: Path, env: dict[str, str] | None = None,
            root: Path = ROOT, extra: tuple[str, ...] = ()) -> None:
    """Run ``case`` (with ``extra`` arguments) into the new folder ``out``, in a subprocess.

    The code is ``root``'s (first on ``PYTHONPATH``); ``env`` replaces the environment.
    """
    cmd = [sys.executable, "-m", "bridge.cli.main", *CASES[case], *extra, "--out", str(out)]
    run_env = dict(os.environ if env is None else env)
    run_env["PYTHONPATH"] = os.pathsep.join(
        p for p in (str(root), run_env.get("PYTHONPATH", "")) if p)
    done = subprocess.run(cmd, cwd=root, capture_output=True, text=True, timeout=900,
                          env=run_env)
    if done.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} exited {done.returncode}: {done.stderr[-2000:]}")


def record(cases: list[str]) -> None:
    """Re-record ``cases``' golden files (a deliberate change of outputs)."""
    for case in cases:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / case
            produce(case, out)
            target = GOLDEN / case
            shutil.rmtree(target, ignore_errors=True)
            for f in golden_files(case, out):
                (target / f).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(out / f, target / f)
        print(f"recorded {case}: {len(golden_files(case, target))} files")

