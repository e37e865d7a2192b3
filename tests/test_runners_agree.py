"""One factory: every runner builds a scenario's search alike, so they all search alike.

Each shipped scenario (shortened) and each variant of the shipped experiments is run through
``uavsearch run``'s grid runner, the experiment's protocol runner and the flown runs' grid twin
(:func:`~bridge.loop.closed_loop.grid_only_certainty`); their certainty curves, and targets
where the scenario has them, must be equal bit for bit.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bridge.config.scenario import Scenario, load_scenario, scenario_from_dict
from bridge.loop.closed_loop import grid_only_certainty
from bridge.outputs.run_folder import read_metrics
from bridge.runners.grid import run_grid
from bridge.studies.experiment_spec import expand, load_experiment
from bridge.studies.study_run import run_protocol_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
SHIPPED = sorted(SCENARIOS.glob("*.toml"))
EXPERIMENTS = sorted((SCENARIOS / "experiments").glob("*.toml"))
STEPS = 8


def _assert_runners_agree(scenario: Scenario, out: Path) -> None:
    grid = run_grid(scenario, out, progress=False, plots=False)
    run_curve = read_metrics(out)["certainty"]
    result, fields = run_protocol_scenario(scenario)
    protocol_curve = np.array([r.certainty for r in result.eval])
    twin_curve = grid_only_certainty(scenario)
    assert len(run_curve) == len(protocol_curve) == len(twin_curve)
    np.testing.assert_array_equal(protocol_curve, twin_curve)
    np.testing.assert_allclose(run_curve, protocol_curve, rtol=0, atol=1e-12)  # CSV: repr
    if scenario.targets is not None:
        assert fields["targets"] == grid.summary["targets"]
    if scenario.learning is not None:
        summary = json.loads((out / "summary.json").read_text())
        assert summary["protocol"]["n_train"] == fields["n_train"]


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_every_shipped_scenario_searches_alike_in_every_runner(path: Path, tmp_path: Path) -> None:
    _assert_runners_agree(load_scenario(path, steps=STEPS), tmp_path / "run")


def _variants() -> list[object]:
    found = []
    for exp in EXPERIMENTS:
        seen: set[str] = set()
        for run in expand(load_experiment(exp), exp.parent):
            if run.variant in seen or run.seed != 0:
                continue
            seen.add(run.variant)
            name = f"{exp.stem}-{run.variant}"
            found.append(pytest.param(name, run.scenario, run.base_dir, id=name))
    return found


@pytest.mark.parametrize(("name", "data", "base_dir"), _variants())
def test_every_experiment_variant_searches_alike_in_every_runner(
    name: str, data: dict, base_dir: str, tmp_path: Path
) -> None:
    scenario = scenario_from_dict(data, source=name, base_dir=base_dir)
    if scenario.learning is not None:  # keep the protocol short: a few training steps
        shorter = scenario.model_dump(mode="json")
        shorter["learning"] |= {"n_train": min(scenario.learning.n_train, 4), "n_eval": STEPS}
        shorter["steps"] = STEPS
        scenario = scenario_from_dict(shorter, source=name, base_dir=base_dir)
    else:
        scenario = scenario.with_overrides(steps=STEPS)
    _assert_runners_agree(scenario, tmp_path / "run")
