"""A run that fails reaches the user as one ``error:`` line and an exit status, never a traceback.

Real JSBSim, CasADi and planner on tiny scenarios. The trim failure is real (a c172x asked to
fly level at 9000 m, which the ``[flight]`` schema lets through); the mid-run failure is a real
``RuntimeError`` raised from the flight loop's progress path after step ``K``, where an error
inside the loop (a failed flight worker) surfaces.
"""

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import bridge.cli.commands.run as run_command
import bridge.cli.main as cli
import bridge.runners.flown as flight_run
from bridge.cli.exits import EXIT_INTERRUPTED
from bridge.loop.closed_loop import StepEvent
from bridge.outputs.run_folder import read_metrics, read_paths

K = 2
"""Steps finished before the mid-run failure."""


@pytest.fixture
def write(tmp_path: Path, tiny_flight_toml: Callable[..., str]) -> Callable[..., Path]:
    """Write the tiny flown scenario (one worker), ``extra`` appended to [flight]; its path."""

    def make(extra: str = "") -> Path:
        path = tmp_path / "tiny.toml"
        text = tiny_flight_toml("tiny-fail", 5, flight="workers = 1\n" + extra)
        path.write_text(text, encoding="utf-8")
        return path

    return make


def _fail_after(k: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Make the real flight loop raise a RuntimeError from its progress call after step ``k``."""
    real = flight_run.fly_search

    def fly(*args: object, **kwargs: object) -> object:
        on_step = kwargs["progress"]

        def progress(ev: StepEvent) -> None:
            on_step(ev)  # type: ignore[operator]
            if ev.step == k:
                raise RuntimeError("a flight worker failed: boom")

        kwargs["progress"] = progress
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(flight_run, "fly_search", fly)


def _summary(out: Path) -> dict[str, object]:
    return json.loads((out / "summary.json").read_text(encoding="utf-8"))  # type: ignore[no-any-return]


def test_mid_run_failure_prints_one_line_and_keeps_the_finished_steps(
    tmp_path: Path,
    write: Callable[..., Path],
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.delenv(cli.DEBUG_ENV, raising=False)
    _fail_after(K, monkeypatch)
    out = tmp_path / "run"
    status = cli.main(["run", str(write()), "--out", str(out), "--quiet", "--no-plots"])
    assert status == cli.EXIT_FAILED == 1
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0] == (
        f"error: run failed: a flight worker failed: boom (the {K} finished steps are in {out}, "
        'summary.json status "failed")'
    )
    assert "Traceback" not in err
    summary = _summary(out)
    assert summary["status"] == "failed"
    assert summary["error"] == "RuntimeError: a flight worker failed: boom"
    assert summary["steps_run"] == K
    assert np.array_equal(read_metrics(out)["step"], np.arange(K + 1))


def test_debug_re_raises_with_the_traceback(
    tmp_path: Path, write: Callable[..., Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    _fail_after(K, monkeypatch)
    monkeypatch.delenv(cli.DEBUG_ENV, raising=False)
    args = ["run", str(write()), "--out", str(tmp_path / "a"), "--quiet", "--no-plots"]
    with pytest.raises(cli.RunFailed) as info:
        cli.main([*args, "--debug"])
    assert isinstance(info.value.__cause__, RuntimeError)  # the original error, chained
    monkeypatch.setenv(cli.DEBUG_ENV, "1")
    args[3] = str(tmp_path / "b")
    with pytest.raises(cli.RunFailed):
        cli.main(args)
    assert _summary(tmp_path / "b")["status"] == "failed"


def test_layers_too_high_to_fly_are_refused_before_anything_runs(
    tmp_path: Path,
    write: Callable[..., Path],
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """An altitude the aircraft cannot fly level at is bad input, refused before the run.

    One line names the field, the value and the highest that flies; exit 2, no run folder.
    """
    monkeypatch.delenv(cli.DEBUG_ENV, raising=False)
    out = tmp_path / "run"
    path = write("base_altitude_m = 9000\n")
    status = cli.main(["run", str(path), "--out", str(out), "--quiet", "--no-plots"])
    assert status == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    line = lines[0]
    assert "flight.base_altitude_m = 9000: expected a base altitude at which c172x flies" in line
    assert "so at most about" in line
    assert not out.exists()


def test_bad_input_still_exits_2_and_help_documents_debug(
    tmp_path: Path, write: Callable[..., Path], capsys: pytest.CaptureFixture[str]
) -> None:
    path = write("airspeed_mps = 500\n")
    assert cli.main(["run", str(path), "--out", str(tmp_path / "run")]) == cli.EXIT_USAGE == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "airspeed_mps" in err[0]
    assert not (tmp_path / "run").exists()  # refused before anything was written
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    text = capsys.readouterr().out
    assert "--debug" in text and "UAVSEARCH_DEBUG=1" in text and "130" in text


def test_flown_interrupt_exits_130(
    tmp_path: Path,
    write: Callable[..., Path],
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    real = flight_run.fly_search

    def fly(*args: object, **kwargs: object) -> object:
        on_step = kwargs["progress"]

        def progress(ev: StepEvent) -> None:
            on_step(ev)  # type: ignore[operator]
            if ev.step == 1:
                raise KeyboardInterrupt

        kwargs["progress"] = progress
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(flight_run, "fly_search", fly)
    out = tmp_path / "run"
    status = cli.main(["run", str(write()), "--out", str(out), "--quiet", "--no-plots"])
    assert status == EXIT_INTERRUPTED == 130
    assert capsys.readouterr().err.strip() == f"interrupted: the finished steps are in {out}"
    assert _summary(out)["status"] == "interrupted"


def test_grid_run_failure_is_one_line_too(
    tmp_path: Path,
    tiny_flight_toml: Callable[..., str],
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import bridge.runners.grid as grid_run

    real = grid_run.run_search

    def failing(*args: object, **kwargs: object) -> object:
        for record in real(*args, **kwargs):  # type: ignore[arg-type]
            yield record
            if record.step == K:
                raise ValueError("map went negative")

    monkeypatch.setattr(grid_run, "run_search", failing)
    monkeypatch.delenv(cli.DEBUG_ENV, raising=False)
    path = tmp_path / "grid.toml"
    path.write_text(tiny_flight_toml("tiny-fail", 5).split("[flight]")[0], encoding="utf-8")
    out = tmp_path / "run"
    assert cli.main(["run", str(path), "--out", str(out), "--quiet", "--no-plots"]) == 1
    assert capsys.readouterr().err == (
        f"error: run failed: ValueError: map went negative (the {K} finished steps are in "
        f'{out}, summary.json status "failed")\n'
    )
    assert _summary(out)["status"] == "failed"
    assert np.array_equal(read_metrics(out)["step"], np.arange(K + 1))


def test_flight_that_fails_while_its_aircraft_start_leaves_a_readable_folder_and_one_line(
    tmp_path: Path,
    write: Callable[..., Path],
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """A trim failure at the start ends the run with one line and a readable folder.

    The failure is injected in this process's share; the worker process starts for real and
    must be stopped.
    """
    from flight.models import TrimError
    from flight.vehicle import VehicleStack

    def no_trim(self: VehicleStack, *args: object, **kwargs: object) -> None:
        raise TrimError("JSBSim could not trim 'c172x' level (injected)")

    # The stack a flight starts, not Aircraft.trim: pre-flight trims too (its answers are
    # cached per process), so patching the aircraft made this test depend on the tests before.
    monkeypatch.setattr(VehicleStack, "__init__", no_trim)
    monkeypatch.delenv(cli.DEBUG_ENV, raising=False)
    out = tmp_path / "run"
    path = write("")
    status = cli.main(["run", str(path), "--out", str(out), "--quiet", "--workers", "2"])
    assert status == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines  # no warnings from plotting an empty run
    assert lines[0].startswith("error: run failed: JSBSim could not trim 'c172x' level"), lines[0]
    assert "airspeed_mps or base_altitude_m" in lines[0]  # what to change
    assert lines[0].endswith(f'(no step finished; run folder {out}, summary.json status "failed")')
    assert _summary(out)["status"] == "failed"
    paths = read_paths(out)
    assert all(col.size == 0 for col in paths.values())


def test_a_trim_failure_is_recognised_by_its_type_not_its_text(tmp_path: Path) -> None:
    """The trim hint follows a TrimError, raised itself or as a cause, and nothing else."""
    from flight.models import TrimError

    hint = "the [flight] airspeed_mps or base_altitude_m is outside what the model trims"
    trim = TrimError("JSBSim could not trim 'c172x' level at 9000 m")
    assert hint in str(run_command.run_failure(trim, tmp_path))
    try:
        raise RuntimeError("vehicle 3 failed to start") from trim
    except RuntimeError as wrapped:
        assert hint in str(run_command.run_failure(wrapped, tmp_path))
    lookalike = RuntimeError("the planner could not trim its list")
    assert hint not in str(run_command.run_failure(lookalike, tmp_path))
