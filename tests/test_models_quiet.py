"""JSBSim stays quiet: loading, trimming and flying an aircraft print nothing and write no files."""

from __future__ import annotations

from pathlib import Path

import pytest

from flight.aircraft import Aircraft
from flight.local_frame import LocalFrame
from flight.models import make_fdm


@pytest.mark.parametrize("model", ["c172x", "c172p"])  # c172p declares a CSV <output>
def test_making_and_flying_an_aircraft_prints_nothing(
    model: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)  # JSBSim writes declared outputs relative to the working dir
    capfd.readouterr()
    plane = Aircraft(model, LocalFrame(47.3977, 8.5456, 0.0))
    plane.trim(0.0, 0.0, 300.0, 0.0, 35.0)
    for _ in range(60):
        plane.step()
    out, err = capfd.readouterr()
    assert (out, err) == ("", ""), f"JSBSim printed: stdout {out!r}, stderr {err!r}"
    assert list(tmp_path.iterdir()) == []


def test_unknown_model_raises_without_printing(capfd: pytest.CaptureFixture[str]) -> None:
    capfd.readouterr()
    with pytest.raises(ValueError, match="unknown aircraft model 'c999'"):
        make_fdm("c999")
    assert capfd.readouterr() == ("", "")
