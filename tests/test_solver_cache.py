"""Compiled solvers: the same solutions as CasADi's virtual machine, compiled once, then loaded."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from flight import trajectory_solver
from flight.envelope import Envelope
from flight.routes import turn_route
from flight.solver_cache import cache_dir, compiled_nlpsol, solver_key
from flight.trajectory import TrajectoryGenerator
from flight.trajectory_settings import TrajectorySettings

ENV = Envelope("c172x-like", math.radians(30), math.radians(15), 25.0, 60.0, 35.0, 3.8)


def rosenbrock(a: float) -> dict[str, ca.SX]:
    """Make a small parametric NLP (Rosenbrock, one constraint), ``a`` baked into it."""
    x = ca.SX.sym("x", 2)
    p = ca.SX.sym("p")
    return {"x": x, "p": p, "f": (a - x[0]) ** 2 + p * (x[1] - x[0] ** 2) ** 2,
            "g": x[0] + x[1]}  # fmt: skip


OPTS = {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes"}}


def solve(f: ca.Function) -> dict[str, np.ndarray]:
    """Solve with fixed inputs; the outputs as arrays."""
    out = f(x0=[-1.0, 2.0], p=100.0, lbg=-1.0, ubg=1.5)
    return {k: np.asarray(v) for k, v in out.items()}


def test_compiled_solver_equals_the_virtual_machine_and_is_loaded_the_second_time(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    nlp = rosenbrock(1.0)
    plain = solve(ca.nlpsol("s", "ipopt", nlp, OPTS))
    first = solve(compiled_nlpsol("s", "ipopt", nlp, OPTS, tmp_path / "cache"))
    (path,) = (tmp_path / "cache").glob("s-*.casadi")
    stamp = path.stat().st_mtime_ns
    again = solve(compiled_nlpsol("s", "ipopt", rosenbrock(1.0), OPTS, tmp_path / "cache"))
    assert path.stat().st_mtime_ns == stamp  # loaded, not compiled and written again
    assert not list(work.iterdir())  # CasADi's sources and libraries left nothing here
    for k, v in plain.items():
        assert np.array_equal(v, first[k]), k
        assert np.array_equal(v, again[k]), k


def test_key_changes_with_the_problem_and_the_options() -> None:
    base = solver_key("s", "ipopt", rosenbrock(1.0), OPTS)
    assert base == solver_key("s", "ipopt", rosenbrock(1.0), OPTS)
    assert base != solver_key("s", "ipopt", rosenbrock(2.0), OPTS)
    assert base != solver_key("s", "ipopt", rosenbrock(1.0), OPTS | {"print_time": True})
    assert base != solver_key("s2", "ipopt", rosenbrock(1.0), OPTS)


def test_a_damaged_file_is_rebuilt(tmp_path: Path) -> None:
    nlp = rosenbrock(1.0)
    path = tmp_path / f"s-{solver_key('s', 'ipopt', nlp, OPTS)}.casadi"
    path.write_text("not a solver")
    got = solve(compiled_nlpsol("s", "ipopt", nlp, OPTS, tmp_path))
    assert np.array_equal(got["x"], solve(ca.nlpsol("s", "ipopt", nlp, OPTS))["x"])
    assert path.stat().st_size > 100


def test_cache_dir_follows_the_environment(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("UAVSEARCH_CACHE_DIR", str(tmp_path))
    assert cache_dir() == tmp_path
    monkeypatch.delenv("UAVSEARCH_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "uavsearch" / "ocp"


def test_compiled_generator_plans_the_same_references() -> None:
    # both generators start from solvers never used before: a fatrop solver's later solves
    # depend on the bound pattern of its first, and the per-process cache of built problems
    # would otherwise hand this test a solver other tests (test_trajectory.py) have used
    trajectory_solver._OCP_CACHE.clear()
    settings = TrajectorySettings(time_budget_s=2.0, bank_share=1.0)
    route = turn_route(np.asarray([0, 1, 0, -1, -1, 0, 1]), 250.0, 250.0 / 35.0)
    refs = []
    for s in (settings, dataclasses.replace(settings, compiled=True)):
        gen = TrajectoryGenerator(ENV, s)
        state, t0, out = np.array([0.0, 0.0, 0.0, 0.0, 35.0]), 0.0, []
        for i in range(5):
            ref = gen.plan(t0, *state, route)
            out.append(np.stack([ref.t, ref.east, ref.north, ref.bank, ref.airspeed]))
            t0 = float(route.time[i])
            p = ref.sample(t0)
            state = np.array([p["east"], p["north"], p["heading"], p["bank"], p["airspeed"]])
        refs.append(out)
    for a, b in zip(*refs, strict=True):
        assert np.array_equal(a, b), np.abs(a - b).max()
