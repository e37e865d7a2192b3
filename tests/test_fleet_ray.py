"""A flown run's fleet on Ray actors: the same flight as on processes, errors in their type.

Real Ray (one local session of two CPUs for the module, as ``uavsearch run --executor ray``
starts it), JSBSim, CasADi and planner on the tiny flown search of ``conftest``. The SIGTERM test
runs ``uavsearch run --executor ray`` in a subprocess that joins this module's session
(``--address``), so the module still starts Ray once. ``uavsearch run`` refuses the Ray options
where they cannot apply, in one line.
"""

from __future__ import annotations

import json
import os
import signal
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from types import ModuleType

import pytest
from golden_compare import file_differences
from scaffold import start_cli
from test_fleet import _setup

from bridge.config.scenario import load_scenario
from bridge.outputs.flight_files import FLIGHT_FILES
from bridge.runners.flown import run_flight
from flight.fleet import Executor, Fleet
from flight.models import TrimError
from flight.worker_protocol import WorkerTraceback

ROOT = Path(__file__).resolve().parents[1]
COMPARED = ("metrics.csv", "paths.csv", "scheduled.csv", "final_map.npy", "summary.json",
            FLIGHT_FILES["flown"], FLIGHT_FILES["planned"])
"""A run folder's files compared bit for bit (``summary.json`` without its timing)."""


@pytest.fixture(scope="module")
def ray_on() -> Iterator[ModuleType]:
    """One local Ray session of two CPUs for the module, started the way runs start it."""
    pytest.importorskip("ray")
    from bridge.runners.executors import ray_session

    with ray_session(2) as ray:
        yield ray


def test_ray_actors_fly_the_run_bit_for_bit(
    ray_on: ModuleType, tmp_path: Path, tiny_flight_toml: Callable[..., str],
) -> None:
    """3 aircraft on 2 workers (this process 1, the actor 2), against processes and 1 worker."""
    path = tmp_path / "tiny.toml"
    path.write_text(tiny_flight_toml("tiny-ray", 3, 4, seed=3, count=3, lx=5), encoding="utf-8")
    sc = load_scenario(path)
    cases: tuple[tuple[str, int, Executor], ...] = (
        ("ray", 2, "ray"), ("local", 2, "local"), ("one", 1, "local"))
    runs = {
        name: run_flight(sc, tmp_path / name, progress=False, plots=False, recording=False,
                         workers=workers, executor=executor).out
        for name, workers, executor in cases
    }
    ray_out = runs["ray"]
    ray_summary = json.loads((ray_out / "summary.json").read_text(encoding="utf-8"))
    timing = ray_summary["flight"]["timing"]
    assert timing["executor"] == "ray" and timing["workers"] == 2.0
    assert ray_summary["flight"]["fallbacks"]["solves"] == 3 * 3  # the actor's counters came back
    for other in ("local", "one"):
        out = runs[other]
        summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
        assert summary["flight"]["timing"]["executor"] == "local"
        problems = {name: d for name in COMPARED
                    if (d := file_differences(out / name, ray_out / name)) is not None}  # fmt: skip
        assert not problems, f"on Ray actors against {other}: {problems}"


def test_an_actor_that_cannot_trim_stops_the_fleet_with_a_trim_error(ray_on: ModuleType) -> None:
    """Vehicle 0 is the actor's (this process keeps the last share) and fails to trim."""
    with pytest.raises(TrimError, match="could not trim 'c172x'") as info:
        Fleet([_setup(0, 5.0), _setup(1, 50.0)], workers=2, executor="ray")
    assert info.value.__notes__ == ["raised in a flight worker during its start"]
    assert isinstance(info.value.__cause__, WorkerTraceback)
    assert "TrimError" in str(info.value.__cause__)  # the actor's own traceback
    deadline = time.monotonic() + 30  # the failed fleet's actor was killed: its CPU comes back
    while ray_on.available_resources().get("CPU", 0.0) < 2.0:
        assert time.monotonic() < deadline, "the failed fleet left its actor running"
        time.sleep(0.1)


def test_sigterm_to_a_run_on_ray_actors_keeps_its_outputs_and_stats(
    ray_on: ModuleType, tmp_path: Path, tiny_flight_toml: Callable[..., str],
) -> None:
    """SIGTERM to ``uavsearch run --executor ray``'s process group after two steps."""
    path, out = tmp_path / "tiny.toml", tmp_path / "run"
    path.write_text(tiny_flight_toml("tiny-ray-term", 40), encoding="utf-8")
    address = ray_on.get_runtime_context().gcs_address
    proc = start_cli(["run", str(path), "--out", str(out), "--quiet", "--no-plots", "--workers",
                      "2", "--executor", "ray", "--address", address], tmp_path,
                     start_new_session=True)
    deadline = time.monotonic() + 120
    metrics = out / "metrics.csv"
    while not (metrics.exists() and len(metrics.read_text().splitlines()) >= 2 + 2):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no steps flown"
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert err.strip().splitlines()[-1] == f"stopped by SIGTERM: the finished steps are in {out}"
    s = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    steps = s["steps_run"]
    assert s["status"] == "interrupted" and steps >= 2 and s["flight"]["steps_flown"] == steps
    assert "outputs_missing" not in s and "outputs_failed" not in s
    assert s["flight"]["timing"]["executor"] == "ray"
    # both aircraft's counters (the actor's too); a step cut short may have been solved
    assert 2 * steps <= s["flight"]["fallbacks"]["solves"] <= 2 * (steps + 1)
    assert (out / FLIGHT_FILES["flown"]).stat().st_size > 0


@pytest.mark.parametrize(("args", "said"), [
    (["scenarios/paper-greedy.toml", "--executor", "ray"],
     "error: --executor ray: scenarios/paper-greedy.toml has no [flight] section; a grid-only "
     "run is one process (Ray actors fly the aircraft of flown runs; uavsearch experiment "
     "--executor ray spreads whole runs)"),
    (["scenarios/quickstart.toml", "--address", "10.0.0.1:6379"],
     "error: --address 10.0.0.1:6379: only used with --executor ray"),
])
def test_run_refuses_ray_options_it_cannot_use_in_one_line(
    args: list[str], said: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from bridge.cli.main import main

    monkeypatch.chdir(ROOT)
    out = tmp_path / "run"
    assert main(["run", *args, "--out", str(out)]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [said]
    assert not out.exists()
