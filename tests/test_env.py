"""The PettingZoo environment: PettingZoo's API and seed tests, the twin of ``uavsearch run``."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test
from scaffold import grid_toml

from bridge.config.scenario import InputError, scenario_from_dict
from bridge.env import parallel_env, strategy_actions
from bridge.runners.grid import run_grid

TINY = grid_toml("tiny-env", "{steps}", lx=7, seed=3, kind="{kind}", extra="{extra}\n")


def tiny(tmp_path: Path, kind: str = "greedy", steps: int = 30, extra: str = "") -> Path:
    path = tmp_path / "tiny-env.toml"
    path.write_text(TINY.format(kind=kind, steps=steps, extra=extra))
    return path


LOSSES = '[[losses]]\nvehicle = 1\nstep = 4\n[[losses]]\nvehicle = 0\nstep = 1\n'


def test_parallel_api(tmp_path: Path) -> None:
    losses = '[[losses]]\nvehicle = 1\nstep = 4\n'
    parallel_api_test(parallel_env(tiny(tmp_path, extra=losses)), num_cycles=40)


def test_parallel_seed(tmp_path: Path) -> None:
    path = tiny(tmp_path, kind="random")
    parallel_seed_test(lambda: parallel_env(path, target=None), num_cycles=40)


@pytest.mark.parametrize("extra", ["", LOSSES, 'tie_break = "first"'])
def test_greedy_through_the_env_equals_run(tmp_path: Path, extra: str) -> None:
    path = tiny(tmp_path, steps=40, extra=extra)
    env = parallel_env(path, target=None)
    env.reset()
    while env.agents:
        env.step(strategy_actions(env))
    from bridge.config.scenario import load_scenario

    run_grid(load_scenario(path), tmp_path / "run", progress=False, plots=False)
    with (tmp_path / "run" / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(env.metrics) == 41
    for row, mine in zip(rows, env.metrics, strict=True):
        assert row == {k: repr(float(v)) if isinstance(v, float) else str(v)
                       for k, v in mine.items()}


def test_losses_leave_agents_but_not_possible_agents(tmp_path: Path) -> None:
    env = parallel_env(tiny(tmp_path, extra=LOSSES))
    _, _ = env.reset()
    assert env.possible_agents == ["uav_0", "uav_1", "uav_2"]
    assert env.agents == ["uav_1", "uav_2"]  # uav_0 lost at step 1: never decides
    terms = {}
    for _ in range(3):
        _, _, terms, _, _ = env.step(strategy_actions(env))
    assert terms == {"uav_1": True, "uav_2": False}  # lost at step 4, leaves after step 3
    assert env.agents == ["uav_2"]


def test_rewards_are_shares_of_the_uncertainty_removed(tmp_path: Path) -> None:
    env = parallel_env(tiny(tmp_path), target=None)
    env.reset()
    before = env.metrics[-1]["total_uncertainty"]
    for _ in range(10):
        _, rewards, _, _, _ = env.step(strategy_actions(env))
        after = env.metrics[-1]["total_uncertainty"]
        assert sum(rewards.values()) == pytest.approx(before - after, abs=1e-12)
        before = after


def test_invalid_action_raises(tmp_path: Path) -> None:
    env = parallel_env(tiny(tmp_path))
    obs, _ = env.reset()
    while all(obs[a]["action_mask"].all() for a in env.agents):
        obs = env.step(strategy_actions(env))[0]
    agent = next(a for a in env.agents if not obs[a]["action_mask"].all())
    barred = int(np.flatnonzero(obs[agent]["action_mask"] == 0)[0])
    actions = strategy_actions(env) | {agent: barred}
    with pytest.raises(ValueError, match=f"{agent}: action {barred} .* is not allowed"):
        env.step(actions)
    with pytest.raises(ValueError, match="missing"):
        env.step({})


def test_observation_window_and_state(tmp_path: Path) -> None:
    env = parallel_env(tiny(tmp_path), window=5)
    obs, _ = env.reset()
    for agent, o in obs.items():
        assert env.observation_space(agent).contains(o)
        inner = o["observation"]
        x1, y1 = inner["state"][3:5]
        assert inner["map"][2, 2] == (env.z[x1, y1] if 0 <= x1 < 7 and 0 <= y1 < 5 else 0.0)
    assert env.state().shape == env.state_space.shape


def test_reaching_the_target_terminates_everyone(tmp_path: Path) -> None:
    env = parallel_env(tiny(tmp_path, steps=200), target=0.5)
    env.reset()
    terms: dict[str, bool] = {}
    while env.agents:
        _, _, terms, _, _ = env.step(strategy_actions(env))
    assert all(terms.values()) and env.metrics[-1]["certainty"] >= 0.5
    assert env.metrics[-2]["certainty"] < 0.5


def test_bad_overrides_are_refused(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="unknown override"):
        parallel_env(tiny(tmp_path), windw=3)
    data = {"name": "q2", "steps": 5, "area": {"lx": 5, "ly": 5}, "sensor": {"eta": 0.5, "C": 0.02},
            "team": {"count": 2, "layout": "south-edge"},
            "strategy": {"kind": "greedy", "plan_ahead": 2}}
    with pytest.raises(InputError, match="plan_ahead"):
        parallel_env(scenario_from_dict(data))
