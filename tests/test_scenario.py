"""Scenario schema: good files load with derived objects; every bad input is refused in one line."""

from __future__ import annotations

import copy
import json
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any, get_args

import numpy as np
import pytest

from bridge.config.scenario import InputError, LayoutName, load_scenario, scenario_from_dict

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"

BASE: dict[str, Any] = {
    "name": "t",
    "steps": 10,
    "area": {"lx": 12, "ly": 8, "margin": 1},
    "sensor": {"eta": 0.5, "C": 0.02},
    "team": {"count": 4, "layout": "south-edge"},
    "strategy": {"kind": "greedy"},
}


def _with(change: Callable[[dict[str, Any]], object]) -> dict[str, Any]:
    data = copy.deepcopy(BASE)
    change(data)
    return data


def _starts(*states: dict[str, Any]) -> Callable[[dict[str, Any]], object]:
    def change(d: dict[str, Any]) -> None:
        d["team"] = {"starts": list(states)}

    return change


BAD: list[tuple[str, Callable[[dict[str, Any]], object], str, str]] = [
    # id, change, field path named, a word of what is accepted
    ("unknown key", lambda d: d["sensor"].update(etta=0.5), "sensor.etta", "accepted keys"),
    ("unknown top-level key", lambda d: d.update(stepz=3), "stepz", "accepted keys"),
    ("unknown section", lambda d: d.update(radar={"x": 1}), "radar", "accepted keys"),
    ("wrong type str for int", lambda d: d["area"].update(lx="12"), "area.lx", "integer"),
    ("wrong type bool for int", lambda d: d["area"].update(ly=True), "area.ly", "integer"),
    ("wrong type str for float", lambda d: d["sensor"].update(eta="0.5"), "sensor.eta", "(0, 1]"),
    ("wrong type table", lambda d: d.update(sensor=0.5), "sensor",
     "keys eta, sweep_width_m, fov_deg, C"),
    ("missing key", lambda d: d["sensor"].pop("C"), "sensor.C", "[1e-100, 1)"),
    ("eta zero", lambda d: d["sensor"].update(eta=0.0), "sensor.eta", "(0, 1]"),
    ("eta above one", lambda d: d["sensor"].update(eta=1.5), "sensor.eta", "(0, 1]"),
    ("eta negative", lambda d: d["sensor"].update(eta=-0.1), "sensor.eta", "(0, 1]"),
    ("C zero", lambda d: d["sensor"].update(C=0.0), "sensor.C", "[1e-100, 1)"),
    ("C one", lambda d: d["sensor"].update(C=1.0), "sensor.C", "[1e-100, 1)"),
    ("steps zero", lambda d: d.update(steps=0), "steps", "1..1000000"),
    ("margin negative", lambda d: d["area"].update(margin=-1), "area.margin", "0..1000"),
    (
        "start east of the area",
        _starts({"x": 3, "y": 2, "heading": "N"}, {"x": 12, "y": 2, "heading": "N"}),
        "team.starts[1]",
        "inside the area",
    ),
    (
        "start in the margin",
        _starts({"x": 3, "y": -1, "heading": "N"}),
        "team.starts[0]",
        "inside the area",
    ),
    (
        "start outside the viable set",
        lambda d: (d["area"].update(margin=0), _starts({"x": 5, "y": 0, "heading": "S"})(d)),
        "team.starts[0]",
        "viable",
    ),
    (
        "first move leaves the viable set",
        _starts({"x": 5, "y": 0, "heading": "S"}),
        "team.first_move",
        "viable",
    ),
    ("heading name", _starts({"x": 5, "y": 3, "heading": "Q"}), "team.starts[0].heading", "NW"),
    ("heading index", _starts({"x": 5, "y": 3, "heading": 8}), "team.starts[0].heading", "0..7"),
    (
        "layout and starts",
        lambda d: d["team"].update(starts=[{"x": 1, "y": 1, "heading": 0}]),
        "team.layout/starts",
        "exactly one",
    ),
    (
        "count disagrees",
        lambda d: (_starts({"x": 5, "y": 3, "heading": 0})(d), d["team"].update(count=3)),
        "team.count",
        "number of starts",
    ),
    ("unknown layout", lambda d: d["team"].update(layout="circle"), "team.layout", "south-edge"),
    ("unknown strategy", lambda d: d["strategy"].update(kind="smart"), "strategy.kind", "greedy"),
    (
        "unknown estimator",
        lambda d: d["strategy"].update(kind="cooperative", estimator="psychic"),
        "strategy.estimator",
        "uniform",
    ),
    (
        "estimator without cooperative",
        lambda d: d["strategy"].update(estimator="alone"),
        "strategy.estimator",
        "cooperative",
    ),
    (
        "unknown tie break",
        lambda d: d["strategy"].update(tie_break="last"),
        "strategy.tie_break",
        "first",
    ),
    (
        "plan ahead zero",
        lambda d: d["strategy"].update(plan_ahead=0),
        "strategy.plan_ahead",
        "1..4",
    ),
    ("unknown first move", lambda d: d["team"].update(first_move="b"), "team.first_move", '"l"'),
    (
        "loss of an unknown vehicle",
        lambda d: d.update(losses=[{"vehicle": 4, "step": 3}]),
        "losses[0].vehicle",
        "0..3",
    ),
    (
        "loss after the last step",
        lambda d: d.update(losses=[{"vehicle": 1, "step": 11}]),
        "losses[0].step",
        "1..10",
    ),
    (
        "vehicle lost twice",
        lambda d: d.update(losses=[{"vehicle": 1, "step": 2}, {"vehicle": 1, "step": 5}]),
        "losses[1].vehicle",
        "at most once",
    ),
    (
        "prior rectangle outside",
        lambda d: d["area"].update(prior=[{"x_min": 2, "x_max": 12, "y_min": 0, "y_max": 1}]),
        "area.prior[0]",
        "inside",
    ),
    (
        "prior rectangle reversed",
        lambda d: d["area"].update(prior=[{"x_min": 5, "x_max": 2, "y_min": 0, "y_max": 1}]),
        "area.prior[0]",
        "x_min <=",
    ),
    (
        "prior value below C",
        lambda d: d["area"].update(
            prior=[{"x_min": 0, "x_max": 2, "y_min": 0, "y_max": 1, "value": 0.01}]
        ),
        "area.prior[0].value",
        "[C, 1]",
    ),
    (
        "missing mask file",
        lambda d: d["area"].update(prior_mask="no-such.csv"),
        "area.prior_mask",
        "existing file",
    ),
    (
        "target outside",
        lambda d: d.update(targets={"cells": [[1, 1], [3, 8]]}),
        "targets.cells[1]",
        "0 <= y < 8",
    ),
    ("no targets", lambda d: d.update(targets={"cells": []}), "targets.cells", "non-empty"),
    (
        "false alarms beat detections",
        lambda d: d.update(targets={"cells": [[1, 1]], "p_detect": 0.3, "p_false_alarm": 0.4}),
        "targets.p_detect",
        "p_false_alarm",
    ),
    ("bad name", lambda d: d.update(name="has space"), "name", "letters"),
]


@pytest.mark.parametrize(
    ("change", "field", "accepted"), [b[1:] for b in BAD], ids=[b[0] for b in BAD]
)
def test_bad_input_is_refused_in_one_line_naming_the_field(
    change: Callable[[dict[str, Any]], object], field: str, accepted: str
) -> None:
    with pytest.raises(InputError) as info:
        scenario_from_dict(_with(change), source="bad.toml")
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"bad.toml: {field}"), message
    assert accepted in message, message
    assert "Traceback" not in message and "pydantic" not in message


def test_message_shows_the_value_given() -> None:
    with pytest.raises(InputError, match=r"sensor\.eta = 1\.5: expected a number in \(0, 1\]"):
        scenario_from_dict(_with(lambda d: d["sensor"].update(eta=1.5)))


def test_good_scenario_derives_area_starts_and_prior() -> None:
    s = scenario_from_dict(
        _with(
            lambda d: d["area"].update(
                prior=[
                    {"x_min": 0, "x_max": 2, "y_min": 5, "y_max": 7},
                    {"x_min": 10, "x_max": 11, "y_min": 0, "y_max": 0, "value": 0.5},
                ]
            )
        )
    )
    assert (s.grid.lx, s.grid.ly, s.grid.margin) == (12, 8, 1)
    x, y, o = s.start_states
    assert x.tolist() == [1, 4, 7, 10] and y.tolist() == [0] * 4 and o.tolist() == [0] * 4
    assert s.prior.shape == (12, 8)
    assert np.all(s.prior[0:3, 5:8] == 0.02) and np.all(s.prior[10:12, 0] == 0.5)
    assert s.cells_of_no_interest == 9
    assert np.count_nonzero(s.prior == 1.0) == 96 - 9 - 2


def test_defaults() -> None:
    s = scenario_from_dict(BASE)
    assert s.seed == 0 and s.area.margin == 1 and s.team.first_move == "f"
    assert s.strategy.tie_break == "random" and s.strategy.plan_ahead == 1
    assert s.losses == () and s.targets is None
    coop = scenario_from_dict(_with(lambda d: d["strategy"].update(kind="cooperative")))
    assert coop.strategy.estimator_kind == "uniform"


@pytest.mark.parametrize("layout", get_args(LayoutName))
def test_every_accepted_layout_places_the_team(layout: str) -> None:
    s = scenario_from_dict(_with(lambda d: d["team"].update(layout=layout)))
    assert all(a.shape == (4,) for a in s.start_states)


def test_scenario_is_frozen() -> None:
    s = scenario_from_dict(BASE)
    with pytest.raises(ValueError, match="frozen"):
        s.steps = 5  # type: ignore[misc]


def test_explicit_starts_accept_heading_names_and_indices() -> None:
    s = scenario_from_dict(
        _with(_starts({"x": 2, "y": 3, "heading": "ne"}, {"x": 6, "y": 4, "heading": 6}))
    )
    assert s.start_states[2].tolist() == [1, 6]
    assert s.team.n_vehicles == 2


@pytest.mark.parametrize("suffix", [".csv", ".npy"])
def test_mask_file_is_read_like_a_map(tmp_path: Path, suffix: str) -> None:
    mask = np.zeros((8, 12), dtype=np.int64)  # (ly, lx), first row northernmost
    mask[0, 11] = 1  # north-east corner: cell (11, 7)
    mask[7, 0] = 1  # south-west corner: cell (0, 0)
    if suffix == ".csv":
        np.savetxt(tmp_path / "m.csv", mask, fmt="%d", delimiter=",")
    else:
        np.save(tmp_path / "m.npy", mask)
    data = _with(lambda d: d["area"].update(prior_mask=f"m{suffix}"))
    (tmp_path / "s.json").write_text(json.dumps(data))
    s = load_scenario(tmp_path / "s.json")
    assert s.prior[11, 7] == 0.02 and s.prior[0, 0] == 0.02
    assert np.count_nonzero(s.prior < 1) == 2


def test_mask_of_wrong_shape_is_refused(tmp_path: Path) -> None:
    np.savetxt(tmp_path / "m.csv", np.zeros((12, 8)), fmt="%d", delimiter=",")
    data = _with(lambda d: d["area"].update(prior_mask="m.csv"))
    with pytest.raises(InputError, match=r"area\.prior_mask .*shape \(ly, lx\) = \(8, 12\)"):
        scenario_from_dict(data, base_dir=tmp_path)


def test_file_problems_are_scenario_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such scenario file"):
        load_scenario(tmp_path / "missing.toml")
    (tmp_path / "broken.toml").write_text("steps = = 3\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_scenario(tmp_path / "broken.toml")
    (tmp_path / "binary.toml").write_bytes(b"\xff\xfe steps = 3\n")
    with pytest.raises(InputError, match=r"not a text file .*expected a TOML or JSON"):
        load_scenario(tmp_path / "binary.toml")
    with pytest.raises(InputError, match=r"expected a regular file .* is a folder"):
        load_scenario(tmp_path)


def test_name_defaults_to_file_stem_and_overrides_apply(tmp_path: Path) -> None:
    data = {k: v for k, v in BASE.items() if k != "name"}
    path = tmp_path / "my-case.json"
    path.write_text(json.dumps(data))
    s = load_scenario(path, seed=7, steps=3)
    assert (s.name, s.seed, s.steps) == ("my-case", 7, 3)


def test_resolved_scenario_loads_back_equal(tmp_path: Path) -> None:
    with (SCENARIOS / "paper-greedy.toml").open("rb") as f:
        raw = tomllib.load(f)
    s = load_scenario(SCENARIOS / "paper-greedy.toml")
    assert s.steps == raw["steps"]
    path = tmp_path / "scenario.resolved.json"
    path.write_text(json.dumps(s.resolved()))
    again = load_scenario(path)
    assert again == s
    assert [st["x"] for st in s.resolved()["resolved"]["start_states"]] == s.start_states[
        0
    ].tolist()


def test_overrides_drop_losses_beyond_the_new_end(tmp_path: Path) -> None:
    path = tmp_path / "losses.json"
    path.write_text(
        json.dumps(_with(lambda d: d.update(losses=[{"vehicle": 0, "step": 2},
                                                    {"vehicle": 1, "step": 9}])))
    )
    short = load_scenario(path, seed=3, steps=5)
    assert short.loss_schedule == {0: 2} and short.seed == 3 and short.steps == 5


def test_first_queue_of_plan_ahead_must_stay_viable() -> None:
    # Heading north one row below the top: f, then f again, ends in the top margin row
    # heading north, from which every move leaves area-plus-margin.
    data = _with(_starts({"x": 5, "y": 6, "heading": "N"}))
    data["strategy"]["plan_ahead"] = 2
    with pytest.raises(InputError, match=r"team\.first_move = \"f\": .*first queue of 2"):
        scenario_from_dict(data)
    data["team"]["first_move"] = "r"
    from bridge.build import build_team

    assert build_team(scenario_from_dict(data)).planned.tolist() == [[2, 1]]


@pytest.mark.parametrize(
    ("strategy", "expected"),
    [
        ({"kind": "greedy"}, "GreedyStrategy"),
        ({"kind": "greedy", "plan_ahead": 2}, "LookaheadStrategy"),
        ({"kind": "cooperative"}, "CooperativeStrategy"),
        ({"kind": "cooperative", "estimator": "alone", "plan_ahead": 3}, "LookaheadStrategy"),
        ({"kind": "random"}, "RandomStrategy"),
        ({"kind": "lawnmower"}, "LawnMowerStrategy"),
    ],
)
def test_build_strategy_follows_the_strategy_section(
    strategy: dict[str, Any], expected: str
) -> None:
    from bridge.build import build_search

    parts = build_search(scenario_from_dict(_with(lambda d: d.update(strategy=strategy))))
    assert (parts.estimator is None) == (strategy["kind"] != "cooperative")
    assert type(parts.strategy).__name__ == expected
    assert parts.team.plan_ahead == strategy.get("plan_ahead", 1) and parts.team.n == 4


def test_targets_build_a_tracker_with_the_sensor_bpa() -> None:
    from bridge.build import build_targets

    s = scenario_from_dict(_with(lambda d: d.update(targets={"cells": [[1, 2], [11, 7]]})))
    tracker = build_targets(s)
    assert tracker is not None
    assert tracker.tx.tolist() == [1, 11] and tracker.ty.tolist() == [2, 7]
    assert tracker.bpa.m_e == pytest.approx(0.5) and tracker.bpa.m_f == pytest.approx(0.5)
    assert build_targets(scenario_from_dict(BASE)) is None


def test_with_learning_the_search_is_steps_long_and_n_eval_may_only_repeat_it(
    tmp_path: Path,
) -> None:
    """``[learning]`` once ran its default 400 evaluation steps whatever ``steps`` said."""
    from bridge.cli.main import main

    learning = _with(lambda d: d.update(steps=5, learning={"mode": "cl"}))
    assert scenario_from_dict(learning).learning.n_eval == 5  # type: ignore[union-attr]
    agreeing = _with(lambda d: d.update(steps=5, learning={"mode": "cl", "n_eval": 5}))
    assert scenario_from_dict(agreeing).learning.n_eval == 5  # type: ignore[union-attr]
    clash = _with(lambda d: d.update(steps=5, learning={"mode": "cl", "n_eval": 40}))
    with pytest.raises(InputError) as info:
        scenario_from_dict(clash, source="s")
    assert str(info.value) == (
        "s: learning.n_eval = 40: expected steps (5), the search's length, or no "
        "learning.n_eval: with [learning] the search is the evaluation phase")
    path = tmp_path / "s.json"
    path.write_text(json.dumps(learning), encoding="utf-8")
    assert main(["run", str(path), "--out", str(tmp_path / "run"), "--quiet", "--no-plots"]) == 0
    rows = (tmp_path / "run" / "metrics.csv").read_text(encoding="utf-8").splitlines()
    assert len(rows) == 1 + 6  # header, the start scan and 5 steps
