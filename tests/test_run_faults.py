"""Faults around run folders: reruns, concurrent runs, signals, SIGKILL, unusable folders.

Each fault is tried as a user meets it: ``uavsearch run`` in a subprocess on a tiny grid
scenario, the signal sent after ``k`` steps are seen in ``metrics.csv``. :data:`SLOW_RUN`
wraps the real CLI with a sleep in each planner step (and, when asked, in the plotting), so a
signal lands at a known moment; nothing else is changed.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scaffold import cli, cli_env, grid_toml

from bridge.cli.main import main
from bridge.outputs.folder_lock import LOCK_NAME
from bridge.outputs.run_folder import read_metrics, read_paths

TINY = grid_toml("tiny", "{steps}", seed=4, count=2, C=0.1, extra="{extra}")

SLOW_RUN = """\
import sys, time
import planner.simulation as simulation
import bridge.runners.grid as grid

step_s, plot_s = float(sys.argv[1]), float(sys.argv[2])
world_step, plot_run = simulation.GridWorld.step, grid.plot_run


def slow_step(*args, **kwargs):
    time.sleep(step_s)
    return world_step(*args, **kwargs)


def slow_plot(path):
    time.sleep(plot_s)
    plot_run(path)


simulation.GridWorld.step, grid.plot_run = slow_step, slow_plot
from bridge.cli.main import main

sys.exit(main(sys.argv[3:]))
"""
"""The CLI with ``step_s`` s of sleep in every planner step and ``plot_s`` s before the plots."""


def _scenario(tmp_path: Path, steps: int = 6, extra: str = "") -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY.format(steps=steps, extra=extra), encoding="utf-8")
    return path




def _start(tmp_path: Path, args: list[str], step_s: float = 0.15,
           plot_s: float = 0.0) -> subprocess.Popen[str]:
    """Start ``uavsearch ARGS`` (slowed) in a subprocess."""
    script = tmp_path / "slow_run.py"
    script.write_text(SLOW_RUN, encoding="utf-8")
    return subprocess.Popen(
        [sys.executable, str(script), str(step_s), str(plot_s), *args], cwd=tmp_path,
        env=cli_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


def _wait_for(check: Any, proc: subprocess.Popen[str], timeout: float = 60.0) -> None:
    """Poll ``check()`` until true; fail if the process ends first or time runs out."""
    deadline = time.monotonic() + timeout
    while not check():
        if proc.poll() is not None:
            raise AssertionError(f"the run ended first: {proc.returncode} {proc.stderr.read()}")
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError("timed out waiting")
        time.sleep(0.02)


def _rows(out: Path) -> int:
    """Finished steps seen in ``metrics.csv`` (rows after the header)."""
    try:
        return max(0, len((out / "metrics.csv").read_text(encoding="utf-8").splitlines()) - 1)
    except OSError:
        return 0


def _summary(out: Path) -> dict[str, Any]:
    return json.loads((out / "summary.json").read_text(encoding="utf-8"))  # type: ignore[no-any-return]


def _finish(proc: subprocess.Popen[str]) -> tuple[int, str]:
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return cli(args, cwd)


def _assert_stopped_whole(out: Path, signal_name: str) -> dict[str, Any]:
    """Check an interrupted run: summary, every finished step's rows, end-of-run files."""
    s = _summary(out)
    assert s["status"] == "interrupted" and s["signal"] == signal_name
    m = read_metrics(out)
    assert m["step"].tolist() == list(range(len(m["step"])))
    assert s["steps_run"] == int(m["step"][-1])
    assert read_paths(out)["step"].max() == s["steps_run"]
    z = np.load(out / "final_map.npy")
    assert z.sum() == pytest.approx(m["total_uncertainty"][-1])
    for png in ("certainty.png", "paths.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"
    assert "outputs_missing" not in s and "outputs_failed" not in s and "outputs_pending" not in s
    assert not (out / LOCK_NAME).exists()
    assert not [p for p in out.iterdir() if ".tmp" in p.name]  # no temporary file left
    return s


# ----- the same folder twice ------------------------------------------------------------------


def test_same_out_twice_is_refused_and_leaves_the_first_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, out = _scenario(tmp_path), tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-plots"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    assert main(["run", str(path), "--out", str(out), "--quiet", "--steps", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f'error: --out {out}: the folder holds a run (summary.json status '
                   f'"complete"); choose a new folder, or add --force to clear it first']
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_force_clears_a_previous_run_but_never_other_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, out = _scenario(tmp_path), tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-plots"]) == 0
    (out / "run.rrd").write_bytes(b"a flown run's recording, stale")
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-plots", "--force",
                 "--steps", "3"]) == 0
    assert not (out / "run.rrd").exists()  # nothing of the old run is left beside the new one
    assert _summary(out)["steps_run"] == 3
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    capsys.readouterr()
    assert main(["run", str(path), "--out", str(mine), "--force", "--quiet"]) == 2
    assert "--force clears only run folders" in capsys.readouterr().err
    assert (mine / "notes.txt").read_text() == "keep me"


def test_default_folder_gets_a_new_suffix(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _scenario(tmp_path)
    monkeypatch.chdir(tmp_path)
    for _ in range(3):
        assert main(["run", str(path), "--quiet", "--no-plots"]) == 0
    runs = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert runs == ["tiny-4", "tiny-4-2", "tiny-4-3"]
    assert all(_summary(tmp_path / "runs" / r)["status"] == "complete" for r in runs)
    assert "wrote runs/tiny-4-3" in capsys.readouterr().out


# ----- unusable folders -----------------------------------------------------------------------


def _one_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --out "), err
    return err[0]


def test_unusable_output_folders_exit_2_naming_the_path(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _scenario(tmp_path)
    file = tmp_path / "afile"
    file.write_text("x")
    args = ["--quiet", "--no-plots"]
    assert main(["run", str(path), "--out", "", *args]) == 2
    assert "expected the name of a folder" in _one_error(capsys)
    assert main(["run", str(path), "--out", str(file), *args]) == 2
    assert f"{file}: is a file" in _one_error(capsys)
    assert main(["run", str(path), "--out", str(file / "sub" / "run"), *args]) == 2
    assert f"{file} is a file, not a folder" in _one_error(capsys)
    if os.geteuid() == 0:  # root writes through permissions: /sys refuses root too
        target, where = Path("/sys/uavsearch-run"), "/sys"
    else:
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o555)
        target, where = ro / "run", str(ro)
    assert main(["run", str(path), "--out", str(target), *args]) == 2
    line = _one_error(capsys)
    assert f"{target}: cannot create it in {where}" in line
    assert file.read_text() == "x"


# ----- two runs at once -----------------------------------------------------------------------


def test_a_second_run_into_a_folder_being_written_is_refused(tmp_path: Path) -> None:
    # 16 steps of 0.4 s: the second process has about 6 s to start while the first still writes
    # (with 8 steps of 0.15 s, a loaded machine let the first finish before the second looked).
    path, out = _scenario(tmp_path, steps=16), tmp_path / "run"
    first = _start(tmp_path, ["run", str(path), "--out", str(out), "--quiet", "--no-plots"],
                   step_s=0.4)
    try:
        _wait_for(lambda: _rows(out) >= 2, first)
        second = _run(["run", str(path), "--out", str(out), "--quiet", "--no-plots"], tmp_path)
    finally:
        status = _finish(first)[0]  # reaped even when the second run fails
    assert second.returncode == 2
    assert second.stderr.strip() == (f"error: --out {out}: another run (pid {first.pid}) is "
                                     "writing into it; wait for it to end or choose another folder")
    assert status == 0
    assert read_metrics(out)["step"].tolist() == list(range(17))  # one run's rows, in order
    assert _summary(out)["status"] == "complete"


def test_a_stale_lock_of_a_killed_run_is_taken_over(tmp_path: Path) -> None:
    path, out = _scenario(tmp_path), tmp_path / "run"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    out.mkdir()
    (out / LOCK_NAME).write_text(dead.stdout)  # a run killed before it wrote anything
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-plots"]) == 0
    assert _summary(out)["status"] == "complete" and not (out / LOCK_NAME).exists()


# ----- signals --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("sig", "k", "status"),
    [(signal.SIGTERM, 0, 143), (signal.SIGTERM, 3, 143), (signal.SIGINT, 2, 130)],
)
def test_signal_after_k_steps_keeps_every_finished_step(
    tmp_path: Path, sig: signal.Signals, k: int, status: int
) -> None:
    path, out = _scenario(tmp_path, steps=40), tmp_path / "run"
    proc = _start(tmp_path, ["run", str(path), "--out", str(out), "--quiet"])
    _wait_for(lambda: _rows(out) >= k + 1, proc)
    proc.send_signal(sig)
    code, err = _finish(proc)
    assert code == status
    how = "interrupted" if sig == signal.SIGINT else "stopped by SIGTERM"
    assert err.strip() == f"{how}: the finished steps are in {out}"
    s = _assert_stopped_whole(out, sig.name)
    assert k <= s["steps_run"] < 40


@pytest.mark.parametrize("second", [signal.SIGINT, signal.SIGTERM])
def test_a_second_signal_while_outputs_are_written_loses_nothing(
    tmp_path: Path, second: signal.Signals
) -> None:
    path, out = _scenario(tmp_path, steps=40), tmp_path / "run"
    proc = _start(tmp_path, ["run", str(path), "--out", str(out), "--quiet"], plot_s=1.0)
    _wait_for(lambda: _rows(out) >= 3, proc)
    proc.send_signal(signal.SIGINT)
    _wait_for(lambda: "outputs_pending" in _summary(out), proc)  # writing its outputs now
    proc.send_signal(second)
    proc.send_signal(second)
    code, err = _finish(proc)
    assert code == 130
    assert "stopping: writing the outputs" in err
    _assert_stopped_whole(out, "SIGINT")


def test_two_fast_ctrl_c_keep_the_outputs(tmp_path: Path) -> None:
    path, out = _scenario(tmp_path, steps=40), tmp_path / "run"
    proc = _start(tmp_path, ["run", str(path), "--out", str(out), "--quiet"])
    _wait_for(lambda: _rows(out) >= 2, proc)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    assert _finish(proc)[0] == 130
    _assert_stopped_whole(out, "SIGINT")


def test_sigkill_leaves_readable_rows_and_a_summary_saying_running(tmp_path: Path) -> None:
    path, out = _scenario(tmp_path, steps=40), tmp_path / "run"
    proc = _start(tmp_path, ["run", str(path), "--out", str(out), "--quiet"], step_s=0.1)
    _wait_for(lambda: _rows(out) >= 15, proc)
    proc.kill()
    proc.communicate(timeout=30)  # reaps it and closes its pipes
    s = _summary(out)
    assert s["status"] == "running" and s["pid"] == proc.pid and "started" in s
    m = read_metrics(out)  # every row written is whole: flushed per step
    assert m["step"].tolist() == list(range(len(m["step"]))) and len(m["step"]) >= 15
    assert 0 < s["steps_run"] <= m["step"][-1]  # refreshed as the run went
    assert (out / LOCK_NAME).read_text().strip() == str(proc.pid)
    again = _run(["run", str(path), "--out", str(out), "--quiet"], tmp_path)
    assert again.returncode == 2 and 'status "running"' in again.stderr
    forced = _run(["run", str(path), "--out", str(out), "--quiet", "--no-plots", "--force"],
                  tmp_path)
    assert forced.returncode == 0, forced.stderr  # the dead run's lock is taken over
    assert _summary(out)["status"] == "complete"


# ----- the whole team lost --------------------------------------------------------------------

ALL_LOST = """
[[losses]]
vehicle = 0
step = 2
[[losses]]
vehicle = 1
step = 3
"""


def test_a_grid_run_whose_team_is_all_lost_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, out = _scenario(tmp_path, steps=10, extra=ALL_LOST), tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-plots"]) == 0
    assert f"wrote {out} (every vehicle lost)" in capsys.readouterr().out
    s = _summary(out)
    assert s["status"] == "all-lost" and s["steps_run"] == 3 and s["final_live_vehicles"] == 0
    assert read_metrics(out)["live_vehicles"].tolist() == [2, 2, 1, 0]


def test_a_stop_whose_interrupt_was_swallowed_still_stops_at_the_next_step(
    tmp_path: Path,
) -> None:
    from bridge.config.scenario import load_scenario
    from bridge.process import StopHandler
    from bridge.runners.grid import run_grid

    scenario, out = load_scenario(_scenario(tmp_path, steps=20)), tmp_path / "run"
    with StopHandler():
        try:  # as CasADi does with a KeyboardInterrupt raised inside a solve
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)  # the handler runs here
        except KeyboardInterrupt:
            pass
        with pytest.raises(KeyboardInterrupt):
            run_grid(scenario, out, progress=False, plots=False)
    s = _summary(out)
    assert s["status"] == "interrupted" and s["signal"] == "SIGTERM" and s["steps_run"] == 0


WRAPPING_POLICY = """\
import os, signal, time


def wrap(obs, agent, rng):
    try:  # SIGTERM lands inside a call that turns its KeyboardInterrupt into another error
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5.0)
    except KeyboardInterrupt as err:
        raise RuntimeError("a native call failed: interrupted") from err
    return 1
"""


def test_a_stop_that_comes_back_as_another_error_ends_the_run_interrupted(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A binding may wrap the KeyboardInterrupt (CasADi's did): the run is still a stop."""
    modules = tmp_path / "modules"
    modules.mkdir()
    (modules / "uavsearch_test_wrapping_policy.py").write_text(WRAPPING_POLICY, encoding="utf-8")
    monkeypatch.syspath_prepend(str(modules))
    path = _scenario(tmp_path, steps=20)
    path.write_text(path.read_text(encoding="utf-8").replace(
        'kind = "greedy"', 'kind = "plugin"\nplugin = "bridge.env:PolicyStrategy"\n'
        'settings = { policy = "uavsearch_test_wrapping_policy:wrap" }'), encoding="utf-8")
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-plots"]) == 143
    assert "error" not in capsys.readouterr().err.lower()
    s = _summary(out)
    assert s["status"] == "interrupted" and s["signal"] == "SIGTERM" and "error" not in s
