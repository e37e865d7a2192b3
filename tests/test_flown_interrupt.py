"""A flown run stopped part way (Ctrl-C or an error) leaves every output of its finished steps.

Real JSBSim, CasADi and planner on a tiny scenario; the interrupt is a real KeyboardInterrupt
raised from the progress path after step ``K`` (where Ctrl-C lands in a run: the flight loop).
"""

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

import bridge.runners.flown as flight_run
from bridge.config.scenario import Scenario, load_scenario
from bridge.loop.closed_loop import StepEvent
from bridge.outputs.flight_files import FLIGHT_FILES
from bridge.outputs.run_folder import read_metrics

K = 2
"""Steps finished before the run is stopped."""


@pytest.fixture
def tiny(tmp_path: Path, tiny_flight_toml: Callable[..., str]) -> Scenario:
    path = tmp_path / "tiny.toml"
    path.write_text(tiny_flight_toml("tiny-stop", 6), encoding="utf-8")
    return load_scenario(path)


def _stop_after(k: int, exc: BaseException, monkeypatch: pytest.MonkeyPatch) -> None:
    """Make the flight loop raise ``exc`` from its progress call after step ``k``."""
    real = flight_run.fly_search

    def fly(*args: object, **kwargs: object) -> object:
        on_step = kwargs["progress"]

        def progress(ev: StepEvent) -> None:
            on_step(ev)  # type: ignore[operator]
            if ev.step == k:
                raise exc

        kwargs["progress"] = progress
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(flight_run, "fly_search", fly)


Reader = Callable[[Path], dict[str, NDArray[Any]]]


def _check_outputs(
    out: Path, status: str, read_tracks: Reader, plots: bool = True
) -> dict[str, object]:
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["status"] == status
    assert summary["steps_run"] == K
    flight = summary["flight"]
    assert flight["partial"] is True and flight["steps_flown"] == K
    assert "outputs_failed" not in flight
    assert flight["scheduled_visits"] == 2 * K
    assert flight["flight_time_s"] == pytest.approx(K * flight["dt_step_s"])
    for key, name in FLIGHT_FILES.items():
        if key == "tracks_png" and not plots:
            continue
        assert (out / name).stat().st_size > 0, name
    assert np.array_equal(read_metrics(out)["step"], np.arange(K + 1))
    assert np.load(out / "final_map.npy").shape == (4, 3)
    for kind in ("flown", "planned"):
        tracks = read_tracks(out / FLIGHT_FILES[kind])
        assert set(np.unique(tracks["vehicle_id"])) == {0, 1}
        end = K * flight["dt_step_s"]
        # K steps of samples and no more (the autopilot samples at a few Hz)
        assert tracks["time"].max() == pytest.approx(end, abs=0.25), kind
    return summary


def test_interrupt_after_k_steps_writes_every_output(
    tmp_path: Path, tiny: Scenario, monkeypatch: pytest.MonkeyPatch, read_tracks: Reader
) -> None:
    _stop_after(K, KeyboardInterrupt(), monkeypatch)
    with pytest.raises(KeyboardInterrupt):
        flight_run.run_flight(tiny, tmp_path / "run", progress=False, compare_grid=False)
    _check_outputs(tmp_path / "run", "interrupted", read_tracks)
    assert (tmp_path / "run" / "certainty.png").is_file()


def test_failure_after_k_steps_writes_every_output_and_the_error(
    tmp_path: Path, tiny: Scenario, monkeypatch: pytest.MonkeyPatch, read_tracks: Reader
) -> None:
    _stop_after(K, RuntimeError("a flight worker failed: boom"), monkeypatch)
    with pytest.raises(RuntimeError, match="boom"):
        flight_run.run_flight(tiny, tmp_path / "run", progress=False, plots=False)
    summary = _check_outputs(tmp_path / "run", "failed", read_tracks, plots=False)
    assert "boom" in str(summary["error"])
