"""Fuzz the scenario contract: mutated shipped scenarios exit 0, 1 or 2, in one line, in time.

Hypothesis mutates the shipped scenarios (``steps`` set to 3-5): values of other types and
out-of-range sizes, dropped and unknown keys, deep nesting, mask files of every kind, TOML or
JSON. Each case is run in-process through the CLI: grid scenarios with ``uavsearch run`` (a few
steps; plots for one case in 15), flight scenarios with ``uavsearch validate`` (the pre-flight
checks; JSBSim's measurements are cached across cases). The contract: exit 0; or 1 or 2 with one
``error:`` line, 2 naming the field (or the file) that is wrong; never a traceback, a
``MemoryError``, ``RecursionError`` or ``OverflowError``, a case over :data:`CASE_SECONDS` or a
peak memory over :data:`PEAK_BYTES`.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import resource
import shutil
import signal
import tempfile
import time
import tomllib
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from toml_writer import dump_toml

import bridge.config.budget as budget_module
from bridge.cli.main import main

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
GRID_BASES = ("paper-greedy", "paper-cooperative", "random", "lawnmower", "prior-regions",
              "prior-mask", "losses", "targets", "plan-ahead")
FLIGHT_BASES = ("quickstart", "flight-wind", "flight-failures", "flight-mixed", "paper-flight")
CASES = 400
"""Cases generated per run (at least 300)."""
CASE_SECONDS = 30
"""Time limit of one case (a refusal takes milliseconds, a grid run of 5 steps well under 3 s)."""
FUZZ_WORK_BUDGET = 3e10
"""The work budget the cases are checked against (about 3 s, :data:`~bridge.config.limits.
OPS_PER_SECOND`): the real one admits runs of many minutes (10**6 steps of a small grid), which
a fuzz case must not be; a case over it is refused, naming the field, as any other."""
PEAK_BYTES = 3 * 2**30
"""Largest peak resident memory of the test process (the run budget is 2 GiB)."""

SIZES = (0, 1, 2, 3, 7, 64, 1000, 10**5, 10**6, 10**7, 10**12, 10**30, -1)
SIZE_FIELDS = ("area.lx", "area.ly", "area.margin", "team.count", "steps", "seed",
               "learning.hidden", "learning.lm.window", "learning.n_train", "learning.n_eval",
               "learning.lm.iterations", "sensor.C", "sensor.eta")
FLIGHT_FIELDS = ("cell_size_m", "dt_step_s", "footprint_radius_m", "base_altitude_m",
                 "layer_spacing_m", "origin_lat", "origin_lon", "airspeed_mps", "bank_limit_deg",
                 "tolerance_share", "workers", "aircraft")
FLIGHT_VALUES = (0.0, -1.0, 1.0, 10.0, 89.999, 100.0, 1e6, 1e30, math.inf, math.nan, "pc7",
                 "T37", "nope", 3, True, [1, 2])
FIELD = re.compile(
    r"^error: .+?: ([A-Za-z_][\w.\[\]/ ()-]*? = |[A-Za-z_][\w.\[\]()-]*: required key|"
    r"[\w.\[\]]+ \(line \d+\): nested|[\w.\[\]()]+: nested|not valid (TOML|JSON)|"
    r"expected a table of keys|no \[flight\] section)"
)
"""A refusal names a field (``path = value: expected ...``), or says what is wrong with the file."""
BLOW_UPS = ("Traceback", "MemoryError", "RecursionError", "OverflowError")


class CaseTimeout(BaseException):
    """A case ran over its time limit (a BaseException, so the CLI's handlers let it through)."""


@contextlib.contextmanager
def time_limit(seconds: int) -> Iterator[None]:
    """Raise :class:`CaseTimeout` in the block after ``seconds`` of wall time."""
    def expire(signum: int, frame: FrameType | None) -> None:
        raise CaseTimeout(f"case ran over {seconds} s")

    old = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _base(name: str, steps: int) -> dict[str, Any]:
    """Read a shipped scenario with ``steps`` set and its mask path made absolute."""
    with (SCENARIOS / f"{name}.toml").open("rb") as f:
        data = tomllib.load(f)
    data["steps"] = steps
    if "prior_mask" in data.get("area", {}):
        data["area"]["prior_mask"] = str(SCENARIOS / data["area"]["prior_mask"])
    return data


def _paths(node: Any, where: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path (tables and lists) in a parsed scenario, the root excluded."""
    out: list[tuple[Any, ...]] = []
    items = node.items() if isinstance(node, dict) else (
        enumerate(node) if isinstance(node, list) else ())
    for key, value in items:
        out.append((*where, key))
        out += _paths(value, (*where, key))
    return out


def _parent(data: dict[str, Any], path: tuple[Any, ...]) -> Any:
    node: Any = data
    for key in path[:-1]:
        node = node[key]
    return node


def _set_dotted(data: dict[str, Any], dotted: str, value: Any) -> None:
    *tables, key = dotted.split(".")
    node = data
    for t in tables:
        if not isinstance(node.get(t), dict):
            node[t] = {}
        node = node[t]
    node[key] = value


def _nest(depth: int) -> Any:
    value: Any = 1
    for _ in range(depth):
        value = [value]
    return value


VALUES = st.one_of(
    st.integers(-3, 50), st.sampled_from([2**31, 2**63, 10**12, 10**30, -(10**30)]),
    st.floats(), st.sampled_from([0.0, -0.0, 1e-300, 1e300, math.inf, -math.inf, math.nan]),
    st.text(max_size=6), st.booleans(), st.lists(st.integers(-2, 5), max_size=3),
    st.dictionaries(st.text("abcxyz", min_size=1, max_size=3), st.integers(0, 3), max_size=2),
    st.integers(2, 40).map(_nest),
)


def _masks(folder: Path) -> list[Path]:
    """Mask files of every kind: good, not 0/1, strings, objects, wrong shape, FIFO, folder."""
    folder.mkdir()
    good = np.zeros((20, 20), dtype=np.int64)
    good[:5] = 1
    np.save(folder / "good.npy", good)
    np.save(folder / "half.npy", np.full((20, 20), 0.5))
    np.save(folder / "strings.npy", np.full((20, 20), "1"))
    np.save(folder / "objects.npy", np.array([[1, None]], dtype=object), allow_pickle=True)
    np.save(folder / "shape.npy", np.zeros((3, 4, 5)))
    (folder / "text.csv").write_text("a,b\n1,0\n")
    (folder / "empty.csv").write_text("")
    (folder / "bad.npy").write_bytes(b"\x93NUMPY garbage")
    os.mkfifo(folder / "fifo.npy")
    (folder / "dir.csv").mkdir()
    names = ["good.npy", "half.npy", "strings.npy", "objects.npy", "shape.npy", "text.csv",
             "empty.csv", "bad.npy", "fifo.npy", "dir.csv", "missing.csv"]
    return [folder / n for n in names] + [Path("/dev/zero"), SCENARIOS / "masks" / "coast.csv"]


@st.composite
def cases(draw: st.DrawFn, masks: list[Path]) -> tuple[dict[str, Any], str]:
    """Draw a mutated shipped scenario and the format to write it in (``toml`` or ``json``)."""
    flight = draw(st.integers(0, 6)) == 0
    data = _base(draw(st.sampled_from(FLIGHT_BASES if flight else GRID_BASES)),
                 draw(st.integers(3, 5)))
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["set", "set", "drop", "unknown", "nest", "size", "size",
                                   "mask", "flight", "learning", "table"]))
        paths = _paths(data)[::-1]  # hypothesis favours the first: start from the deepest
        if op in ("set", "drop", "nest", "table") and paths:
            path = draw(st.sampled_from(paths))
            parent = _parent(data, path)
            if op == "drop":
                del parent[path[-1]]
            elif op == "nest":
                parent[path[-1]] = _nest(draw(st.integers(5, 300)))
            elif op == "table":
                parent[path[-1]] = {"x": draw(VALUES)}
            else:
                parent[path[-1]] = draw(VALUES)
        elif op == "unknown":
            tables = [p for p in paths if isinstance(_parent(data, p)[p[-1]], dict)]
            node = _parent(data, tables[0])[tables[0][-1]] if tables and draw(st.booleans()) \
                else data
            node["zz_" + draw(st.text("abc", min_size=1, max_size=4))] = draw(VALUES)
        elif op == "size":
            _set_dotted(data, draw(st.sampled_from(SIZE_FIELDS)), draw(st.sampled_from(SIZES)))
        elif op == "mask":
            _set_dotted(data, "area.prior_mask", str(draw(st.sampled_from(masks))))
        elif op == "flight" and "flight" in data:
            data["flight"][draw(st.sampled_from(FLIGHT_FIELDS))] = draw(
                st.sampled_from(FLIGHT_VALUES))
        elif op == "learning":
            data["strategy"] = {"kind": "cooperative", "estimator": "learned"}
            data["learning"] = {"mode": draw(st.sampled_from(["cl", "dl", "ocl"])),
                                "n_train": 2, "n_eval": data.get("steps", 3)}
    return data, draw(st.sampled_from(["toml", "toml", "toml", "json"]))


def test_mutated_scenarios_keep_the_exit_contract(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(budget_module, "WORK_BUDGET", FUZZ_WORK_BUDGET)
    figures: Counter[str] = Counter()
    slowest: list[tuple[float, str, str]] = []  # (seconds, command, scenario), slowest first
    failures: list[str] = []  # command, scenario and message of each exit-1 case
    masks = _masks(tmp_path / "masks")

    @settings(max_examples=CASES, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(case=cases(masks), plots=st.integers(0, 14))
    def one(case: tuple[dict[str, Any], str], plots: int) -> None:
        data, kind = case
        work = Path(tempfile.mkdtemp(dir=tmp_path))
        path = work / f"s.{kind}"
        path.write_text(json.dumps(data) if kind == "json" else dump_toml(data))
        flown = isinstance(data.get("flight"), dict)
        argv = (["validate", str(path)] if flown else
                ["run", str(path), "--out", str(work / "out"), "--quiet"]
                + ([] if plots == 0 else ["--no-plots"]))
        out, err = io.StringIO(), io.StringIO()
        started = time.monotonic()
        try:
            with time_limit(CASE_SECONDS), contextlib.redirect_stdout(out), \
                    contextlib.redirect_stderr(err):
                status = main(argv)
        finally:
            shutil.rmtree(work, ignore_errors=True)
        took = time.monotonic() - started
        slowest.append((took, argv[0], json.dumps(data)[:400]))
        slowest.sort(reverse=True)
        del slowest[3:]
        text = err.getvalue()
        # A timeout raised inside a C call (a CasADi solve) can come back as an ordinary error.
        assert took < CASE_SECONDS, f"case ran over {CASE_SECONDS} s ({took:.1f} s): {argv} {text}"
        lines = text.strip().splitlines()
        figures["cases"] += 1
        figures["flight cases (validate)" if flown else "grid cases (run)"] += 1
        assert not any(b in text for b in BLOW_UPS), (argv, text)
        assert status in (0, 1, 2), (status, text)
        if status == 0:
            figures["ran" if not flown else "validated flyable"] += 1
        elif status == 1 and flown and not text:
            figures["validated not flyable"] += 1  # the verdict is on stdout
        else:
            assert len(lines) == 1 and lines[0].startswith("error: "), (argv, text)
            figures["refused (2)" if status == 2 else "failed (1)"] += 1
            if status == 1:
                failures.append(f"{argv[0]} {json.dumps(data)[:300]}: {text.strip()}")
            if status == 2:
                assert FIELD.match(lines[0]), lines[0]
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        assert peak < PEAK_BYTES, f"peak memory {peak / 2**30:.1f} GiB after {argv}"

    one()
    print("\nfuzz figures:", dict(figures))
    print("slowest cases:", *(f"{t:.1f} s {cmd} {text}" for t, cmd, text in slowest), sep="\n  ")
    assert figures["cases"] >= 300
    assert figures["refused (2)"] > 0 and figures["ran"] > 0
    assert figures["failed (1)"] == 0, (dict(figures), failures)
