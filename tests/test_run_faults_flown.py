"""Faults of flown runs: SIGTERM part way keeps tracks and recording; a team all lost says so.

Real JSBSim, CasADi and planner on the tiny flown search of ``conftest``; the signal is a real
SIGTERM sent to ``uavsearch run`` in a subprocess once ``metrics.csv`` shows ``K`` steps.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from bridge.config.scenario import load_scenario
from bridge.outputs.flight_files import FLIGHT_FILES
from bridge.outputs.run_folder import read_metrics
from bridge.runners.flown import run_flight
from bridge.views.recording import check_recording

ROOT = Path(__file__).resolve().parents[1]
K = 2
"""Steps seen finished before the signal."""

BOTH_LOST = """
[[losses]]
vehicle = 0
step = 2
[[losses]]
vehicle = 1
step = 2
"""


@pytest.mark.parametrize("workers", [1, 2])
def test_sigterm_mid_flight_keeps_tracks_and_recording(
    tmp_path: Path, tiny_flight_toml: Callable[..., str],
    read_tracks: Callable[[Path], dict[str, NDArray[Any]]], workers: int,
) -> None:
    """SIGTERM to the run (one process), or to its whole process group (with a worker)."""
    path, out = tmp_path / "tiny.toml", tmp_path / "run"
    path.write_text(tiny_flight_toml("tiny-term", 40), encoding="utf-8")
    exe = Path(sys.executable).with_name("uavsearch")
    proc = subprocess.Popen([str(exe), "run", str(path), "--out", str(out), "--quiet",
                             "--workers", str(workers)],
                            env={**os.environ, "PYTHONPATH": str(ROOT)}, cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + 120
    metrics = out / "metrics.csv"
    while not (metrics.exists() and len(metrics.read_text().splitlines()) >= K + 2):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no steps flown"
        time.sleep(0.05)
    if workers == 1:
        proc.send_signal(signal.SIGTERM)
    else:  # what a batch scheduler does: the whole group, flight workers included
        os.killpg(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert err.strip().splitlines()[-1] == f"stopped by SIGTERM: the finished steps are in {out}"
    s = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert s["status"] == "interrupted" and s["signal"] == "SIGTERM"
    steps = s["steps_run"]
    assert steps >= K and s["flight"]["partial"] is True and s["flight"]["steps_flown"] == steps
    assert "outputs_missing" not in s and "outputs_failed" not in s
    assert read_metrics(out)["step"].tolist() == list(range(steps + 1))
    for kind in ("flown", "planned"):
        tracks = read_tracks(out / FLIGHT_FILES[kind])
        end = steps * s["flight"]["dt_step_s"]
        assert abs(float(tracks["time"].max()) - end) <= 0.25, kind
    assert check_recording(out / FLIGHT_FILES["recording"]).startswith("tiny-term-seed5-")
    for png in (FLIGHT_FILES["tracks_png"], "certainty.png", "paths.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"


def test_a_flown_team_all_lost_ends_all_lost(
    tmp_path: Path, tiny_flight_toml: Callable[..., str]
) -> None:
    path = tmp_path / "lost.toml"
    path.write_text(tiny_flight_toml("tiny-lost", 6) + BOTH_LOST, encoding="utf-8")
    result = run_flight(load_scenario(path), tmp_path / "run", progress=False, plots=False,
                        recording=False)
    s = json.loads((tmp_path / "run" / "summary.json").read_text(encoding="utf-8"))
    assert result.summary["status"] == "all-lost"
    assert s["status"] == "all-lost" and s["steps_run"] == 2 and s["final_live_vehicles"] == 0
    assert np.array_equal(read_metrics(tmp_path / "run")["live_vehicles"], [2, 2, 0])
