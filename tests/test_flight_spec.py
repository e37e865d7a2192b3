"""The ``[flight]`` section: cells sized for the planning bank, team checks, one-line errors."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import pytest

from bridge.cli.main import main
from bridge.config.scenario import InputError, scenario_from_dict
from bridge.loop.preflight import preflight
from bridge.validation.turn_geometry import check_scenario
from flight.envelope import envelope_for
from flight.schedule import FLOWN_TRAJECTORY, planning_bank_rad, schedule_cell, smallest_cell
from flight.trajectory_settings import FlightLimits, TrajectorySettings

QUICKSTART = Path(__file__).resolve().parent.parent / "scenarios" / "quickstart.toml"


def _data(**flight: Any) -> dict[str, Any]:
    """Return the quickstart scenario as a dict, ``[flight]`` keys overridden (None drops one)."""
    with QUICKSTART.open("rb") as f:
        data = tomllib.load(f)
    section = dict(data["flight"])
    for key, value in flight.items():
        if value is None:
            section.pop(key, None)
        else:
            section[key] = value
    data["flight"] = section
    return data


def test_planning_bank_is_the_generators_share_of_the_usable_bank() -> None:
    env = envelope_for("c172x")
    limits = FlightLimits.from_envelope(env, FLOWN_TRAJECTORY)
    assert planning_bank_rad(env) == pytest.approx(limits.bank_max_rad, rel=1e-12)
    assert planning_bank_rad(env) < env.usable_bank_rad
    full = TrajectorySettings(bank_share=1.0)
    assert planning_bank_rad(env, full) == pytest.approx(env.usable_bank_rad)


def test_cells_are_sized_for_the_planning_bank_not_the_usable_one() -> None:
    # At 30 m/s and a 20-degree limit the turn (not the schedule lag) sets the cell size.
    v, bank = 30.0, math.radians(20.0)
    scenario = scenario_from_dict(_data(airspeed_mps=v, bank_limit_deg=20.0, cell_size_m=400.0))
    model = preflight(scenario).of("c172x")
    plan = planning_bank_rad(model.envelope)
    assert plan == pytest.approx(TrajectorySettings().bank_share * bank) == model.planning_bank_rad
    assert scenario.flight is not None
    need = max(smallest_cell(v, plan), schedule_cell(v, float(scenario.flight.tolerance_share)))
    assert need > smallest_cell(v, bank) + 20.0  # the planning bank matters here
    assert model.smallest_cell_m == pytest.approx(need, rel=1e-6)
    (check,) = check_scenario(scenario_from_dict(_data(
        airspeed_mps=v, bank_limit_deg=20.0, cell_size_m=400.0)))
    assert check.bank_deg == pytest.approx(math.degrees(plan))
    assert check.usable_bank_deg == pytest.approx(20.0)
    assert check.turn_cell_m == pytest.approx(smallest_cell(v, plan))
    assert check.min_cell_m == pytest.approx(need, rel=1e-6) and check.flyable
    # A cell the full usable bank would fly but the planned bank would not is refused.
    between = math.ceil(smallest_cell(v, bank)) + 10
    with pytest.raises(InputError, match=rf"flight.cell_size_m = {between}: expected at least "
                       rf"{math.ceil(need - 1e-6)} m") as err:
        preflight(scenario_from_dict(_data(airspeed_mps=v, bank_limit_deg=20.0,
                                           cell_size_m=between)))
    assert f"{math.degrees(plan):.1f} deg bank references are planned to" in str(err.value)


def _toml(tmp_path: Path, flight_lines: str = "", tail: str = "") -> Path:
    """Write the quickstart scenario with ``flight_lines`` set in ``[flight]`` and ``tail`` after.

    A ``key = value`` line replaces the quickstart's line for that key, others are added.
    """
    lines = QUICKSTART.read_text().splitlines()
    start = lines.index("[flight]") + 1
    for line in filter(None, flight_lines.splitlines()):
        key = line.split("=")[0].strip()
        same = [i for i in range(start, len(lines)) if lines[i].split("=")[0].strip() == key]
        if same:
            lines[same[0]] = line
        else:
            lines.insert(start, line)
    path = tmp_path / "bad.toml"
    path.write_text("\n".join(lines) + "\n" + tail)
    return path


@pytest.mark.parametrize(
    ("flight_lines", "tail", "expected"),
    [
        ('aircraft = "c999"', "", 'flight.aircraft = "c999": expected one of the models: '
         "c172x, t6texan2, T37 (tested), or another of the"),
        ('aircraft = "c172q"', "", "(closest: c172"),
        ("aircraft = 5", "", "flight.aircraft = 5: expected a JSBSim model name for every vehicle"),
        ("cell_size_m = 100.0", "", "flight.cell_size_m = 100.0: expected at least 191 m: the "
         "smallest cell in which c172x can fly"),
        ('cell_size_m = "big"', "", 'flight.cell_size_m = "big": expected the side of a cell in '
         "m, in (0, 10000]"),
        ("colour = 1", "", "flight.colour = 1: unknown key; accepted keys here: aircraft, "),
        ("airspeed_mps = -5.0", "", "flight.airspeed_mps = -5.0: expected a true airspeed in m/s "
         "in (0, 400]"),
        ("airspeed_mps = 60.0", "", "flight.airspeed_mps = 60.0: expected a speed in "
         "[25.84, 46.15] m/s for c172x"),
        ("bank_limit_deg = 60.0", "", "flight.bank_limit_deg = 60.0: expected at most 45.0 deg "
         "for c172x"),
        ("base_altitude_m = 9000", "", "flight.base_altitude_m = 9000: expected a base altitude "
         "at which c172x flies level at the step airspeeds"),
        ("bank_limit_deg = 95.0", "", "flight.bank_limit_deg = 95.0: expected a bank limit in "
         "degrees (0, 90)"),
        ("", "[flight.wind]\nspeed_mps = 5\nturbulence = \"gusty\"\n",
         'flight.wind.turbulence = "gusty": expected one of: "none", "light"'),
        ("", "[[flight.failures]]\nvehicle = 3\nstep = 2\n",
         "flight.failures[0].vehicle = 3: expected a vehicle id 0..2"),
        ("", "[[flight.failures]]\nvehicle = 1\nstep = 2\n[[flight.failures]]\nvehicle = 1\n"
         "step = 5\n", "flight.failures[1].vehicle = 1: expected one failure per vehicle"),
        ("", "[[flight.failures]]\nvehicle = 1\nstep = 999\n",
         "flight.failures[0].step = 999: expected a step 1..140 (steps)"),
        ("", "[[losses]]\nvehicle = 2\nstep = 3\n[[losses]]\nvehicle = 2\nstep = 4\n",
         "losses[1].vehicle = 2: expected each vehicle lost at most once"),
        ("", "[[losses]]\nvehicle = 0\nstep = 141\n", "losses[0].step = 141: expected a step "
         "1..140 (steps)"),
    ],
)
def test_bad_flight_sections_print_one_line_naming_field_value_and_accepted(
    flight_lines: str, tail: str, expected: str, tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = _toml(tmp_path, flight_lines, tail)
    assert main(["validate", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and err.startswith(f"error: {path}: "), err
    assert expected in err, err
    assert "more problem" not in err and "Traceback" not in err


def test_validate_reports_the_planning_bank_and_smallest_cell(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["validate", str(QUICKSTART)]) == 0
    out = capsys.readouterr().out
    plan = math.degrees(planning_bank_rad(envelope_for("c172x")))
    assert f"{plan:.1f}/45.0" in out
    assert "smallest flyable cell size for this team: 191 m" in out and "verdict: flyable" in out


def test_validate_refuses_a_grid_only_scenario(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(QUICKSTART.parent / "paper-greedy.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no [flight] section to validate; expected" in err


def test_view_without_a_display_says_how_to_open_the_recording(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import rerun as rr

    rec = rr.RecordingStream("uavsearch", recording_id="view-test")
    rec.save(str(tmp_path / "run.rrd"))
    rec.log("world/point", rr.Points3D([[0.0, 0.0, 0.0]]))
    rec.flush()
    rec.disconnect()  # a readable recording: view checks it before saying how to open it
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("no display found; open the recording with:")
    assert f"rerun {tmp_path / 'run.rrd'}" in out
    assert main(["view", str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no recording run.rrd here" in err


def _layer_answer(**flight: Any) -> str:
    """Run the pre-flight step on the quickstart with ``flight`` keys; "ok" or its message."""
    try:
        preflight(scenario_from_dict(_data(**flight)))
    except InputError as err:
        return str(err)
    return "ok"


def test_level_trim_answers_do_not_depend_on_what_was_trimmed_before() -> None:
    """c182 in 561 m cells at base 300 m: one answer, fresh or after trimming other altitudes."""
    from flight.envelope import trims_level_at

    c182 = {"aircraft": "c182", "cell_size_m": 561.0}
    trims_level_at.cache_clear()
    first = _layer_answer(**c182)
    trims_level_at.cache_clear()
    assert _layer_answer(**c182, base_altitude_m=500.0) == "ok"
    assert _layer_answer(**c182, base_altitude_m=400.0) == "ok"
    assert _layer_answer(**c182) == first
    assert "flight.base_altitude_m = 300.0: expected a base altitude at which c182" in first


@pytest.mark.parametrize(
    ("flight", "says"),
    [({"aircraft": "c182", "cell_size_m": 561.0}, "so at least about"),
     ({"base_altitude_m": 9000.0}, "so at most about")],
)
def test_a_refused_base_altitude_names_a_base_that_flies(flight: dict[str, Any], says: str) -> None:
    refused = _layer_answer(**flight)
    assert says in refused, refused
    named = float(refused.split(says)[1].split(" m")[0])
    assert _layer_answer(**(flight | {"base_altitude_m": named})) == "ok"
