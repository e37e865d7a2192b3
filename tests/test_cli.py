"""The uavsearch CLI end to end on small scenarios.

Run folder contents, bounds, determinism, interruption, errors and help.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bridge.cli.main import COMMANDS, main
from bridge.config.scenario import load_scenario
from bridge.outputs.run_folder import read_metrics, read_paths
from bridge.runners.grid import default_run_dir, run_grid
from planner.headings import DELTAS

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"

SMALL = """\
# A small test scenario: run with `uavsearch run small.toml`.
name = "small"
seed = 4
steps = 25

[area]
lx = 9
ly = 6
margin = 1

[sensor]
eta = 0.5
C = 0.1

[team]
count = 3
layout = "south-edge"

[strategy]
kind = "{kind}"

[[losses]]
vehicle = 1
step = 10
"""


def _small(tmp_path: Path, kind: str = "greedy") -> Path:
    path = tmp_path / f"small-{kind}.toml"
    path.write_text(SMALL.replace("{kind}", kind))
    return path


def test_run_writes_every_file_with_sane_values(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main(["run", str(_small(tmp_path)), "--out", str(out), "--quiet"]) == 0
    assert str(out) in capsys.readouterr().out
    for name in (
        "scenario.resolved.json",
        "metrics.csv",
        "paths.csv",
        "summary.json",
        "final_map.npy",
        "certainty.png",
        "paths.png",
    ):
        assert (out / name).is_file(), name
    for png in ("certainty.png", "paths.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    m = read_metrics(out)
    steps, n_cells, n = 25, 9 * 6, 3
    assert m["step"].tolist() == list(range(steps + 1))
    assert np.all(np.diff(m["total_uncertainty"]) <= 0)  # sensing never raises uncertainty
    assert m["total_uncertainty"][0] < n_cells  # start cells are scanned at t = 0
    np.testing.assert_allclose(m["certainty"], 1 - m["total_uncertainty"] / n_cells, atol=1e-12)
    assert np.all((m["fully_searched_cells"] >= 0) & (m["fully_searched_cells"] <= n_cells))
    # vehicle 1 is lost at step 10: absent from the team from step 10 on
    assert m["live_vehicles"][:10].tolist() == [n] * 10
    assert m["live_vehicles"][10:].tolist() == [n - 1] * (steps - 9)

    p = read_paths(out)
    assert p["step"].size == (steps + 1) * n
    order = np.lexsort((p["step"], p["vehicle_id"]))
    x, y, o, alive = (p[k][order].reshape(n, steps + 1) for k in ("x", "y", "heading", "alive"))
    assert np.all((x >= -1) & (x < 10) & (y >= -1) & (y < 7))  # inside area plus margin
    moved = alive[:, 1:].astype(bool)
    step_dx, step_dy = np.diff(x, axis=1), np.diff(y, axis=1)
    assert np.array_equal(step_dx[moved], DELTAS[o[:, 1:][moved], 0])  # one cell in the heading
    assert np.array_equal(step_dy[moved], DELTAS[o[:, 1:][moved], 1])
    assert alive[1, :10].all() and not alive[1, 10:].any()
    assert np.all(step_dx[1, 9:] == 0) and np.all(step_dy[1, 9:] == 0)  # a lost vehicle stays
    assert alive[[0, 2]].all()

    z = np.load(out / "final_map.npy")
    assert z.shape == (9, 6) and z.min() >= 0 and z.max() <= 1
    assert z.sum() == pytest.approx(m["total_uncertainty"][-1], abs=1e-9)

    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "complete" and s["steps_run"] == steps
    assert s["final_certainty"] == pytest.approx(m["certainty"][-1])
    assert set(s["steps_to_certainty"]) == {"50", "75", "90", "98"}
    for level, first in s["steps_to_certainty"].items():
        reached = np.flatnonzero(m["certainty"] >= int(level) / 100)
        assert first == (int(reached[0]) if reached.size else None)
    resolved = json.loads((out / "scenario.resolved.json").read_text())
    assert resolved["seed"] == 4 and resolved["resolved"]["n_vehicles"] == 3


def test_default_run_dir_is_runs_name_seed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _small(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(path), "--seed", "9", "--steps", "3", "--quiet", "--no-plots"]) == 0
    assert (tmp_path / "runs" / "small-9" / "summary.json").is_file()
    assert "runs/small-9" in capsys.readouterr().out
    assert default_run_dir(load_scenario(path)) == Path("runs") / "small-4"


def test_bounds_prints_the_golden_values(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bounds", str(SCENARIOS / "paper-greedy.toml")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["lower_bound_steps"] == 160  # Eq. 11: 400 cells * 6 scans / 15 vehicles
    assert f"{float(out['upper_bound_steps']):.4e}" == "1.9756e+34"  # Eq. 18, as printed


@pytest.mark.parametrize("kind", ["greedy", "random", "cooperative"])
def test_two_runs_with_one_seed_are_identical(tmp_path: Path, kind: str) -> None:
    path = _small(tmp_path, kind)
    outs = [tmp_path / f"a-{kind}", tmp_path / f"b-{kind}"]
    for out in outs:
        assert main(["run", str(path), "--out", str(out), "--quiet", "--no-plots"]) == 0
    for name in ("metrics.csv", "paths.csv", "summary.json"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name


def test_another_seed_gives_another_random_run(tmp_path: Path) -> None:
    path = _small(tmp_path, "random")
    for seed in ("1", "2"):
        main(
            [
                "run",
                str(path),
                "--seed",
                seed,
                "--out",
                str(tmp_path / seed),
                "--quiet",
                "--no-plots",
            ]
        )
    assert (tmp_path / "1" / "paths.csv").read_bytes() != (
        tmp_path / "2" / "paths.csv"
    ).read_bytes()


def test_interrupted_run_leaves_finished_steps_and_a_summary(tmp_path: Path) -> None:
    scenario = load_scenario(_small(tmp_path))
    out = tmp_path / "interrupted"

    def stop_after_7(step: int) -> None:
        if step == 7:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_grid(scenario, out, progress=False, plots=False, on_step=stop_after_7)
    m = read_metrics(out)
    assert m["step"].tolist() == list(range(8))
    assert read_paths(out)["step"].max() == 7
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["steps_run"] == 7
    assert s["final_certainty"] == pytest.approx(m["certainty"][-1])
    assert np.load(out / "final_map.npy").sum() == pytest.approx(m["total_uncertainty"][-1])


def test_failed_run_is_marked_failed(tmp_path: Path) -> None:
    scenario = load_scenario(_small(tmp_path))

    def fail(step: int) -> None:
        if step == 3:
            raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        run_grid(scenario, tmp_path / "failed", progress=False, plots=False, on_step=fail)
    s = json.loads((tmp_path / "failed" / "summary.json").read_text())
    assert s["status"] == "failed" and "disk full" in s["error"] and s["steps_run"] == 3


def test_bad_scenario_prints_one_line_and_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(SMALL.replace("{kind}", "greedy").replace("eta = 0.5", "eta = 2.0"))
    for command in ("run", "bounds"):
        assert (
            main(
                [command, str(path), "--out", str(tmp_path / "x")][
                    : 2 if command == "bounds" else 4
                ]
            )
            == 2
        )
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1
        assert "sensor.eta = 2.0" in err and "(0, 1]" in err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("workers", ["0", "65", "two"])
def test_workers_out_of_range_is_a_one_line_usage_error(
    tmp_path: Path, workers: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as info:
        main(["run", str(_small(tmp_path)), "--workers", workers, "--out", str(tmp_path / "x")])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "--workers" in err and "1..64" in err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("command", [c.name for c in COMMANDS])
def test_help_explains_every_command(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    spec = next(c for c in COMMANDS if c.name == command)
    assert f"usage: uavsearch {command}" in text
    assert spec.description.split()[0] in text and "examples:" in text


def test_top_level_help_lists_commands(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert all(c.name in text for c in COMMANDS)


def test_targets_are_reported(tmp_path: Path) -> None:
    path = tmp_path / "targets.toml"
    path.write_text(
        SMALL.replace("{kind}", "greedy")
        + "\n[targets]\ncells = [[1, 0], [4, 5]]\np_detect = 1.0\np_false_alarm = 0.0\n"
        + "confirm_belief = 0.4\n"
    )
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-plots"]) == 0
    rows = (out / "targets.csv").read_text().strip().splitlines()
    assert rows[0] == "target,x,y,first_confirmed_step,final_belief" and len(rows) == 3
    targets = json.loads((out / "summary.json").read_text())["targets"]
    assert targets["count"] == 2 and targets["false_confirmed_cells"] == 0
    # (1, 0) is vehicle 0's start cell, scanned at step 0: one sure detection (m_f = 0.5)
    assert targets["first_confirmed_step"][0] == 0
    belief = np.load(out / "final_belief.npy")
    assert belief.shape == (9, 6) and belief[1, 0] >= 0.5


@pytest.mark.parametrize(("lx", "ly"), [(400, 3), (3, 400)])
def test_maps_of_long_thin_areas_plot_without_warnings_at_a_bounded_size(
    tmp_path: Path, lx: int, ly: int
) -> None:
    """A 400 x 3 map once collapsed its axes (a warning, now an error); 3 x 400 was 460 in tall."""
    from PIL import Image

    from bridge.views.plots import MAP_HEIGHT_IN

    path = tmp_path / "thin.toml"
    path.write_text(f'name = "thin"\nsteps = 2\n[area]\nlx = {lx}\nly = {ly}\n[sensor]\n'
                    'eta = 0.5\nC = 0.02\n[team]\ncount = 1\nlayout = "south-edge"\n'
                    '[strategy]\nkind = "greedy"\n', encoding="utf-8")
    assert main(["run", str(path), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    with Image.open(tmp_path / "run" / "paths.png") as image:
        width, height = image.size
    assert width == 768 and height <= MAP_HEIGHT_IN[1] * 120
